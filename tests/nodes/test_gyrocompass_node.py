"""gyrocompass_node in the ROS graph: every topic, its stamps and its units; bad input; signals."""

import math
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import rclpy.executors
from ament_index_python.packages import get_package_prefix
from gyrocompass_msgs.msg import GyroState, Heading, ShipMotion
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from gyrocompass_sim.wire.nmea import checksum
from gyrocompass_sim.nodes.qos_profiles import receiver_qos

NODE = str(Path(get_package_prefix('gyrocompass_sim')) / 'lib' / 'gyrocompass_sim' / 'gyrocompass_node')
RATE_HZ = 5.0
DURATION_S = 400.0
TURN_FILE = """gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 5.0
    real_time_factor: 0.0
    duration_s: 400.0
    wait_for_subscribers: 1
    epoch_s: 1700000000.0
    frame_id: gyro_link
    start: {latitude_deg: 55.0, heading_deg: 10.0, speed_kn: 20.0}
    gyro: {initial_azimuth_error_deg: 5.0, initial_tilt_beta_deg: 0.02}
    noise: {heading_stddev_deg: 0.05, quantization_deg: 0.1}
    nmea: {rate_hz: 1.0}
    maneuvers:
      kinds: [cruise, turn, cruise]
      durations_s: [100.0, 180.0, 100.0]
      turn_rates_dps: [0.0, 1.0, 0.0]
      speeds_kn: [20.0, 20.0, 20.0]
"""


SAMPLE_TOPICS = {'heading': '/gyrocompass/heading', 'imu': '/gyrocompass/imu', 'state': '/gyrocompass/state',
                 'motion': '/ship/motion', 'nmea': '/gyrocompass/nmea'}


@pytest.fixture(scope='module')
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


@pytest.fixture(scope='module')
def run(ros, tmp_path_factory):
    """Run the node on a scenario with a turn and collect everything it publishes."""
    params = tmp_path_factory.mktemp('node') / 'turn.yaml'
    params.write_text(TURN_FILE)
    node = rclpy.create_node('test_listener')
    got = {name: [] for name in ('heading', 'imu', 'state', 'motion', 'nmea', 'clock')}
    got['raw'] = {topic: [] for topic in SAMPLE_TOPICS.values()}  # the same messages, as received bytes
    qos = receiver_qos('reliable')
    for name, topic, msg_type in (('heading', '/gyrocompass/heading', Heading), ('imu', '/gyrocompass/imu', Imu),
                                  ('state', '/gyrocompass/state', GyroState), ('motion', '/ship/motion', ShipMotion),
                                  ('nmea', '/gyrocompass/nmea', String), ('clock', '/clock', Clock)):
        node.create_subscription(msg_type, topic, got[name].append, qos)
        if name in SAMPLE_TOPICS:
            node.create_subscription(msg_type, topic, got['raw'][topic].append, qos, raw=True)
    proc = subprocess.Popen([NODE, '--ros-args', '--params-file', str(params)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    # Drain what the node sent before it exited (spin_once takes one message at a time).
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    last, quiet_since = -1, time.monotonic()
    while time.monotonic() - quiet_since < 1.0:
        executor.spin_once(timeout_sec=0.05)
        total = sum(len(v) for v in got.values()) + sum(len(v) for v in got['raw'].values())
        if total != last:
            last, quiet_since = total, time.monotonic()
    executor.remove_node(node)
    _, stderr = proc.communicate(timeout=10)
    node.destroy_node()
    return proc.returncode, stderr, got


def test_node_ends_cleanly_after_its_duration(run):
    returncode, stderr, _ = run
    assert returncode == 0
    assert 'Traceback' not in stderr


def test_every_sample_arrives_on_every_topic_with_exact_stamps(run):
    _, _, got = run
    n = int(DURATION_S * RATE_HZ) + 1
    expected = [1_700_000_000_000_000_000 + round(k * 1e9 / RATE_HZ) for k in range(n)]
    for name in ('heading', 'imu', 'state', 'motion'):
        assert [stamp_ns(m.header) for m in got[name]] == expected, name
    assert [m.sequence for m in got['state']] == list(range(n))
    assert [stamp_ns(type('H', (), {'stamp': c.clock})) for c in got['clock']] == expected
    assert all(m.header.frame_id == 'gyro_link' for m in got['heading'] + got['imu'] + got['state'])


def test_the_node_publishes_the_batch_mode_s_bytes(run, tmp_path):
    from gyrocompass_sim.bag.reader import BagReader
    from gyrocompass_sim.bag.batch import run_to_bag
    from gyrocompass_sim.sim.scenario import load_scenario

    _, _, got = run
    (tmp_path / 'turn.yaml').write_text(TURN_FILE)
    run_to_bag(load_scenario(tmp_path / 'turn.yaml'), tmp_path / 'batch', 1_700_000_000_000_000_000)
    with BagReader(tmp_path / 'batch') as bag:
        for topic in SAMPLE_TOPICS.values():
            written = [m.data for m in bag.messages([topic])]
            received = got['raw'][topic]
            assert len(received) == len(written) > 0, topic
            # Fast DDS pads a payload to a multiple of 4 bytes on the wire, with zeros here.
            padded = [w + bytes(-len(w) % 4) for w in written]
            assert received == padded, topic


def test_heading_is_in_radians_clockwise_from_north(run):
    _, _, got = run
    heading = np.array([m.heading for m in got['heading']])
    state = got['state']
    assert np.all((heading >= 0.0) & (heading < 2 * math.pi))
    corrected = np.array([s.corrected_heading for s in state])
    # Noise 0.05 deg and 0.1 deg quantisation: the published heading stays within 0.4 deg of the
    # corrected one, the raw reading less the correction (the default auto corrector's alpha*, 2.2 deg).
    diff = np.angle(np.exp(1j * (heading - corrected)))
    assert np.max(np.abs(diff)) < math.radians(0.4)
    raw = np.array([s.indicated_heading - s.correction for s in state])
    assert np.max(np.abs(np.angle(np.exp(1j * (raw - corrected))))) < 1e-12
    assert state[0].correction == pytest.approx(state[0].speed_deviation, abs=1e-12) and \
        state[0].correction > math.radians(2.0)
    tenths = np.degrees(heading) * 10
    assert np.allclose(tenths, np.round(tenths), atol=1e-6)
    var = got['heading'][0].variance
    assert var == pytest.approx(math.radians(0.05) ** 2 + math.radians(0.1) ** 2 / 12, rel=1e-9)
    assert {m.status for m in got['heading']} <= {Heading.SETTLING, Heading.SETTLED}


def test_state_is_consistent(run):
    _, _, got = run
    for s in got['state'][::50]:
        assert s.model == 'koshlyakov'
        err = math.remainder(s.indicated_heading - s.true_heading, 2 * math.pi)
        assert s.heading_error == pytest.approx(err, abs=1e-12)
        assert s.alpha == pytest.approx(s.alpha1 / s.eastward_speed, rel=1e-12)
        assert s.schuler_frequency == pytest.approx(math.sqrt(9.81 / 6_371_000.0))
        assert s.damping_b1 == 2.5e-4 and math.isnan(s.hamiltonian)
    # 20 kn on 010 deg at 55 N: alpha* = v_N / (R U cos(phi) + v_E), Koshlyakov (1.5), ~ +2.2 deg.
    v = 20 * 1852 / 3600
    expected = v * math.cos(math.radians(10)) / (6_371_000 * 7.2921159e-5 * math.cos(math.radians(55))
                                                  + v * math.sin(math.radians(10)))
    assert got['state'][0].speed_deviation == pytest.approx(expected, rel=1e-9)


def test_ship_motion_follows_the_manoeuvre(run):
    _, _, got = run
    motion = got['motion']
    kinds = [m.segment_kind for m in motion]
    assert kinds[0] == 'cruise' and kinds[int(150 * RATE_HZ)] == 'turn' and kinds[-1] == 'cruise'
    # 100 + 180 + 100 s of manoeuvres, then the open-ended cruise (index 3) to 400 s.
    assert [m.segment_index for m in motion][-1] == 3
    assert motion[-1].heading == pytest.approx(math.radians(190.0), abs=1e-9)
    assert all(m.speed == pytest.approx(20 * 1852 / 3600) for m in motion)
    turn = [m for m in motion if m.segment_kind == 'turn']
    assert all(m.rate_of_turn == pytest.approx(math.radians(1.0)) for m in turn)
    assert math.degrees(motion[0].latitude) == pytest.approx(55.0, abs=1e-9)
    assert math.hypot(motion[7].v_north, motion[7].v_east) == pytest.approx(motion[7].speed, rel=1e-12)


def test_imu_is_enu_with_yaw_from_the_heading(run):
    _, _, got = run
    for imu, heading in list(zip(got['imu'], got['heading']))[::40]:
        q = imu.orientation
        assert q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 == pytest.approx(1.0, abs=1e-12)
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))
        # Tilts of a few arcmin shift the extracted yaw by far less than 0.01 deg.
        assert math.remainder(yaw - (math.pi / 2 - heading.heading), 2 * math.pi) == pytest.approx(0.0, abs=1e-4)
        assert imu.orientation_covariance[8] == pytest.approx(heading.variance)
        assert imu.linear_acceleration_covariance[0] == -1.0
    turning = got['imu'][int(200 * RATE_HZ)]
    # A starboard turn is clockwise seen from above: negative about ENU z (up).
    assert turning.angular_velocity.z == pytest.approx(-math.radians(1.0), rel=0.05)


def test_nmea_sentences_once_a_second(run):
    _, _, got = run
    sentences = [m.data for m in got['nmea']]
    assert len(sentences) == 3 * (int(DURATION_S) + 1)
    assert sentences[0].startswith('$HEHDT,') and sentences[1].startswith('$HEROT,')
    assert sentences[2].startswith('$HETHS,')


def start_error(args, tmp_path=None):
    result = subprocess.run([NODE, '--ros-args', *args], capture_output=True, text=True, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    return result.returncode, lines


@pytest.mark.parametrize('args,match', [
    (['-p', 'maneuvers.kinds:=[turn, cruise]', '-p', 'maneuvers.durations_s:=[60.0]'], 'same length'),
    (['-p', 'maneuvers.kinds:=[loop]', '-p', 'maneuvers.durations_s:=[60.0]'], 'maneuvers.kinds'),
    (['-p', 'start.latitude_deg:=89.9'], 'start.latitude_deg = 89.9'),
    (['-p', 'start.speed_kn:=-3.0'], 'start.speed_kn = -3.0'),
    (['-p', 'gyro.damping_b1:=-0.001'], 'gyro.damping_b1 = -0.001'),
    (['-p', 'gyro.damping_b1:=.nan'], 'gyro.damping_b1 = nan'),
    (['-p', 'model:=gyrosphere'], "model = 'gyrosphere'"),
    (['-p', 'corrector.log_latency_s:=-1.0'], 'corrector.log_latency_s = -1.0'),
    (['-p', 'corrector.speed_kn:=150.0'], 'corrector.speed_kn = 150.0'),
    (['-p', 'corrector.latitude_deg:=91.0'], 'corrector.latitude_deg = 91.0'),
    (['-p', 'corrector.mode:=gps'], "corrector.mode = 'gps'"),
    (['-p', 'start.latitude_deg:=88.8', '-p', 'start.heading_deg:=270.0', '-p', 'start.speed_kn:=20.0'],
     'segment 0 (cruise) at latitude 88.80'),
    (['-p', 'motion.source:=nmea', '-p', 'maneuvers.kinds:=[cruise]', '-p', 'maneuvers.durations_s:=[60.0]',
      '-p', 'maneuvers.turn_rates_dps:=[0.0]', '-p', 'maneuvers.speeds_kn:=[0.0]'], 'maneuvers.kinds must be empty'),
])
def test_invalid_start_up_values_exit_with_one_line(args, match):
    returncode, lines = start_error(args)
    assert returncode == 2
    assert len(lines) == 1 and match in lines[0] and 'Traceback' not in lines[0]


def set_parameter(node, name, value):
    client = node.create_client(SetParameters, '/gyrocompass_node/set_parameters')
    assert client.wait_for_service(timeout_sec=20)
    typed = (ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value) if isinstance(value, str)
             else ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=typed)])
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=20)
    node.destroy_client(client)
    return future.result().results[0]


def test_runtime_parameters_are_validated_and_the_node_keeps_running(ros):
    proc = subprocess.Popen([NODE, '--ros-args', '-p', 'publish_rate_hz:=20.0'], stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node('test_parameter_client')
    got = []
    node.create_subscription(Heading, '/gyrocompass/heading', got.append, 10)
    try:
        bad = set_parameter(node, 'real_time_factor', -1.0)
        # rclpy checks the descriptor's range first and words the reason itself.
        assert not bad.successful and 'real_time_factor' in bad.reason and '-1.0' in bad.reason
        readonly = set_parameter(node, 'start.latitude_deg', 10.0)
        assert not readonly.successful
        good = set_parameter(node, 'real_time_factor', 2.0)
        assert good.successful
        count = len(got)
        end = time.monotonic() + 3
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert proc.poll() is None and len(got) > count + 20
    finally:
        node.destroy_node()
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0 and 'Traceback' not in stderr


def test_the_crew_re_enters_the_corrector_s_speed_at_runtime(ros):
    # Manual entries of 20 kn at 60 N on a northbound ship at 20 kn; the crew enters 5 kn, then
    # switches to auto. Each change is in the messages within a second of its acknowledgement,
    # not a block (60 s) later; a bad entry is refused with its reason and changes nothing.
    proc = subprocess.Popen([NODE, '--ros-args', '-p', 'publish_rate_hz:=20.0', '-p', 'start.latitude_deg:=60.0',
                             '-p', 'start.speed_kn:=20.0', '-p', 'corrector.mode:=manual',
                             '-p', 'corrector.speed_kn:=20.0', '-p', 'corrector.latitude_deg:=60.0'],
                            stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node('test_corrector_client')
    got = []
    node.create_subscription(GyroState, '/gyrocompass/state', got.append, 100)

    def states_for(seconds):
        del got[:]
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return list(got)

    try:
        bad = set_parameter(node, 'corrector.speed_kn', 120.0)
        assert not bad.successful and 'corrector.speed_kn' in bad.reason
        refused = set_parameter(node, 'corrector.log_latency_s', 3.0)
        assert not refused.successful and 'read-only' in refused.reason
        assert {s.corrector_speed for s in states_for(1.0)} == {20.0 * 1852 / 3600}
        assert set_parameter(node, 'corrector.speed_kn', 5.0).successful
        later = states_for(1.5)[20:]
        assert later and {s.corrector_speed for s in later} == {5.0 * 1852 / 3600}
        assert {s.corrector_mode for s in later} == {GyroState.CORRECTOR_MANUAL}
        # The residual is alpha*(20 kn) - alpha*(5 kn), +1.9 deg at 60 N.
        assert all(math.radians(1.8) < s.residual_error < math.radians(2.0) for s in later)
        assert set_parameter(node, 'corrector.mode', 'auto').successful
        auto = states_for(1.5)[20:]
        assert auto and {s.corrector_mode for s in auto} == {GyroState.CORRECTOR_AUTO}
        assert all(abs(s.residual_error) < 1e-9 for s in auto)
    finally:
        node.destroy_node()
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0 and 'Traceback' not in stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signals_end_the_node_cleanly(ros, sig):
    proc = subprocess.Popen([NODE, '--ros-args', '-p', 'publish_rate_hz:=100.0'], stderr=subprocess.PIPE, text=True)
    # Signal a running node: wait for its first samples, however slowly it starts under load.
    node = rclpy.create_node('test_signal_listener')
    got = []
    node.create_subscription(Heading, '/gyrocompass/heading', got.append, 10)
    deadline = time.monotonic() + 60
    while len(got) < 5 and time.monotonic() < deadline and proc.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    assert len(got) >= 5
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0
    assert 'Traceback' not in stderr


def test_nmea_sentences_arrive_over_udp_and_parse():
    import socket

    import pynmea2
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(('127.0.0.1', 0))
    receiver.settimeout(30.0)
    port = receiver.getsockname()[1]
    proc = subprocess.Popen([NODE, '--ros-args', '-p', 'nmea.udp_host:=127.0.0.1', '-p', f'nmea.udp_port:={port}',
                             '-p', 'nmea.rate_hz:=5.0', '-p', 'start.heading_deg:=123.0', '-p', 'duration_s:=4.0',
                             '-p', 'real_time_factor:=4.0'], stderr=subprocess.PIPE, text=True)
    try:
        datagrams = [receiver.recv(200) for _ in range(9)]
    finally:
        proc.wait(timeout=30)
        receiver.close()
    assert all(d.endswith(b'\r\n') for d in datagrams)
    texts = [d.decode('ascii').strip() for d in datagrams]
    # pynmea2 1.19 knows no THS: its checksum is checked by hand.
    for text in (t for t in texts if t.startswith('$HETHS')):
        body, _, given = text[1:].partition('*')
        assert given == checksum(body) and body.split(',')[-1] == 'S'
    sentences = [pynmea2.parse(t, check=True) for t in texts if not t.startswith('$HETHS')]
    hdt = [s for s in sentences if s.sentence_type == 'HDT']
    assert hdt and all(float(s.heading) == pytest.approx(123.0, abs=0.05) for s in hdt)
    assert {s.sentence_type for s in sentences} >= {'HDT', 'ROT'}


def test_the_nonlinear_model_runs_in_the_node(ros):
    node = rclpy.create_node('test_bashirov_listener')
    got = []
    node.create_subscription(GyroState, '/gyrocompass/state', got.append, receiver_qos('reliable'))
    proc = subprocess.Popen([NODE, '--ros-args', '-p', 'model:=bashirov', '-p', 'gyro.initial_azimuth_error_deg:=60.0',
                             '-p', 'duration_s:=600.0', '-p', 'publish_rate_hz:=1.0', '-p', 'real_time_factor:=0.0',
                             '-p', 'wait_for_subscribers:=1'], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while len(got) < 601 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    _, stderr = proc.communicate(timeout=30)
    node.destroy_node()
    assert proc.returncode == 0, stderr
    assert len(got) == 601 and {s.model for s in got} == {'bashirov'}
    # Released 60 deg off the meridian at rest: the swing starts back towards it, H is conserved.
    assert math.degrees(got[0].heading_error) == pytest.approx(60.0, abs=1e-6)
    assert got[-1].heading_error < got[0].heading_error
    hamiltonian = [s.hamiltonian for s in got]
    assert max(hamiltonian) - min(hamiltonian) < 1e-8 * abs(hamiltonian[0])
