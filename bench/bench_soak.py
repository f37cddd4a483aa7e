"""``make bench`` runs the soak too: 24 simulated hours through the live graph with recording.

The method is in :mod:`bench.soak` (``make soak`` runs it alone).
"""


def run() -> dict:
    from bench.soak import run as soak

    return soak()
