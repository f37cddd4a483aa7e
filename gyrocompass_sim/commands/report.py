"""``gyrocompass report BAG [--json] [--compass NS]``: the IMO A.424 / ISO 22090-1 checks on a recorded run.

Reads ``/gyrocompass/state`` (GyroState: ``header.stamp``, ``sequence``, ``true_heading``,
``residual_error``, ``corrector_mode``), ``/gyrocompass/heading`` (the published readings, with
their noise and quantisation: a test judges what the compass outputs, so the error is the
reading minus the true heading of the same stamp; without that topic, the state's noise-free
``residual_error``, the corrected heading minus the true one) and ``/ship/motion`` (ShipMotion:
``header.stamp``, ``latitude``, ``heading``, ``speed``, ``segment_index``, ``segment_kind``)
from an MCAP bag, and prints the rows of :func:`gyrocompass_sim.analysis.imo_iso.evaluate`.
Nothing is subtracted from the published heading: the compass's own corrector did that, as
on a bridge. Time is the messages' ``header.stamp`` (simulation time). The latitude and
speed are interpolated from the motion stream to the state's stamps; the manoeuvres are
found on the motion stream's own stamps. ``--compass NS`` judges the compass whose nodes ran in
namespace NS of a bag that holds more than one (``/gyro2``: ``/gyro2/gyrocompass/state`` and
``/gyro2/gyrocompass/heading``), on the one ship's ``/ship/motion``; the default is the root's.

The bag is read through :class:`gyrocompass_sim.bag.reader.BagReader`, which verifies it as
``gyrocompass check`` does before anything is reported: a damaged file (a CRC), a
metadata.yaml that disagrees with its files or is missing, or a path that leaves the bag
directory is bad input.

Exit status: 0 if no check failed (checks that cannot be made are n/a, not failures),
1 if any check failed, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gyrocompass_sim.errors import one_line
from gyrocompass_sim.sim import topics
from gyrocompass_sim.sim.stamps import stamp_to_ns

STATE_TOPIC = topics.STATE
MOTION_TOPIC = topics.MOTION
HEADING_TOPIC = topics.HEADING
_PROG = 'gyrocompass report'
_NOTE = ('Errors are the published heading - true heading: the output as a user receives it, corrected '
         'by the compass\'s own speed and latitude corrector when it is on.\n'
         'The ideal model has no deviation after a manoeuvre (its tuning condition holds by construction): '
         'a pass there is the corrector\'s and the noise\'s.\n'
         'Limits: IMO A.424(XI) 4.1-4.2 and ISO 22090-1 3.10-3.11, sec(latitude) applied.\n'
         'n/a: the run is too short for the check, or lacks the manoeuvre.')


class BagInputError(Exception):
    """Bad input: its text is the one line printed after ``gyrocompass report: error:``."""


def register(subparsers) -> None:
    """Add the ``report`` subcommand to the ``gyrocompass`` command line."""
    parser = subparsers.add_parser(
        'report', help='IMO A.424 / ISO 22090-1 checks on a recorded run',
        description='Settling time, settle point error and RMS (ISO 22090-1, IMO A.424 4.1), and '
                    'the errors after a 180 deg course change and after a speed change (IMO '
                    'A.424 4.2.3), measured on a recorded run.',
        epilog='Exit status: 0 = no check failed, 1 = a check failed, 2 = bad input.')
    parser.add_argument('bag', metavar='BAG',
                        help='a rosbag2 directory (metadata.yaml and *.mcap) or one .mcap file')
    parser.add_argument('--json', action='store_true',
                        help='print {"rows": [{"name", "value", "unit", "limit", "passed"}]}')
    add_compass_argument(parser)
    parser.set_defaults(func=run)


def add_compass_argument(parser) -> None:
    """The ``--compass NS`` option of ``report`` and ``plot``."""
    parser.add_argument('--compass', metavar='NS', default=topics.ROOT_NAMESPACE,
                        help='the namespace of the compass to read in a bag of several (default: '
                             f'{topics.ROOT_NAMESPACE}, the root compass)')


def compass_topics(namespace: str):
    """:func:`gyrocompass_sim.sim.topics.compass_topics` of ``--compass``; a ValueError (bad
    namespace) is bad input, its text the one line."""
    try:
        return topics.compass_topics(namespace)
    except ValueError as error:
        raise BagInputError(f'--compass: {one_line(error)}') from None


def run(args: argparse.Namespace) -> int:
    """Print the report of ``args.bag``; the exit status as in the module docstring."""
    from gyrocompass_sim.analysis import imo_iso

    try:
        trace, corrector = read_trace(Path(args.bag), args.compass)
        rows = imo_iso.evaluate(trace)
    except BagInputError as error:
        print(f'{_PROG}: error: {error}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({**imo_iso.to_json(rows), 'corrector': corrector}, indent=2, allow_nan=False))
    else:
        print(imo_iso.format_table(rows))
        print()
        print(f'Corrector: {corrector}.')
        print(_NOTE)
    return 1 if any(row.passed is False for row in rows) else 0


def read_messages(bag: Path, names=topics.ROOT) -> dict[str, list]:
    """The decoded messages of the state, motion and heading topics of ``names`` (a
    :class:`gyrocompass_sim.sim.topics.CompassTopics`), per topic, in log order, read through
    :class:`gyrocompass_sim.bag.reader.BagReader` (which refuses a damaged or inconsistent
    bag); a topic the bag lacks has no messages."""
    from gyrocompass_sim.bag.errors import BagError
    from gyrocompass_sim.bag.reader import BagReader

    messages: dict[str, list] = {names.state: [], MOTION_TOPIC: [], names.heading: []}
    try:
        with BagReader(bag) as reader:
            present = [topic for topic in messages if topic in reader.topics]
            for message, decoded in reader.decoded(present):
                messages[message.topic].append(decoded)
    except BagError as error:
        raise BagInputError(one_line(error)) from None
    except OSError as error:
        raise BagInputError(f'cannot read {error.filename or bag}: '
                            f'{error.strerror or error}') from None
    return messages


def _stamps_s(messages: list, topic: str):
    import numpy as np

    stamp_ns = np.array([stamp_to_ns(m.header.stamp) for m in messages], dtype=np.int64)
    order = np.argsort(stamp_ns, kind='stable')
    if np.any(np.diff(stamp_ns[order]) == 0):
        raise BagInputError(f'{topic}: two messages have the same header.stamp '
                            '(more than one run in the bag?)')
    return stamp_ns[order] * 1e-9, order


def read_trace(bag: Path, namespace: str = topics.ROOT_NAMESPACE):
    """(:class:`gyrocompass_sim.analysis.imo_iso.CompassTrace`, the corrector's modes) of the
    compass in ``namespace`` recorded in ``bag``."""
    import numpy as np

    from gyrocompass_sim.analysis import imo_iso
    from gyrocompass_sim.physics.angles import wrap_pi

    names = compass_topics(namespace)
    messages = read_messages(bag, names)
    for topic in (names.state, MOTION_TOPIC):
        if not messages[topic]:
            raise BagInputError(f'{bag}: no messages on {topic}')
    state = messages[names.state]
    motion = messages[MOTION_TOPIC]
    try:
        t_s, order = _stamps_s(state, names.state)
        state = [state[i] for i in order]
        motion_t_s, order = _stamps_s(motion, MOTION_TOPIC)
        motion = [motion[i] for i in order]
        manoeuvres = imo_iso.find_manoeuvres(
            motion_t_s, np.array([m.segment_index for m in motion]),
            [m.segment_kind for m in motion], np.array([m.heading for m in motion]),
            np.array([m.speed for m in motion]))
        latitude_rad = np.interp(t_s, motion_t_s, np.array([m.latitude for m in motion]))
        heading_error_rad = np.array([m.residual_error for m in state])
        readings = {stamp_to_ns(m.header.stamp): m.heading
                    for m in messages[names.heading]}
        if readings:
            reading = np.array([readings.get(stamp_to_ns(m.header.stamp), np.nan)
                                for m in state])
            true = np.array([m.true_heading for m in state])
            measured = wrap_pi(reading - true)
            heading_error_rad = np.where(np.isfinite(reading), measured, heading_error_rad)
        trace = imo_iso.CompassTrace(
            t_s=t_s, heading_error_rad=heading_error_rad, latitude_rad=latitude_rad, manoeuvres=manoeuvres,
            # A recording that starts after switch-on cannot time the settling.
            switch_on_s=None if state[0].sequence == 0 else float('nan'),
            speed_mps=np.interp(t_s, motion_t_s, np.array([m.speed for m in motion])))
        return trace, corrector_modes(state)
    except (AttributeError, ValueError) as error:
        raise BagInputError(f'{bag}: {one_line(error)}') from None


def corrector_modes(state: list) -> str:
    """The corrector modes of the run, in the order they first appear ('auto', 'manual, then auto')."""
    from gyrocompass_sim.sim.corrector import CorrectorMode

    names = {mode.code: mode.value for mode in CorrectorMode}
    seen = []
    for m in state:
        name = names.get(m.corrector_mode, f'unknown ({m.corrector_mode})')
        if not seen or seen[-1] != name:
            seen.append(name)
    return ', then '.join(seen)
