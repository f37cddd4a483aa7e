"""``gyrocompass plot BAG [-o FILE.png] [--compass NS]``: the figure of a recorded run (or of a sweep).

BAG is a rosbag2 MCAP directory or one ``.mcap`` file (``gyrocompass run``, the recorder).
It needs ``/gyrocompass/state`` (GyroState); ``/ship/motion`` (ShipMotion) adds the
manoeuvre timeline; the ``gyrocompass_sim.config`` metadata record (the scenario's
parameters) adds the exact segments, the Floquet multipliers of the turns
(:mod:`gyrocompass_sim.stability.report`) and, for the nonlinear model, the level curves of
Bashirov's first integral (4.8). Without the record the decay rates come from the roots of
Koshlyakov's (2.2) at each segment's mean Omega, as recorded in the state. A run that
followed a track (``gyrocompass run --track``) is titled by the track file its
``gyrocompass_sim.track`` record names, and its manoeuvre panel adds the measured rate of turn.

``--compass NS`` draws the compass whose nodes ran in namespace NS of a bag that holds more
than one (its ``NS/gyrocompass/state`` and its configuration record), on the one ship's
``/ship/motion``; the default is the root's.

Time is simulation time since switch-on: the header stamps less the epoch of the
``gyrocompass_sim.run`` record (else less sequence / rate, else less the first stamp).

A directory holding ``results.csv`` is a sweep (``gyrocompass sweep``): it is drawn by
``gyrocompass_sim.sweep.figure.plot_sweep(directory, output)`` (a ValueError there is bad
input), after the same checks of the output.

The bag is read through :class:`gyrocompass_sim.bag.reader.BagReader`, which verifies it as
``gyrocompass check`` does before anything is drawn: a damaged file (a CRC), a metadata.yaml
that disagrees with its files or is missing, or a path that leaves the bag directory is bad
input.

Exit status: 0 when the figure is written, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import sys

from gyrocompass_sim.errors import one_line
from gyrocompass_sim.sim import topics

PROG = 'gyrocompass plot'
STATE_TOPIC = topics.STATE
MOTION_TOPIC = topics.MOTION
SWEEP_RESULTS = 'results.csv'
FORMATS = ('png', 'svg', 'pdf')
# Messages decoded per topic at most: several per pixel column of the widest panel.
MAX_MESSAGES = 20_000


class PlotInputError(Exception):
    """Bad input: its text is the one line printed after ``gyrocompass plot: error:``."""


def register(subparsers) -> None:
    """Add the ``plot`` subcommand to the ``gyrocompass`` command line."""
    parser = subparsers.add_parser(
        'plot', help='draw the figure of a recorded run (or of a sweep directory)',
        description='Draw a recorded run: heading error with alpha* and the predicted decay envelope, '
                    'the manoeuvre timeline, the tilts; the Floquet multipliers of the turns; for the '
                    'nonlinear model the phase portrait (phi1, n) and the spin axis on the unit sphere. '
                    'A directory holding results.csv is drawn as a sweep.',
        epilog='Exit status: 0 = figure written, 2 = bad input.')
    parser.add_argument('path', metavar='BAG',
                        help='a rosbag2 directory (metadata.yaml and *.mcap), one .mcap file, or a sweep '
                             f'directory (holding {SWEEP_RESULTS})')
    parser.add_argument('-o', '--output', metavar='FILE.png',
                        help='the image to write; its suffix chooses png, svg or pdf '
                             '(default: BAG.png beside BAG)')
    from gyrocompass_sim.commands.report import add_compass_argument

    add_compass_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the figure; the exit status as in the module docstring."""
    path = Path(args.path)
    out = Path(args.output) if args.output else default_output(path)
    try:
        check_output(out)
        if is_sweep_directory(path):
            plot_sweep(path, out)
            print(f'{out}: sweep {path}')
            return 0
        from gyrocompass_sim.analysis import run_figure

        data = load_run(path, namespace=getattr(args, 'compass', topics.ROOT_NAMESPACE))
        for note in data.notes:
            print(f'{PROG}: note: {note}', file=sys.stderr)
        figure = run_figure.build_figure(data)
        write(figure, out)
    except PlotInputError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return 2
    width, height = (round(x) for x in figure.get_size_inches() * figure.dpi)
    print(f'{out}: {width}x{height} px; ' + ', '.join(run_figure.panel_names(data)))
    return 0


def default_output(path: Path) -> Path:
    """BAG.png beside BAG (for ``x.mcap``: ``x.png``)."""
    path = path.resolve() if path.name in ('', '.', '..') else path
    return path.with_name((path.stem if path.suffix == '.mcap' else path.name) + '.png')


def check_output(out: Path) -> None:
    """Refuse, before any work, an output that cannot be written."""
    try:
        _check_output(out)
    except OSError as error:   # e.g. a name too long for the file system
        raise PlotInputError(f'cannot write {out}: {error.strerror or error}') from None


def _check_output(out: Path) -> None:
    if out.is_dir():
        raise PlotInputError(f'cannot write {out}: it is a directory')
    if out.suffix.lower().lstrip('.') not in FORMATS:
        raise PlotInputError(f'{out}: the output must end in .png, .svg or .pdf')
    parent = out.parent if str(out.parent) else Path('.')
    if not parent.is_dir():
        raise PlotInputError(f'cannot write {out}: no directory {parent}')
    if not os.access(parent, os.W_OK | os.X_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise PlotInputError(f'cannot write {out}: permission denied')


def write(figure, out: Path) -> None:
    from gyrocompass_sim.analysis import run_figure

    try:
        run_figure.write_figure(figure, out)
    except OSError as error:
        raise PlotInputError(f'cannot write {out}: {error.strerror or error}') from None


def is_sweep_directory(path: Path) -> bool:
    return path.is_dir() and (path / SWEEP_RESULTS).is_file()


def plot_sweep(path: Path, out: Path) -> None:
    """Draw a sweep directory into ``out`` with :func:`gyrocompass_sim.sweep.figure.plot_sweep`,
    whose ValueError (SweepPlotError) is bad input."""
    from gyrocompass_sim.sweep import figure  # matplotlib and the sweep store: only for a sweep

    try:
        figure.plot_sweep(path, out)
    except ValueError as error:
        raise PlotInputError(one_line(error)) from None
    except OSError as error:
        raise PlotInputError(f'cannot write {out}: {error.strerror or error}') from None


# --------------------------------------------------------------------------------------
# Bag -> RunFigureData.
# --------------------------------------------------------------------------------------

def read_bag(bag: Path, topics, max_messages: int):
    """(messages by topic, metadata records by name) of a bag, read through
    :class:`gyrocompass_sim.bag.reader.BagReader` (which refuses a damaged or inconsistent
    bag), decoded with the schemas the bag holds.

    Only every k-th message of a topic is decoded, k = ceil(count / max_messages) from the
    bag's message counts, and the topic's last: a figure has a few thousand pixels across,
    and decoding is what takes the time (about 60 us a message). The first message is always
    kept (it starts the envelope). A topic the bag lacks has no messages.
    """
    from gyrocompass_sim.bag.errors import BagError
    from gyrocompass_sim.bag.reader import BagReader

    messages: dict[str, list] = {topic: [] for topic in topics}
    try:
        with BagReader(bag) as reader:
            present = [topic for topic in topics if topic in reader.topics]
            stride = {topic: max(1, -(-reader.topics[topic].message_count // max_messages))
                      for topic in present}
            for message, decoded in reader.decoded(present, stride=stride):
                messages[message.topic].append(decoded)
            records = reader.records
    except BagError as error:
        raise PlotInputError(one_line(error)) from None
    except OSError as error:
        raise PlotInputError(f'cannot read {error.filename or bag}: '
                             f'{error.strerror or error}') from None
    return messages, records


def _in_stamp_order(messages: list, topic: str):
    import numpy as np

    from gyrocompass_sim.sim.stamps import stamp_to_ns

    stamp_ns = np.array([stamp_to_ns(m.header.stamp) for m in messages], dtype=np.int64)
    order = np.argsort(stamp_ns, kind='stable')
    if np.any(np.diff(stamp_ns[order]) == 0):
        raise PlotInputError(f'{topic}: two messages have the same header.stamp (more than one run in the bag?)')
    return [messages[i] for i in order], stamp_ns[order]


def _field(messages: list, name: str):
    import numpy as np

    return np.array([getattr(m, name) for m in messages], dtype=float)


def _scenario(config: dict | None, notes: list):
    from gyrocompass_sim.sim.records import CONFIG_RECORD_NAME

    if config is None:
        notes.append(f'no {CONFIG_RECORD_NAME} record in the bag: segments from /ship/motion, decay rates from '
                     '(2.2) at the mean Omega of each segment, no Floquet multipliers')
        return None
    from gyrocompass_sim.sim.params import ConfigError
    from gyrocompass_sim.sim.scenario import scenario_from_parameters

    if config.get('motion.source', 'scripted') != 'scripted':
        notes.append('the run followed measured motion: segments from /ship/motion, decay rates from (2.2) at '
                     'the mean Omega of each segment, no Floquet multipliers')
        return None
    try:
        return scenario_from_parameters(config)
    except ConfigError as error:
        notes.append(f'the recorded configuration does not load here ({one_line(error)}); '
                     'plotted from the streams alone')
        return None


def load_run(bag: Path, max_messages: int = MAX_MESSAGES, namespace: str = topics.ROOT_NAMESPACE):
    """The :class:`gyrocompass_sim.analysis.run_figure.RunFigureData` of the compass in ``namespace``
    recorded in ``bag``, from at most about ``max_messages`` of each topic (:func:`read_bag`)."""
    import numpy as np

    from gyrocompass_sim.analysis import run_figure
    from gyrocompass_sim.bag.errors import BagError
    from gyrocompass_sim.bag.batch import recorded_epoch_ns
    from gyrocompass_sim.sim.records import RUN_RECORD_NAME, config_record_name
    from gyrocompass_sim.bag.writer import decode_config

    try:
        state_topic = topics.compass_topics(namespace).state
    except ValueError as error:
        raise PlotInputError(f'--compass: {one_line(error)}') from None
    messages, records = read_bag(bag, (state_topic, MOTION_TOPIC), max_messages)
    if not messages[state_topic]:
        raise PlotInputError(f'{bag}: no messages on {state_topic}: not a gyrocompass recording')
    notes = []
    config = None
    config_record = config_record_name(namespace)
    if config_record in records:
        try:
            config = decode_config(records[config_record])
        except (ValueError, BagError) as error:
            notes.append(f'the {config_record} record is not JSON ({one_line(error)})')
    scenario = _scenario(config, notes)
    track = _track_name(config, records)
    try:
        state, state_ns = _in_stamp_order(messages[state_topic], state_topic)
        motion, motion_ns = (_in_stamp_order(messages[MOTION_TOPIC], MOTION_TOPIC) if messages[MOTION_TOPIC]
                             else ([], np.zeros(0, dtype=np.int64)))
        epoch_ns = recorded_epoch_ns(records, int(state_ns[0]), int(state[0].sequence),
                                     scenario.publish_rate_hz if scenario is not None else None)
        series = _state_series(state, (state_ns - epoch_ns) * 1e-9)
        motion_series, spans = None, ()
        if motion:
            motion_t = (motion_ns - epoch_ns) * 1e-9
            motion_series = run_figure.MotionSeries(motion_t, _field(motion, 'heading'), _field(motion, 'speed'),
                                                    _field(motion, 'rate_of_turn'))
            spans = run_figure.segment_spans(motion_t, np.array([m.segment_index for m in motion]),
                                       [m.segment_kind for m in motion], motion_series.speed_mps,
                                       _field(motion, 'rate_of_turn'))
        else:
            notes.append(f'no messages on {MOTION_TOPIC}: no manoeuvre timeline')
    except (AttributeError, TypeError) as error:
        raise PlotInputError(f'{bag}: {state_topic} or {MOTION_TOPIC} is not of the expected type '
                             f'({one_line(error)})') from None
    if scenario is not None:
        spans = _planned_spans(scenario, float(series.t_s[0]), float(series.t_s[-1]))
    stability, slow_motion = (), None
    if series.model == 'koshlyakov':
        stability = _stability(scenario, spans, series, state, notes)
    else:
        latitude = (scenario.start.latitude_rad if scenario is not None
                    else (motion[0].latitude if motion else math.nan))
        slow_motion = _slow_motion(scenario, latitude, series, notes)
    name = bag.stem if bag.is_file() else (bag.resolve().name or str(bag))
    if scenario is not None:
        # The run record is the root compass's: another compass is named by its own configuration.
        run_record = records.get(RUN_RECORD_NAME, {}) if namespace == topics.ROOT_NAMESPACE else {}
        config_hash = run_record.get('config_hash') or scenario.config_hash()
        title, subtitle = run_figure.describe_scenario(scenario, name, config_hash, spans)
    else:
        latitude = motion[0].latitude if motion else math.nan
        title, subtitle = run_figure.describe_trace(series, motion_series, spans, name, latitude, track)
    return run_figure.RunFigureData(title=title, subtitle=subtitle, state=series, motion=motion_series,
                              spans=tuple(spans), stability=tuple(stability), slow_motion=slow_motion,
                              notes=tuple(notes), track=track)


def _track_name(config: dict | None, records: dict) -> str:
    """The name of the track file a followed run was made from (its bag's track record); '' if none."""
    from gyrocompass_sim.sim.records import TRACK_RECORD_NAME

    record = records.get(TRACK_RECORD_NAME)
    if config is None or config.get('motion.source', 'scripted') == 'scripted' or not isinstance(record, dict):
        return ''
    return str(record.get('name') or 'an unnamed track')


def _state_series(state: list, t_s):
    import numpy as np

    from gyrocompass_sim.analysis import run_figure

    model = state[0].model
    beta, gamma = _field(state, 'beta'), _field(state, 'gamma')
    if model == 'koshlyakov':
        from gyrocompass_sim.physics.koshlyakov import Damping, free_oscillation_amplitude_rad

        amplitude = free_oscillation_amplitude_rad(
            _field(state, 'alpha1'), _field(state, 'delta1'), beta, gamma, _field(state, 'omega'),
            _field(state, 'eastward_speed'), float(state[0].schuler_frequency),
            Damping(float(state[0].damping_b1), float(state[0].damping_b2)))
    else:
        amplitude = np.full(t_s.shape, math.nan)
    return run_figure.StateSeries(model=model, t_s=t_s, heading_error_rad=_field(state, 'heading_error'),
                            speed_deviation_rad=_field(state, 'speed_deviation'), alpha_rad=_field(state, 'alpha'),
                            beta_rad=beta, gamma_rad=gamma, amplitude_rad=amplitude,
                            correction_rad=_field(state, 'correction') if hasattr(state[0], 'correction') else None,
                            residual_error_rad=_field(state, 'residual_error')
                            if hasattr(state[0], 'residual_error') else None)


def _planned_spans(scenario, t_first_s: float, t_last_s: float) -> tuple:
    """The scenario's segments that the record reaches, clipped to it."""
    from gyrocompass_sim.analysis import run_figure
    from gyrocompass_sim.physics.motion import SegmentKind

    spans = []
    for p in scenario.route.planned:
        if p.start_time_s >= t_last_s or p.end_time_s <= t_first_s:
            continue
        end = min(p.end_time_s, t_last_s)
        end_speed = p.segment.end_speed_mps if p.segment.kind == SegmentKind.ACCELERATE else p.start.speed_mps
        spans.append(run_figure.SegmentSpan(p.index, p.segment.kind, p.start_time_s, end, p.turn_rate_rad_s,
                                      p.start.speed_mps, end_speed))
    return tuple(spans)


def _stability(scenario, spans, series, state: list, notes: list) -> tuple:
    """Each segment's slowest decay rate (and a turn's multipliers), as SegmentStability."""
    import numpy as np

    from gyrocompass_sim.analysis import run_figure

    if scenario is not None:
        try:
            from gyrocompass_sim.stability.report import scenario_reports
        except ImportError:
            notes.append('gyrocompass_sim.stability.report is not installed: no Floquet multipliers')
        else:
            shown = {s.index for s in spans}
            return tuple(run_figure.SegmentStability.from_report(r) for r in scenario_reports(scenario)
                         if r.segment_index in shown)
    try:
        from gyrocompass_sim.physics.koshlyakov import Damping
        from gyrocompass_sim.physics.stability_frozen import frozen_analysis
    except ImportError:
        notes.append('gyrocompass_sim.physics.stability_frozen is not installed: no decay envelope')
        return ()
    omega = _field(state, 'omega')
    damping = Damping(float(state[0].damping_b1), float(state[0].damping_b2))
    nu = float(state[0].schuler_frequency)
    out = []
    for span in spans:
        inside = (series.t_s >= span.start_s) & (series.t_s < span.end_s)
        if not inside.any():
            continue
        frozen = frozen_analysis(float(np.mean(omega[inside])), nu, damping)
        out.append(run_figure.SegmentStability(span.index, frozen.slowest_decay_rate_per_s, frozen.verdict))
    return tuple(out)


def _slow_motion(scenario, latitude_rad: float, series, notes: list):
    """Bashirov's (4.8) about the equilibria, and the swing of the recorded orbit; None
    without the configuration (the gyro's parameters) or the physics."""
    from gyrocompass_sim.analysis import run_figure

    if scenario is None or not math.isfinite(latitude_rad):
        notes.append('no configuration: the phase portrait has no level curves of (4.8)')
        return None
    try:
        from gyrocompass_sim.physics import bashirov_periods
        from gyrocompass_sim.physics.bashirov import bashirov_system
    except ImportError:
        notes.append('gyrocompass_sim.physics.bashirov_periods is not installed: no level curves of (4.8)')
        return None
    try:
        system = bashirov_system(scenario.nonlinear.parameters, latitude_rad, scenario.earth)
    except ValueError as error:
        notes.append(f'the Bashirov parameters do not load ({one_line(error)}): no level curves of (4.8)')
        return None
    phi10, n0 = -float(series.alpha_rad[0]), float(series.beta_rad[0])
    orbit = bashirov_periods.slow_orbit(system, phi10, n0)
    swing = (bashirov_periods.azimuth_amplitude(system, phi10, n0)
             if bashirov_periods.slow_motion_case(system, phi10, n0) == 'oscillation' else math.pi)
    return run_figure.SlowMotionField.from_orbit(orbit, swing)
