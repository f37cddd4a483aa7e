"""recorder_node, run as ROS runs it: records what a publisher sends, ends cleanly on signals.

The publishers live in this process (one node for the module, in a ROS domain of its own, UDP
on loopback); the recorder is the installed ``recorder_node`` executable.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from gyrocompass_sim.bag.check import structure_differences
from gyrocompass_sim.bag.reader import BagReader, message_class
from tests.bag.samples import sample
from gyrocompass_sim.bag.schema import type_hash

from tests.ros_harness import SpunNode

RECORDER = (Path(__file__).resolve().parents[2]
            / 'install/gyrocompass_sim/lib/gyrocompass_sim/recorder_node')
SIM_NODE = 'recorder_test_sim'
SIM_PARAMETERS = {'latitude_deg': 60.0, 'model': 'koshlyakov', 'seed': 11,
                  'segments': ['cruise', 'turn']}
COUNT = 30  # messages per topic
# Below 102: those domains' ports stay out of Linux's ephemeral port range.
DOMAIN_ID = random.Random(os.getpid() + 1).randrange(40, 100)
# Fast DDS's shared-memory ports are shared by all the machine's processes whatever the
# domain; UDP on loopback keeps this test to itself.
TRANSPORT_ENV = {'ROS_DOMAIN_ID': str(DOMAIN_ID), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

pytestmark = pytest.mark.skipif(not RECORDER.exists(), reason='the workspace is not built')


class Simulation(SpunNode):
    """The publishing side: one node with parameters (the 'configuration'), spun in a thread."""

    def __init__(self) -> None:
        super().__init__(SIM_NODE, DOMAIN_ID, TRANSPORT_ENV, SIM_PARAMETERS)

    def publisher(self, type_name: str, topic: str, qos: QoSProfile = RELIABLE):
        with self.lock:
            return self.node.create_publisher(message_class(type_name), topic, qos)


@pytest.fixture(scope='module')
def simulation():
    sim = Simulation()
    yield sim
    sim.close()


def _start_recorder(output: Path, *parameters: str) -> subprocess.Popen:
    args = [str(RECORDER), '--ros-args', '-p', f'output:={output}',
            '-p', f'config_node:=/{SIM_NODE}', '-p', 'discovery_period_s:=0.1']
    for parameter in parameters:
        args += ['-p', parameter]
    return subprocess.Popen(args, env=dict(os.environ, **TRANSPORT_ENV),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_subscriber(publishers, recorder: subprocess.Popen, timeout_s: float = 30) -> None:
    deadline = time.monotonic() + timeout_s
    while not all(p.get_subscription_count() for p in publishers):
        assert recorder.poll() is None, recorder.communicate()
        assert time.monotonic() < deadline, 'the recorder did not subscribe'
        time.sleep(0.05)


def _as_sent(received: list[bytes], sent: list[bytes]) -> bool:
    """Each recorded payload is the sent one, padded by DDS to a multiple of 4 bytes."""
    return len(received) == len(sent) and all(
        got[:len(raw)] == raw and got[len(raw):] == bytes(len(got) - len(raw))
        and len(got) - len(raw) < 4 for got, raw in zip(received, sent))


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM])
def test_records_what_is_published_and_finishes_on_a_signal(simulation, tmp_path, stop_signal):
    prefix = f'/rec_{stop_signal.name.lower()}'
    named, discovered, ignored = f'{prefix}/heading', f'{prefix}/gyro/state', f'{prefix}/other'
    heading = simulation.publisher('gyrocompass_msgs/msg/Heading', named)
    state = simulation.publisher('gyrocompass_msgs/msg/GyroState', discovered)
    other = simulation.publisher('std_msgs/msg/String', ignored)
    bag = tmp_path / 'run'
    recorder = _start_recorder(bag, f"topics:=['{named}']",
                               f"discover_prefixes:=['{prefix}/gyro/']",
                               'flush_interval_s:=0.5')
    try:
        _wait_for_subscriber([heading, state], recorder)
        sent = {named: [], discovered: []}
        for k in range(COUNT):
            for publisher, topic in ((heading, named), (state, discovered)):
                data = serialize_message(sample(f'/gyrocompass/{topic.split("/")[-1]}', k, k))
                publisher.publish(data)
                sent[topic].append(data)
            other.publish(serialize_message(sample('/gyrocompass/nmea', k, k)))
            time.sleep(0.01)
        for publisher in (heading, state):
            assert publisher.wait_for_all_acked(Duration(seconds=10))
        recorder.send_signal(stop_signal)
        _, err = recorder.communicate(timeout=30)
    finally:
        recorder.kill()
    assert recorder.returncode == 0, err
    assert 'Traceback' not in err
    with BagReader(bag) as reader:
        assert structure_differences(reader) == []
        assert set(reader.topics) == {named, discovered}
        assert reader.config == SIM_PARAMETERS
        for topic, type_name in ((named, 'gyrocompass_msgs/msg/Heading'),
                                 (discovered, 'gyrocompass_msgs/msg/GyroState')):
            info = reader.topics[topic]
            assert info.type == type_name and info.type_description_hash == type_hash(type_name)
            assert [q.reliability for q in info.offered_qos_profiles] == ['reliable']
            messages = list(reader.messages([topic]))
            assert _as_sent([m.data for m in messages], sent[topic])
            times = [m.log_time_ns for m in messages]
            assert times == sorted(times)
            # Log time is the receive time on the wall clock: within the test's run.
            assert abs(times[-1] - time.time_ns()) < 60e9


def test_log_time_is_simulation_time_with_use_sim_time(simulation, tmp_path):
    topic = '/rec_simtime/heading'
    heading = simulation.publisher('gyrocompass_msgs/msg/Heading', topic)
    clock = simulation.publisher('rosgraph_msgs/msg/Clock', '/clock')
    sim_ns = 1_234 * 1_000_000_000
    bag = tmp_path / 'run'
    recorder = _start_recorder(bag, f"topics:=['{topic}']", "discover_prefixes:=['']",
                               'use_sim_time:=true', "config_node:=''")
    try:
        _wait_for_subscriber([heading, clock], recorder)
        for _ in range(20):  # the recorder's clock takes the time from the first it receives
            clock.publish(Clock(clock=sample('/clock', 0, sim_ns).clock))
            time.sleep(0.02)
        assert clock.wait_for_all_acked(Duration(seconds=10))
        time.sleep(0.3)
        for k in range(5):
            heading.publish(sample('/gyrocompass/heading', k, k))
        assert heading.wait_for_all_acked(Duration(seconds=10))
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=30)
    finally:
        recorder.kill()
    assert recorder.returncode == 0, err
    with BagReader(bag) as reader:
        assert [m.log_time_ns for m in reader.messages([topic])] == [sim_ns] * 5
        assert reader.config is None


def test_a_chunk_reaches_the_disk_and_is_acknowledged_within_a_flush_interval_of_wall_time(simulation, tmp_path):
    # Log time is simulation time here, and /clock stands still after its first tick (a paused
    # node): the chunk holding the 5 messages still ends by the wall clock, and the recorder says so
    # on /gyrocompass/recorder/written with the publication sequence number of the 5th.
    from gyrocompass_sim.nodes.written_watermark import written_qos
    from gyrocompass_sim.sim import topics

    topic = '/rec_written/heading'
    heading = simulation.publisher('gyrocompass_msgs/msg/Heading', topic)
    clock = simulation.publisher('rosgraph_msgs/msg/Clock', '/clock')
    acknowledged = []
    with simulation.lock:
        ack_sub = simulation.node.create_subscription(
            message_class(topics.RECORDER_WRITTEN_TYPE), topics.RECORDER_WRITTEN,
            lambda m: acknowledged.append((time.monotonic(), m)), written_qos())
    flush_interval_s = 0.3
    bag = tmp_path / 'run'
    recorder = _start_recorder(bag, f"topics:=['{topic}']", "discover_prefixes:=['']", 'use_sim_time:=true',
                               "config_node:=''", f'flush_interval_s:={flush_interval_s}')
    try:
        _wait_for_subscriber([heading, clock], recorder)
        clock.publish(Clock(clock=sample('/clock', 0, 5 * 1_000_000_000).clock))
        assert clock.wait_for_all_acked(Duration(seconds=10))
        time.sleep(0.3)
        mcap = bag / 'run_0.mcap'
        before = mcap.stat().st_size
        for k in range(5):
            heading.publish(sample('/gyrocompass/heading', k, k))
        sent_s = time.monotonic()
        deadline = sent_s + 10.0
        while mcap.stat().st_size == before and time.monotonic() < deadline:
            time.sleep(0.005)
        flushed_s = time.monotonic()
        assert heading.wait_for_all_acked(Duration(seconds=10))
        while not any(topic in m.topics for _, m in acknowledged) and time.monotonic() < deadline:
            time.sleep(0.01)
        size = mcap.stat().st_size
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=30)
    finally:
        recorder.kill()
        with simulation.lock:
            simulation.node.destroy_subscription(ack_sub)
    assert recorder.returncode == 0, err
    written = next(m for _, m in acknowledged if topic in m.topics)
    assert dict(zip(written.topics, written.sequences)) == {topic: 5}
    assert written.recorder.startswith('/recorder_node#') and written.flush_interval_s == flush_interval_s
    # A flush interval after the first message, found by a timer of 0.1 s, plus delivery and
    # scheduling on a shared machine; the simulation clock alone would never have ended the chunk.
    assert flushed_s - sent_s < flush_interval_s + 0.1 + 0.4
    # What was acknowledged was on disk then: the file as it was holds the 5 messages.
    truncated = tmp_path / 'truncated' / 'truncated_0.mcap'
    truncated.parent.mkdir()
    truncated.write_bytes((bag / 'run_0.mcap').read_bytes()[:size])
    from gyrocompass_sim.bag.salvage import salvage
    salvage(truncated.parent, tmp_path / 'salvaged')
    with BagReader(tmp_path / 'salvaged') as reader:
        assert len(list(reader.messages([topic]))) == 5


@pytest.mark.parametrize('parameter, message', [
    ('qos:=sometimes', "parameter qos = 'sometimes': must be one of 'reliable', 'sensor_data'"),
    ('flush_interval_s:=5.0', 'parameter flush_interval_s = 5.0: must be a finite number in [0.01, 1] s'),
    ('split.max_bytes:=-1', 'parameter split.max_bytes = -1'),
    ('topics:=7', 'parameter topics = 7: must be a list of strings'),
    ('flush_interval:=0.5', 'parameter flush_interval = 0.5: unknown parameter'),
    ('config_node:=', "Couldn't parse parameter override rule"),
])
def test_a_bad_parameter_is_one_line_and_exit_2(tmp_path, parameter, message):
    recorder = _start_recorder(tmp_path / 'run', parameter)
    _, err = recorder.communicate(timeout=30)
    assert recorder.returncode == 2
    last = err.strip().splitlines()[-1]
    assert last.startswith('recorder_node: error: ') and message in last
    assert 'Traceback' not in err
    assert not (tmp_path / 'run').exists()
