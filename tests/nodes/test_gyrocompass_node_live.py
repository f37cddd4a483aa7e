"""gyrocompass_node following live motion (motion.source ros and nmea): the scripted compass, through the graph.

The scripted route of ``turn_180_then_speed_change.yaml`` shortened to 8 minutes (cruise, a
180 deg turn at 1 deg/s, cruise, a 20 -> 10 kn speed change, cruise) is sampled exactly
(tests/motion/tracks.py) and sent to the installed node as Odometry with NavSatFix at 10 Hz,
as ShipMotion, and as NMEA 0183 datagrams to 127.0.0.1 at 1 Hz and 10 Hz, as fast as the node
takes them (the stamps carry the time): reliable keep-all topics hold what the node has not
taken yet; UDP has no such hold, so the NMEA sender keeps at most UDP_AHEAD datagrams beyond
what the node's output (OUTPUT_LAG_S behind its input) shows it has read. At every sample
received, the heading error is the scripted Simulator's within 0.01 deg and the status is the
same. Bad input gets one log line and the node goes on; input that stops turns /diagnostics
to WARN, and its return back to OK.
"""

from __future__ import annotations

import itertools
import math
import os
import random
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from gyrocompass_msgs.msg import GyroState, Heading, ShipMotion
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from gyrocompass_sim.processes import stop_process
from gyrocompass_sim.sim.params import KNOT_MPS
from gyrocompass_sim.sim.scenario import load_scenario
from gyrocompass_sim.sim.simulator import Simulator
from gyrocompass_sim.sim.stamps import ns_to_sec_nanosec
from gyrocompass_sim.wire.nmea import checksum
from tests.motion.tracks import EPOCH_NS, nmea_lines, scripted_track
from tests.ros_harness import SpunNode

BIN = Path(__file__).resolve().parents[2] / 'install/gyrocompass_sim/lib/gyrocompass_sim'
CONFIG = Path(__file__).resolve().parents[2] / 'config'
DOMAIN_ID = random.Random(os.getpid() + 11).randrange(1, 100)
TRANSPORT = {'ROS_DOMAIN_ID': str(DOMAIN_ID), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
             'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
ENV = dict(os.environ, **TRANSPORT)
EXACT_BOUND_DEG = 0.01   # the README's promise for exact input, as for the track files
OUTPUT_HZ = 1.0          # the node's publish rate: every output second is compared
# The output trails the input by the estimator's window and the labels' min_segment_s (10 s), at most.
OUTPUT_LAG_S = 15.0
UDP_AHEAD = 100         # datagrams: well within a default socket receive buffer
ROUTE = {'maneuvers.durations_s': [60.0, 180.0, 60.0, 120.0, 60.0]}
ZERO_NOISE = {'noise.heading_stddev_deg': 0.0, 'noise.bias_stddev_deg': 0.0, 'noise.quantization_deg': 0.0,
              'gyro.initial_azimuth_error_deg': 0.0, 'epoch_s': EPOCH_NS / 1e9}
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

pytestmark = pytest.mark.skipif(not (BIN / 'gyrocompass_node').exists(), reason='the workspace is not built')


def scripted(rate_hz: float):
    return load_scenario(CONFIG / 'turn_180_then_speed_change.yaml', {**ROUTE, **ZERO_NOISE,
                                                                       'publish_rate_hz': rate_hz})


@pytest.fixture(scope='module')
def route():
    """The scripted run at the output rate (t -> heading error, status), and the exact tracks at 1 and 10 Hz."""
    blocks = list(Simulator(scripted(OUTPUT_HZ)))
    t = np.concatenate([b.t_s for b in blocks])
    expected = {round(float(x) * OUTPUT_HZ): (float(e), int(s)) for x, e, s in zip(
        t, np.concatenate([b.heading_error_rad for b in blocks]), np.concatenate([b.status for b in blocks]))}
    ten = scripted(10.0)
    return expected, {10.0: scripted_track(ten, 10.0), 1.0: scripted_track(ten, 1.0)}, ten


class Feeder(SpunNode):
    """The test's side of the graph: the input publishers, the node's outputs as they arrive."""

    def __init__(self) -> None:
        super().__init__('live_feeder', DOMAIN_ID, TRANSPORT)
        self.states: list = []
        self.headings: list = []
        self.diagnostics: list = []
        with self.lock:
            node = self.node
            self.odom = node.create_publisher(Odometry, '/odom', KEEP_ALL)
            self.fix = node.create_publisher(NavSatFix, '/fix', KEEP_ALL)
            self.ship = node.create_publisher(ShipMotion, '/other/ship/motion', KEEP_ALL)
            node.create_subscription(GyroState, '/gyrocompass/state', self.states.append, KEEP_ALL)
            node.create_subscription(Heading, '/gyrocompass/heading', self.headings.append, KEEP_ALL)
            node.create_subscription(Imu, '/gyrocompass/imu', lambda _: None, KEEP_ALL)
            node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append, 10)

    def clear(self) -> None:
        with self.lock:
            self.states.clear()
            self.headings.clear()
            self.diagnostics.clear()

    def last_output_ns(self) -> int:
        return self.states[-1].header.stamp.sec * 1_000_000_000 + self.states[-1].header.stamp.nanosec \
            if self.states else EPOCH_NS


@pytest.fixture(scope='module')
def feeder():
    f = Feeder()
    yield f
    f.close()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def start_node(scenario, **parameters) -> subprocess.Popen:
    """The installed node on ``scenario``'s start, following live motion; ``parameters`` as -p name:=value."""
    values = {'publish_rate_hz': OUTPUT_HZ, 'publish_ship': False, 'nmea.rate_hz': 0.0, 'wait_for_subscribers': 1,
              'start.latitude_deg': math.degrees(scenario.start.latitude_rad),
              'start.heading_deg': math.degrees(scenario.start.heading_rad),
              'start.speed_kn': scenario.start.speed_mps / KNOT_MPS,
              **{k: v for k, v in ZERO_NOISE.items() if k != 'epoch_s'}, **parameters}
    args = []
    for name, value in values.items():
        text = ('true' if value else 'false') if isinstance(value, bool) else str(value) or "''"
        args += ['-p', f'{name}:={text}']
    return subprocess.Popen([str(BIN / 'gyrocompass_node'), '--ros-args', *args], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_until(condition, proc: subprocess.Popen, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, what
        time.sleep(0.01)


def stop(proc: subprocess.Popen) -> tuple:
    status = stop_process(proc, signal.SIGINT) if proc.poll() is None else proc.returncode
    return status, proc.stderr.read()


def stamp(msg, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = (int(x) for x in ns_to_sec_nanosec(ns))


def odometry(s, frame: str = 'odom', child: str = 'base_link') -> Odometry:
    """An Odometry of a motion sample on REP-105 (yaw = pi/2 - heading in ENU, the velocity in FLU)."""
    msg = Odometry()
    stamp(msg, s.stamp_ns)
    msg.header.frame_id, msg.child_frame_id = frame, child
    yaw = math.pi / 2 - s.heading_rad
    v_n, v_e = s.speed_mps * math.cos(s.course_rad), s.speed_mps * math.sin(s.course_rad)
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    msg.twist.twist.linear.x = v_e * math.cos(yaw) + v_n * math.sin(yaw)
    msg.twist.twist.linear.y = -v_e * math.sin(yaw) + v_n * math.cos(yaw)
    return msg


def navsatfix(s) -> NavSatFix:
    msg = NavSatFix(latitude=math.degrees(s.latitude_rad), longitude=math.degrees(s.longitude_rad),
                    status=NavSatStatus(status=NavSatStatus.STATUS_FIX, service=NavSatStatus.SERVICE_GPS))
    stamp(msg, s.stamp_ns)
    return msg


def ship_motion(s) -> ShipMotion:
    msg = ShipMotion(latitude=s.latitude_rad, longitude=s.longitude_rad, heading=s.heading_rad, speed=s.speed_mps,
                     v_north=s.speed_mps * math.cos(s.course_rad), v_east=s.speed_mps * math.sin(s.course_rad))
    stamp(msg, s.stamp_ns)
    return msg


def nmea_datagrams(track) -> list:
    """One datagram per epoch: its RMC and HDT, exact to 1e-9 (tests/motion/tracks.py)."""
    lines = nmea_lines(track, 'rmc', heading='HDT')
    return [f'{a}\r\n{b}\r\n'.encode() for a, b in zip(lines[::2], lines[1::2])]


class Sender:
    """Sends one input per motion sample; datagrams at most UDP_AHEAD ahead of what the node has read."""

    def __init__(self, feeder: Feeder, kind: str, port: int = 0):
        self.feeder, self.kind, self.port = feeder, kind, port
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if kind == 'nmea' else None

    def send(self, samples, datagrams=None, proc=None) -> None:
        f = self.feeder
        spacing_ns = samples[1].stamp_ns - samples[0].stamp_ns
        ahead_ns = OUTPUT_LAG_S * 1e9 + UDP_AHEAD * spacing_ns
        for i, s in enumerate(samples):
            while self.udp is not None and s.stamp_ns - f.last_output_ns() > ahead_ns:
                assert proc is None or proc.poll() is None, proc.communicate()
                time.sleep(0.002)
            if self.kind == 'odometry':
                f.fix.publish(navsatfix(s))
                f.odom.publish(odometry(s))
            elif self.kind == 'ship_motion':
                f.ship.publish(ship_motion(s))
            else:
                self.udp.sendto(datagrams[i], ('127.0.0.1', self.port))

    def close(self) -> None:
        if self.udp is not None:
            self.udp.close()


def follow(feeder: Feeder, kind: str, track, timeout_s: float = 60.0) -> tuple:
    """Run the node on ``kind`` of input carrying ``track``; (exit status, stderr, states, headings)."""
    feeder.clear()
    port = free_udp_port()
    parameters = {'ship_motion': {'motion.source': 'ros', 'motion.input': 'ship_motion',
                                  'motion.ship_motion_topic': '/other/ship/motion'},
                  'odometry': {'motion.source': 'ros', 'motion.odometry_topic': '/odom',
                               'motion.navsatfix_topic': '/fix'},
                  'nmea': {'motion.source': 'nmea', 'motion.nmea_bind_port': port}}[kind]
    proc = start_node(scripted(10.0), **parameters)
    sender = Sender(feeder, kind, port)
    samples = list(track.samples())
    try:
        if kind == 'nmea':
            wait_until(lambda: feeder.diagnostics, proc, 30.0, 'the node did not start listening')
        else:
            publisher = {'odometry': feeder.odom, 'ship_motion': feeder.ship}[kind]
            wait_until(lambda: publisher.get_subscription_count() > 0, proc, 30.0, 'the node did not subscribe')
        if kind == 'odometry':  # the first fix ahead of the first Odometry, so that the first sample has a position
            feeder.fix.publish(navsatfix(samples[0]))
            time.sleep(0.3)
        deadline = time.monotonic() + timeout_s
        sender.send(samples, nmea_datagrams(track) if kind == 'nmea' else None, proc)
        last = samples[-1].stamp_ns
        # The output lags the input by the estimator's window (and NMEA's one epoch): wait until it is quiet.
        count, quiet_since = -1, time.monotonic()
        while time.monotonic() - quiet_since < 1.0 and time.monotonic() < deadline:
            if len(feeder.states) != count:
                count, quiet_since = len(feeder.states), time.monotonic()
            time.sleep(0.05)
        assert feeder.last_output_ns() > last - 10e9, 'the output stopped short of the input'
    finally:
        status, stderr = stop(proc)
        sender.close()
    with feeder.lock:
        return status, stderr, list(feeder.states), list(feeder.headings)


CASES = [('odometry', 10.0), ('ship_motion', 10.0), ('nmea', 1.0), ('nmea', 10.0)]


@pytest.mark.parametrize('kind, rate_hz', CASES, ids=[f'{k}-{r:g}Hz' for k, r in CASES])
def test_live_input_gives_the_scripted_compass(feeder, route, kind, rate_hz):
    expected, tracks, _ = route
    status, stderr, states, headings = follow(feeder, kind, tracks[rate_hz])
    assert status == 0 and 'Traceback' not in stderr, stderr
    sequences = [s.sequence for s in states]
    # Every output sample from the first on, none lost or repeated, to within the lag of the route's end.
    assert sequences == list(range(len(states))) and len(states) >= (len(expected) - 10), len(states)
    assert [h.header.stamp for h in headings] == [s.header.stamp for s in states]
    for state, heading in zip(states, headings):
        t_s = (state.header.stamp.sec * 1_000_000_000 + state.header.stamp.nanosec - EPOCH_NS) * 1e-9
        error, scripted_status = expected[round(t_s * OUTPUT_HZ)]
        assert math.degrees(abs(state.heading_error - error)) <= EXACT_BOUND_DEG, t_s
        assert heading.status == scripted_status, t_s
        assert state.motion_input == GyroState.MOTION_LIVE


def one_line(stderr: str, text: str) -> None:
    lines = [line for line in stderr.splitlines() if text in line]
    assert len(lines) == 1, (text, stderr)


def test_bad_odometry_gets_one_line_each_and_the_node_goes_on(feeder, route):
    _, tracks, _ = route
    samples = list(tracks[10.0].samples())[:400]
    feeder.clear()
    proc = start_node(scripted(10.0), **{'motion.source': 'ros', 'motion.odometry_topic': '/odom',
                                         'motion.navsatfix_topic': '', 'motion.lag_s': 0.0})
    try:
        wait_until(lambda: feeder.odom.get_subscription_count() > 0, proc, 30.0, 'the node did not subscribe')
        good = samples[:100]
        for s in good:
            feeder.odom.publish(odometry(s))
        wrong_frame = odometry(samples[100], frame='map')
        nan = odometry(samples[100])
        nan.twist.twist.linear.x = math.nan
        backwards = odometry(samples[50])
        for _ in range(10):  # rate-limited: ten of each, one line each
            for msg in (wrong_frame, nan, backwards):
                feeder.odom.publish(msg)
        for s in samples[100:]:
            feeder.odom.publish(odometry(s))
        wait_until(lambda: feeder.last_output_ns() >= samples[-1].stamp_ns - 5e9, proc, 30.0,
                   'no output after the bad input')
        assert proc.poll() is None
    finally:
        status, stderr = stop(proc)
    assert status == 0 and 'Traceback' not in stderr, stderr
    one_line(stderr, "frame_id 'map', child_frame_id 'base_link'; motion.world_frame is 'odom'")
    one_line(stderr, 'a field is NaN or inf')
    one_line(stderr, 'backwards or repeated')
    with feeder.lock:
        assert [s.sequence for s in feeder.states] == list(range(len(feeder.states)))


def test_bad_nmea_gets_one_line_each_and_the_node_goes_on(feeder, route):
    _, tracks, _ = route
    track = tracks[1.0]
    datagrams = nmea_datagrams(track)[:60]
    void = nmea_lines(track, 'rmc', heading='')[30].replace(',A,', ',V,', 1)
    body, _ = void[1:].split('*')
    void = f'${body}*{checksum(body)}'
    bad_checksum = datagrams[31].decode().splitlines()[0][:-2] + '00'
    feeder.clear()
    port = free_udp_port()
    proc = start_node(scripted(10.0), **{'motion.source': 'nmea', 'motion.nmea_bind_port': port})
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp:
            wait_until(lambda: feeder.diagnostics, proc, 30.0, 'the node did not start listening')
            for d in datagrams[:30]:
                udp.sendto(d, ('127.0.0.1', port))
            for _ in range(5):
                udp.sendto(f'{void}\r\n{bad_checksum}\r\n'.encode(), ('127.0.0.1', port))
            for d in datagrams[30:]:
                udp.sendto(d, ('127.0.0.1', port))
                time.sleep(0.005)
            wait_until(lambda: feeder.last_output_ns() >= track.stamp_ns[59] - 6e9, proc, 30.0,
                       'no output after the bad input')
    finally:
        status, stderr = stop(proc)
    assert status == 0 and 'Traceback' not in stderr, stderr
    one_line(stderr, "RMC status 'V': no valid fix")
    one_line(stderr, 'bad checksum (*00')


def test_input_that_stops_turns_diagnostics_to_warn_and_back(feeder, route):
    _, tracks, _ = route
    samples = list(tracks[10.0].samples())
    feeder.clear()
    proc = start_node(scripted(10.0), **{'motion.source': 'ros', 'motion.odometry_topic': '/odom',
                                         'motion.navsatfix_topic': '', 'motion.timeout_s': 0.5})
    try:
        wait_until(lambda: feeder.odom.get_subscription_count() > 0, proc, 30.0, 'the node did not subscribe')
        for s in samples[:50]:
            feeder.odom.publish(odometry(s))
            time.sleep(0.01)
        stopped = time.monotonic()

        def level_of_last():
            with feeder.lock:
                ours = [st for d in feeder.diagnostics for st in d.status if st.name.endswith('motion input')]
            return ours[-1].level[0] if ours else None

        wait_until(lambda: level_of_last() == 1, proc, 10.0, 'no WARN on /diagnostics after the input stopped')
        # The input comes back on the ship's time, which went on while it was silent: after the held motion.
        gap = round((time.monotonic() - stopped + 1.0) * 10.0)
        back = iter(samples[50 + gap:])
        deadline = time.monotonic() + 10.0
        while level_of_last() != 0:  # input goes on until the OK is seen (it would go stale again without)
            assert proc.poll() is None and time.monotonic() < deadline, 'no OK after the input came back'
            feeder.odom.publish(odometry(next(back)))
            time.sleep(0.01)
        for s in itertools.islice(back, 30):  # a little more, so that the node is still following when stopped
            feeder.odom.publish(odometry(s))
            time.sleep(0.01)
    finally:
        status, stderr = stop(proc)
    assert status == 0 and 'Traceback' not in stderr, stderr
    # One warning when it went stale (its repeats come 5 s apart), one line when it came back; after
    # the test's input ends it may go stale once more before the node is stopped.
    lines = stderr.splitlines()
    back = [i for i, line in enumerate(lines) if 'following it again' in line]
    assert len(back) == 1, ('recovery lines', stderr)
    assert len([line for line in lines[:back[0]] if 'holding the last motion' in line]) == 1, ('stale lines', stderr)


def test_a_bind_failure_is_one_line_and_exit_2():
    result = subprocess.run([str(BIN / 'gyrocompass_node'), '--ros-args', '-p', 'motion.source:=nmea',
                             '-p', 'motion.nmea_bind_host:=192.0.2.1'], env=ENV, capture_output=True, text=True,
                            timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert 'motion.nmea_bind_host:port = 192.0.2.1:10110: cannot bind' in lines[0]


def test_following_its_own_ship_motion_is_refused():
    result = subprocess.run([str(BIN / 'gyrocompass_node'), '--ros-args', '-p', 'motion.source:=ros',
                             '-p', 'motion.input:=ship_motion'], env=ENV, capture_output=True, text=True, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1 and 'publish_ship false' in lines[0], result.stderr

