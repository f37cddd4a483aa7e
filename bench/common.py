"""Helpers of the benchmarks: ROS processes on loopback in a private domain, RSS, timing, a receiver.

Every process a benchmark starts gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a
ROS domain of the benchmark run's own (:func:`ros_env`), so no traffic leaves the machine
and no other ROS 2 graph on it (a test run, a developer's nodes) subscribes to the same topics.

The receiver (``python -m bench.common receive ...``) is the subscriber "in another process"
of the live benchmarks: raw subscriptions (no deserialisation: the stamp and the sequence
number are read straight from the CDR bytes), reliable KEEP_ALL QoS (so the node's wait for
acknowledgements paces it to this subscriber) on rclpy's EventsExecutor, the fastest Python
executor here.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import threading
import time

from gyrocompass_sim.sim import topics
from gyrocompass_sim.sim.stamps import ns_from_sec_nanosec

REPO = Path(__file__).resolve().parents[1]
RESULTS_PATH = REPO / 'bench' / 'results.json'
CONFIG_DIR = REPO / 'config'
# Domains 150..229: apart from the test suite's (1..100, tests/conftest.py) and the default 0.
_DOMAIN_BASE, _DOMAIN_SPAN = 150, 80


def private_domain_id() -> int:
    """This benchmark run's ROS domain: chosen once (from the pid) and inherited by its children."""
    if 'GYRO_BENCH_DOMAIN_ID' not in os.environ:
        os.environ['GYRO_BENCH_DOMAIN_ID'] = str(_DOMAIN_BASE + os.getpid() % _DOMAIN_SPAN)
    return int(os.environ['GYRO_BENCH_DOMAIN_ID'])


def ros_env(domain_id: int | None = None, **extra: str) -> dict:
    """The environment of a ROS process started by a benchmark: loopback only, a private domain."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(private_domain_id() if domain_id is None else domain_id)
    env.setdefault('PYTHONUNBUFFERED', '1')
    env.update(extra)
    return env


def use_private_domain() -> None:
    """Put this process itself on loopback and in the private domain (before rclpy.init)."""
    os.environ.update({k: ros_env()[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})


def executable(name: str) -> str:
    """An executable of the package, where ``ros2 run`` finds it (lib/gyrocompass_sim/)."""
    try:
        from ament_index_python.packages import get_package_prefix
        prefix = Path(get_package_prefix('gyrocompass_sim'))
    except Exception:  # noqa: BLE001 - not sourced: the workspace of this checkout
        prefix = REPO / 'install' / 'gyrocompass_sim'
    return str(prefix / 'lib' / 'gyrocompass_sim' / name)


def ros_args(params_file: Path | str | None = None, **params) -> list:
    """``--ros-args [--params-file F] -p name:=value ...``; dotted names as ``start__latitude_deg``."""
    out = ['--ros-args']
    if params_file is not None:
        out += ['--params-file', str(params_file)]
    for name, value in params.items():
        name = name.replace('__', '.')
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(json.dumps(v) for v in value) + ']'
        else:
            text = str(value)
        out += ['-p', f'{name}:={text}']
    return out


def start(argv: list, env: dict | None = None, log: Path | None = None, **kw) -> subprocess.Popen:
    """Start a process (in this one's process group, so ``python -m bench`` can end a benchmark and
    everything it started at once, and sent SIGTERM by the kernel if this process dies, however);
    output to ``log``, else discarded."""
    from gyrocompass_sim.processes import die_with_parent

    out = open(log, 'w') if log is not None else subprocess.DEVNULL  # noqa: SIM115
    try:
        return subprocess.Popen(argv, env=env or ros_env(), stdout=out, stderr=subprocess.STDOUT,
                                preexec_fn=die_with_parent, **kw)
    finally:
        if log is not None:
            out.close()


def publish_to_receiver(publisher_argv: list, receiver_options: dict, tmp: Path, tag: str,
                        timeout_s: float) -> tuple[dict, float]:
    """Start a receiver (``receiver_argv(out, **receiver_options)``), then the publisher; wait for
    both, stopping whichever is left. Returns (the receiver's JSON, the publisher's wall seconds);
    RuntimeError with the end of its log if the publisher failed."""
    from gyrocompass_sim.processes import stop_process

    out = tmp / f'{tag}.json'
    receiver = start(receiver_argv(out, **receiver_options), log=tmp / f'{tag}.receiver.log')
    try:
        t0 = time.monotonic()
        publisher = start(publisher_argv, log=tmp / f'{tag}.publisher.log')
        try:
            status = publisher.wait(timeout=timeout_s)
        finally:
            stop_process(publisher)
        publisher_wall_s = time.monotonic() - t0
        receiver.wait(timeout=60.0)
    finally:
        stop_process(receiver)
    if status != 0:
        raise RuntimeError(f'{tag}: the publisher exited {status}: {(tmp / f"{tag}.publisher.log").read_text()[-500:]}')
    return json.loads(out.read_text()), publisher_wall_s


def rss_bytes(pid: int) -> int | None:
    """Resident set size of ``pid`` (VmRSS of /proc/<pid>/status), None once it has gone."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) * 1024
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


class RssSampler:
    """Samples the RSS of some processes every ``period_s`` on a thread: ``samples[name]`` = [(t, bytes)]."""

    def __init__(self, pids: dict, period_s: float = 1.0):
        self.pids = dict(pids)
        self.period_s = period_s
        self.samples = {name: [] for name in self.pids}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._t0 = time.monotonic()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.sample()
            self._stop.wait(self.period_s)

    def sample(self) -> None:
        t = time.monotonic() - self._t0
        for name, pid in self.pids.items():
            rss = rss_bytes(pid)
            if rss is not None:
                self.samples[name].append((t, rss))

    def __enter__(self) -> RssSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def rss_growth(samples: list, warmup_fraction: float = 0.2, min_warmup_s: float = 0.0) -> dict:
    """RSS growth over a run after its warm-up: (peak after warm-up - RSS at the end of warm-up) / that.

    The warm-up (imports, DDS discovery, the first chunks and caches) is the first
    ``warmup_fraction`` of the run's time, and at least ``min_warmup_s``. Also reports the
    start, the peak and the end.
    """
    if len(samples) < 2:
        return {'rss_growth': None, 'samples': len(samples)}
    t_first, t_last = samples[0][0], samples[-1][0]
    t_warm = t_first + max((t_last - t_first) * warmup_fraction, min_warmup_s)
    k = next((i for i, (t, _) in enumerate(samples) if t >= t_warm), len(samples) - 1)
    k = min(max(k, 1), len(samples) - 1)
    values = [rss for _, rss in samples]
    base = values[k - 1]
    peak = max(values[k:])
    return {'rss_growth': (peak - base) / base, 'warmup_s': samples[k - 1][0] - t_first,
            'rss_after_warmup_mib': base / 2**20, 'rss_peak_mib': max(values) / 2**20,
            'rss_end_mib': values[-1] / 2**20, 'rss_first_mib': values[0] / 2**20, 'samples': len(values)}


def percentile(values, q: float) -> float:
    """The q-th percentile (0..100), linear interpolation, of a non-empty sequence."""
    s = sorted(values)
    if not s:
        return float('nan')
    x = (len(s) - 1) * q / 100.0
    i = int(x)
    j = min(i + 1, len(s) - 1)
    return s[i] + (s[j] - s[i]) * (x - i)


def write_params_file(path: Path, values: dict, node: str = 'gyrocompass_node') -> Path:
    """A ROS 2 parameter file with dotted names nested as the node's YAML files nest them."""
    import yaml

    tree: dict = {}
    for name, value in values.items():
        *parents, leaf = name.split('.')
        node_tree = tree
        for p in parents:
            node_tree = node_tree.setdefault(p, {})
        node_tree[leaf] = value
    path.write_text(yaml.safe_dump({node: {'ros__parameters': tree}}, sort_keys=True))
    return path


def scenario_values(config: str = 'default.yaml', **overrides) -> dict:
    """The parameter values of a scenario in config/, with overrides (dotted names)."""
    from gyrocompass_sim.sim.scenario import read_parameter_file

    values = read_parameter_file(CONFIG_DIR / config)
    values.update(overrides)
    return values


# --- the receiver (runs in its own process) -----------------------------------------------------

STATE, MOTION, HEADING, IMU, NMEA, STABILITY = (topics.STATE, topics.MOTION, topics.HEADING, topics.IMU, topics.NMEA,
                                                topics.STABILITY)
# Every topic gyrocompass_node publishes (NMEA even when nmea.rate_hz is 0): its
# wait_for_subscribers counts the subscribers of each, so a receiver that lets the node
# start takes them all.
NODE_TOPICS = (HEADING, IMU, STATE, MOTION, NMEA)
_SEQUENCED = (STATE, MOTION)


def stamp_ns_of(raw: bytes) -> int:
    """header.stamp of a CDR message that starts with a std_msgs/Header, ns."""
    return ns_from_sec_nanosec(*struct.unpack_from('<iI', raw, 4))


def sequence_of(raw: bytes) -> int:
    """The uint64 ``sequence`` right after the header (GyroState, ShipMotion), from the CDR bytes.

    CDR: 4 bytes of encapsulation, the stamp (8), frame_id (uint32 length, the characters with
    their NUL), then the uint64 aligned to 8 counted from the end of the encapsulation.
    """
    (n,) = struct.unpack_from('<I', raw, 12)
    return struct.unpack_from('<Q', raw, 4 + ((12 + n + 7) // 8) * 8)[0]


class _Track:
    __slots__ = ('count', 'gaps', 'lost', 'duplicates', 'last_seq', 'first_recv_ns', 'last_recv_ns',
                 'first_stamp_ns', 'last_stamp_ns', 'recv', 'stamps')

    def __init__(self):
        self.count = self.gaps = self.lost = self.duplicates = 0
        self.last_seq = None
        self.first_recv_ns = self.last_recv_ns = self.first_stamp_ns = self.last_stamp_ns = None
        self.recv, self.stamps = [], []


class _Receiver:
    """What the receiver counts per topic (:class:`_Track`), and when it is done: the expected
    count reached on ``expect_topic``, or the publisher gone (or nothing received) for long enough.

    ``done`` is an rclpy Future, set True when the expected count is reached, False otherwise.
    """

    def __init__(self, args, done, count_publishers):
        self.args = args
        self.tracks = {t: _Track() for t in args.topics}
        self.keep = set(args.keep_times)
        self.done = done
        self.clock = time.time_ns if args.clock == 'wall' else time.monotonic_ns
        self._count_publishers = count_publishers
        self._started = time.monotonic()
        self._last_total = 0
        self._last_activity = time.monotonic()

    def callback_for(self, topic: str):
        """The raw subscription callback of ``topic``: counts, stamps, sequence gaps."""
        track = self.tracks[topic]
        sequenced = topic in _SEQUENCED
        keeping = topic in self.keep
        stamped = topic != NMEA  # a std_msgs/String has no header
        clock, done = self.clock, self.done
        expect = self.args.expect if topic == self.args.expect_topic else 0

        def callback(raw):
            now = clock()
            track.count += 1
            if track.first_recv_ns is None:
                track.first_recv_ns = now
            track.last_recv_ns = now
            if stamped:
                st = stamp_ns_of(raw)
                if track.first_stamp_ns is None:
                    track.first_stamp_ns = st
                track.last_stamp_ns = st
                if keeping:
                    track.recv.append(now)
                    track.stamps.append(st)
            if sequenced:
                seq = sequence_of(raw)
                last = track.last_seq
                if last is not None:
                    if seq == last + 1:
                        pass
                    elif seq > last + 1:
                        track.gaps += 1
                        track.lost += seq - last - 1
                    else:
                        track.duplicates += 1
                track.last_seq = seq
            if expect and track.count >= expect and not done.done():
                done.set_result(True)

        return callback

    def on_timer(self) -> None:
        """Every 0.2 s: done (False) once idle for 0.5 s after the publisher left, idle for
        ``idle_timeout``, or past ``max_s``."""
        args = self.args
        total = sum(t.count for t in self.tracks.values())
        now = time.monotonic()
        if total != self._last_total:
            self._last_total = total
            self._last_activity = now
        idle = now - self._last_activity
        gone = total and self._count_publishers(args.expect_topic) == 0
        over_time = args.max_s and now - self._started > args.max_s
        if (gone and idle > 0.5) or idle > args.idle_timeout or over_time:
            if not self.done.done():
                self.done.set_result(False)

    def result(self) -> dict:
        """The JSON the receiver writes: per topic, its counts and first/last times (and all of
        them for the ``keep_times`` topics)."""
        out = {}
        for topic, t in self.tracks.items():
            out[topic] = {'count': t.count, 'gaps': t.gaps, 'lost': t.lost, 'duplicates': t.duplicates,
                          'last_sequence': t.last_seq, 'first_recv_ns': t.first_recv_ns,
                          'last_recv_ns': t.last_recv_ns, 'first_stamp_ns': t.first_stamp_ns,
                          'last_stamp_ns': t.last_stamp_ns}
            if topic in self.keep:
                out[topic]['recv_ns'] = t.recv
                out[topic]['stamps_ns'] = t.stamps
        return out


def _receiver_qos(kind: str):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if kind == 'best_effort':
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def _receive(args) -> int:
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    from gyrocompass_sim.bag.reader import message_class

    types = {**topics.SIMULATION_TOPICS, **topics.STABILITY_TOPICS,
             **dict(pair.split('=', 1) for pair in args.types)}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node('bench_receiver')
    qos = _receiver_qos(args.qos)
    done = Future()
    receiver = _Receiver(args, done, node.count_publishers)
    # The state subscription last: the node waits for it to match, and by then the others
    # (announced earlier in the same participant) have matched too.
    for topic in sorted(args.topics, key=lambda t: t == STATE):
        node.create_subscription(message_class(types[topic]), topic, receiver.callback_for(topic), qos, raw=True)
    node.create_timer(0.2, receiver.on_timer)
    executor = EventsExecutor()
    executor.add_node(node)
    if args.ready:
        Path(args.ready).touch()
    # With no timeout, EventsExecutor.spin_until_future_complete (rclpy 7.1) never runs a
    # callback; with one it does. Signals are ours: rclpy's would leave spin hanging.
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, lambda *_: done.done() or done.set_result(False))
    while not done.done():
        executor.spin_until_future_complete(done, timeout_sec=0.5)
    Path(args.out).write_text(json.dumps(receiver.result()))
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def receiver_argv(out: Path, topics=NODE_TOPICS, *, keep_times=(), expect: int = 0,
                  expect_topic: str = STATE, idle_timeout_s: float = 30.0, clock: str = 'monotonic',
                  qos: str = 'reliable', ready: Path | None = None, max_s: float = 0.0,
                  types: dict | None = None) -> list:
    """The receiver's command line; ``types``: the type of each topic that is not the simulation's."""
    argv = [sys.executable, '-m', 'bench.common', 'receive', '--out', str(out), '--topics', *topics,
            '--expect', str(expect), '--expect-topic', expect_topic, '--idle-timeout', str(idle_timeout_s),
            '--clock', clock, '--qos', qos, '--max-s', str(max_s)]
    if keep_times:
        argv += ['--keep-times', *keep_times]
    if ready is not None:
        argv += ['--ready', str(ready)]
    if types:
        argv += ['--types', *(f'{topic}={kind}' for topic, kind in types.items())]
    return argv


def wait_for_graph(topic: str, subscribers: int, timeout_s: float = 60.0) -> bool:
    """Wait until ``topic`` has ``subscribers`` subscribers on the graph (e.g. a node has started)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    use_private_domain()
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = Node('bench_graph_probe', context=context)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if node.count_subscribers(topic) >= subscribers:
                return True
            time.sleep(0.05)
        return False
    finally:
        context.try_shutdown()


def wait_for_file(path: Path, timeout_s: float, proc: subprocess.Popen | None = None) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists():
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m bench.common')
    sub = parser.add_subparsers(dest='command', required=True)
    r = sub.add_parser('receive', help='subscribe raw and count, as the live benchmarks need')
    r.add_argument('--out', required=True)
    r.add_argument('--topics', nargs='+', required=True)
    r.add_argument('--keep-times', nargs='*', default=[])
    r.add_argument('--expect', type=int, default=0)
    r.add_argument('--expect-topic', default=STATE)
    r.add_argument('--idle-timeout', type=float, default=30.0)
    r.add_argument('--max-s', type=float, default=0.0)
    r.add_argument('--clock', choices=('wall', 'monotonic'), default='monotonic')
    r.add_argument('--qos', choices=('reliable', 'best_effort'), default='reliable')
    r.add_argument('--ready')
    r.add_argument('--types', nargs='*', default=[], help='TOPIC=TYPE of topics other than the simulation\'s')
    args = parser.parse_args(argv)
    if 'ROS_DOMAIN_ID' not in os.environ:
        use_private_domain()
    return _receive(args)


if __name__ == '__main__':
    sys.exit(main())
