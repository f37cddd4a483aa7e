"""``gyrocompass run CONFIG.yaml --out BAG [--duration S] [--namespace NS] [--track FILE]``: the headless batch mode.

With ``--track`` the ship follows a recorded voyage (an NMEA 0183 log, a CSV or a GPX
file, or the ``/ship/motion`` of another run's bag as a CSV track; ``motion.source``
becomes ``track``), and the bag embeds the file.
"""

from __future__ import annotations

import sys

PROG = 'gyrocompass run'


def register(subparsers) -> None:
    p = subparsers.add_parser('run', help='simulate a scenario straight into a bag, as fast as possible',
                              description='Run the simulation of a parameter file headless and write '
                              'what the nodes would publish into a rosbag2 (MCAP) directory.')
    p.add_argument('config', metavar='CONFIG.yaml', help='the node parameter file of the scenario')
    p.add_argument('--out', required=True, metavar='BAG', help='bag directory to create')
    p.add_argument('--duration', type=float, metavar='S',
                   help='simulated seconds (default: duration_s, else the end of the last manoeuvre)')
    p.add_argument('--namespace', default='/', metavar='NS',
                   help='the namespace the compass runs in: its topics go under NS/gyrocompass/ (default: /)')
    p.add_argument('--track', metavar='FILE',
                   help='follow the motion of a track file (.nmea/.log/.txt, .csv, .gpx), or the /ship/motion '
                   'of a bag directory, instead of the maneuvers')
    p.set_defaults(func=run)


def _error(message: str) -> int:
    print(f'{PROG}: error: {message}', file=sys.stderr)
    return 2


def run(args) -> int:
    import math
    from pathlib import Path

    from gyrocompass_sim.bag.errors import BagError
    from gyrocompass_sim.bag.batch import run_to_bag
    from gyrocompass_sim.processes import StopSignals
    from gyrocompass_sim.sim.stamps import resolve_epoch_ns
    from gyrocompass_sim.sim.params import ConfigError, MotionSource
    from gyrocompass_sim.sim.scenario import load_scenario
    from gyrocompass_sim.sim.simulator import SimulationDiverged

    from gyrocompass_sim.sim.topics import check_namespace, resolve

    try:
        check_namespace(args.namespace)
    except ValueError as err:
        return _error(f'--namespace: {err}')
    overrides = {}
    if args.duration is not None:
        if not math.isfinite(args.duration) or args.duration <= 0.0:
            return _error(f'--duration {args.duration}: must be a finite number of seconds > 0')
        overrides['duration_s'] = args.duration
    if args.track is not None:
        overrides['motion.source'] = 'track'
    records, epoch_ns = {}, None
    try:
        scenario = load_scenario(args.config, overrides, node=resolve('gyrocompass_node', args.namespace))
        source = MotionSource(scenario.parameter_dict['motion.source'])
        no_file = args.track is None and not scenario.parameter_dict['motion.track_file']
        if source in (MotionSource.ROS, MotionSource.NMEA) or (source is MotionSource.TRACK and no_file):
            return _error(f'{args.config}: motion.source is {source.value!r}: the batch mode follows measured motion '
                          'only from a file; give --track FILE (or motion.track_file)')
        if source is MotionSource.TRACK:
            from gyrocompass_sim.motion.follow import follow_track, follow_track_file
            from gyrocompass_sim.sim.records import TRACK_RECORD_NAME
            if args.track is not None and Path(args.track).is_dir():
                # A bag: follow its /ship/motion, embedded as a CSV track.
                from gyrocompass_sim.bag.motion_track import track_csv_of_bag
                followed = follow_track(scenario, track_csv_of_bag(Path(args.track)), f'{Path(args.track).name}.csv')
            else:
                followed = follow_track_file(scenario, args.track)
            for line in followed.read.summary():
                print(f'{PROG}: warning: {line}', file=sys.stderr)
            scenario, epoch_ns, records = followed.scenario, followed.epoch_ns, {TRACK_RECORD_NAME: followed.record}
    except ConfigError as err:
        return _error(str(err))
    if not math.isfinite(scenario.end_time_s):
        return _error(f'{args.config} runs until stopped (duration_s 0, no manoeuvres): give --duration')
    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        return _error(f'{out} already exists; choose a new bag directory')
    total = math.floor(scenario.end_time_s * scenario.publish_rate_hz + 1e-9) + 1
    bar = _progress_bar(total)
    # SIGINT and SIGTERM end the run after the chunk of samples in progress, with the bag
    # finished: never a signal in the middle of a write.
    stop = StopSignals()
    try:
        with stop:
            result = run_to_bag(scenario, out, resolve_epoch_ns(scenario.epoch_s) if epoch_ns is None else epoch_ns,
                                bar.update if bar else None, namespace=args.namespace, records=records,
                                should_stop=lambda: stop.requested)
    except SimulationDiverged as err:
        return _error(f'{err} (the bag holds the run up to there)')
    except (BagError, OSError) as err:
        return _error(f'cannot write {out}: {err}')
    finally:
        if bar:
            bar.close()
    if result.stopped:
        print(f'{PROG}: stopped by {stop.name} after {result.simulated_s:.0f} s simulated; {out} holds the '
              f'run up to there ({result.message_count} messages), finished', file=sys.stderr)
        return stop.exit_status
    print(f'{out}: {result.message_count} messages, {result.sample_count} samples, '
          f'{result.simulated_s:.0f} s simulated in {result.wall_s:.1f} s '
          f'({result.simulated_s / max(result.wall_s, 1e-9):.0f}x real time)')
    return 0


def _progress_bar(total: int):
    """A tqdm bar on a terminal; nothing when stderr is a pipe or a file."""
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit='sample', unit_scale=True, desc='simulating', file=sys.stderr)
