"""The sweep's progress: done, failed, remaining and the ETA; a bar only on a terminal."""

import io

import pytest

from gyrocompass_sim.sweep.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_counts_and_eta_exclude_the_points_an_earlier_run_did(monkeypatch):
    clock = iter([100.0, 110.0])
    monkeypatch.setattr('gyrocompass_sim.sweep.progress.time.perf_counter', lambda: next(clock))
    p = Progress(total=100, skipped=40, stream=io.StringIO())
    assert p.eta_s() == float('inf')  # before the first point there is no rate
    p.update(ok=15, failed=5)
    assert (p.done, p.failed, p.remaining) == (60, 5, 40)
    # 20 points ran in 10 s: 40 to go take 20 s (the 40 skipped ones do not count for the rate).
    assert p.eta_s() == pytest.approx(20.0)


def test_a_bar_is_drawn_on_a_terminal_only():
    quiet = io.StringIO()
    p = Progress(total=3, stream=quiet)
    p.update(1, 0)
    p.close()
    assert quiet.getvalue() == ''
    tty = Terminal()
    p = Progress(total=3, skipped=1, stream=tty)
    p.update(1, 1)
    p.close()
    text = tty.getvalue()
    assert '3/3' in text and 'failed 1, remaining 0' in text
