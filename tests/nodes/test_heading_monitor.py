"""heading_monitor in-process, driven by a test publisher of two heading topics, and its executable's bad input.

Every ROS process here stays on loopback (tests/conftest.py sets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a per-run ROS_DOMAIN_ID).
"""

import math
import os
import socket
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from gyrocompass_msgs.msg import Heading  # noqa: E402
from std_msgs.msg import Float64, String  # noqa: E402

from gyrocompass_sim.nodes.heading_monitor import HeadingMonitorNode  # noqa: E402
from gyrocompass_sim.sim import topics  # noqa: E402
from tests.ros_harness import PeerHarness, refused_at_start_up  # noqa: E402

BIN = Path(__file__).resolve().parents[2] / 'install/gyrocompass_sim/lib/gyrocompass_sim'
A_TOPIC, B_TOPIC = '/port/gyrocompass/heading', '/starboard/gyrocompass/heading'
STATUS = 'heading_monitor: heading difference'


class Harness(PeerHarness):
    """The node under test and a peer that publishes the two headings and collects the outputs."""

    def __init__(self, **params):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        values = {'heading_a_topic': A_TOPIC, 'heading_b_topic': B_TOPIC, 'report_rate_hz': 20.0,
                  'delay_s': 0.0, **params}
        self.node = HeadingMonitorNode(context=self.context,
                                       parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
        self.peer = Node('heading_monitor_test_peer', context=self.context)
        self.pubs = {A_TOPIC: self.peer.create_publisher(Heading, A_TOPIC, 10),
                     B_TOPIC: self.peer.create_publisher(Heading, B_TOPIC, 10)}
        self.differences, self.statuses, self.sentences = [], [], []
        self.peer.create_subscription(Float64, '/' + topics.HEADING_DIFFERENCE_RELATIVE,
                                      lambda m: self.differences.append(m.data), 100)
        self.peer.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                      lambda m: self.statuses.extend(s for s in m.status if s.name == STATUS), 100)
        self.peer.create_subscription(String, '/' + topics.HEADING_MONITOR_NMEA_RELATIVE,
                                      lambda m: self.sentences.append(m.data), 100)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        outputs = (self.node.difference_pub, self.node.diag_pub, self.node.nmea_pub)
        assert self.wait_for(lambda: all(p.get_subscription_count() for p in (*self.pubs.values(), *outputs)), 10.0)

    def publish(self, a_deg: float, b_deg: float, status=Heading.SETTLED):
        for topic, deg in ((A_TOPIC, a_deg), (B_TOPIC, b_deg)):
            self.pubs[topic].publish(Heading(heading=math.radians(deg), status=status))
        self.executor.spin_once(timeout_sec=0.0)

    def feed_until(self, predicate, headings, timeout_s: float = 10.0) -> bool:
        """Publish ``headings()`` ((A, B) in deg, or (A, None)) at 10 Hz, spinning between, until ``predicate()``."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            a_deg, b_deg = headings()
            self.pubs[A_TOPIC].publish(Heading(heading=math.radians(a_deg), status=Heading.SETTLED))
            if b_deg is not None:
                self.pubs[B_TOPIC].publish(Heading(heading=math.radians(b_deg), status=Heading.SETTLED))
            if self.wait_for(predicate, 0.1):
                return True
        return False

    def latest_level(self):
        return self.statuses[-1].level if self.statuses else None


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


def test_the_difference_wraps_at_north_and_an_offset_warns_with_an_alarm(harness):
    for _ in range(5):
        harness.publish(10.0, 350.0)
        time.sleep(0.01)
    assert harness.wait_for(lambda: harness.differences)
    assert math.degrees(harness.differences[-1]) == pytest.approx(20.0, abs=1e-9)  # not -340
    assert harness.wait_for(lambda: harness.latest_level() == DiagnosticStatus.WARN)
    assert harness.statuses[-1].hardware_id == 'heading_monitor'
    assert harness.wait_for(lambda: any(',001,A,V,HEADING DIFFERENCE*' in s for s in harness.sentences))


def test_runtime_threshold_change_is_taken_and_an_out_of_range_one_refused(harness):
    refused = harness.node.set_parameters([Parameter('threshold_deg', value=0.0)])[0]
    assert not refused.successful and 'threshold_deg' in refused.reason
    read_only = harness.node.set_parameters([Parameter('heading_a_topic', value='/x')])[0]
    assert not read_only.successful and 'read-only' in read_only.reason
    assert harness.node.set_parameters([Parameter('threshold_deg', value=30.0)])[0].successful
    assert harness.feed_until(lambda: harness.latest_level() == DiagnosticStatus.OK and harness.differences,
                              lambda: (10.0, 350.0)), [(s.level, s.message) for s in harness.statuses[-3:]]


def test_a_silent_source_is_an_error(harness):
    harness.node.set_parameters([Parameter('delay_s', value=0.0)])
    harness.publish(1.0, 1.0)
    # B falls silent: ERROR after the 2 s stale timeout.
    assert harness.feed_until(lambda: harness.latest_level() == DiagnosticStatus.ERROR, lambda: (0.0, None))
    assert B_TOPIC in harness.statuses[-1].message


def test_alarm_sentences_also_go_out_as_udp_datagrams():
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(('127.0.0.1', 0))
    receiver.settimeout(0.05)
    h = Harness(**{'nmea.udp_host': '127.0.0.1', 'nmea.udp_port': receiver.getsockname()[1]})
    datagrams = []

    def alarm_received():
        try:
            datagrams.append(receiver.recv(1024))
        except TimeoutError:
            pass
        return any(b',001,A,V,HEADING DIFFERENCE*' in d for d in datagrams)
    try:
        assert h.feed_until(alarm_received, lambda: (20.0, 0.0))
    finally:
        h.close()
        receiver.close()
    assert all(d.endswith(b'\r\n') and d.startswith(b'$INALR,') for d in datagrams)


@pytest.mark.parametrize('executable, args, fragment', [
    ('heading_monitor', ['-p', f'heading_b_topic:={topics.HEADING}'], 'must differ from heading_a_topic'),
    ('heading_monitor', ['-p', 'heading_a_topic:=gyrocompass/heading', '-p', f'heading_b_topic:={topics.HEADING}'],
     'resolves to /gyrocompass/heading'),
    ('heading_monitor', ['-p', 'threshold_deg:=200.0'], 'threshold_deg'),
    ('heading_monitor', ['-p', 'delay_s:=-1.0'], 'delay_s'),
    ('heading_monitor', ['-r', '__ns:=gyro2'], "namespace 'gyro2' is not a valid ROS namespace"),
    ('gyrocompass_node', ['-r', '__ns:=/gyro2/'], "namespace '/gyro2/' is not a valid ROS namespace"),
    ('stability_node', ['-r', '__ns:=/2nd'], "namespace '/2nd' is not a valid ROS namespace"),
    ('recorder_node', ['-p', "compass_namespaces:=['gyro2']", '-p', 'output:=/nonexistent/never'],
     'compass_namespaces'),
], ids=['same-topic', 'same-topic-once-resolved', 'threshold', 'delay', 'monitor-namespace', 'compass-namespace',
        'stability-namespace', 'recorder-namespaces'])
def test_bad_input_at_start_up_is_one_line_and_exit_2(executable, args, fragment):
    message = refused_at_start_up([BIN / executable, '--ros-args', *args], executable, dict(os.environ))
    assert fragment in message
