"""The README's "Follow the ship of your simulator" command line, run as written against a simulator's topics."""

from __future__ import annotations

import math
import os
import random
import shlex
import signal
import subprocess
import time
from pathlib import Path

import pytest
from gyrocompass_msgs.msg import GyroState
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import NavSatFix, NavSatStatus

from gyrocompass_sim.processes import stop_process
from gyrocompass_sim.sim.stamps import ns_to_sec_nanosec
from tests.motion.tracks import straight
from tests.ros_harness import SpunNode

REPO = Path(__file__).resolve().parents[2]
BIN = REPO / 'install/gyrocompass_sim/lib/gyrocompass_sim'
DOMAIN_ID = random.Random(os.getpid() + 13).randrange(1, 100)
TRANSPORT = {'ROS_DOMAIN_ID': str(DOMAIN_ID), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
             'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
KEEP_ALL = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

pytestmark = pytest.mark.skipif(not (BIN / 'gyrocompass_node').exists(), reason='the workspace is not built')


def readme_command() -> list:
    """The gyrocompass_node command of the section's first sh block, continuation lines joined."""
    text = (REPO / 'README.md').read_text()
    section = text.split('## Follow the ship of your simulator', 1)[1]
    block = section.split('```sh\n', 1)[1].split('```', 1)[0]
    command = block.replace('\\\n', ' ')
    line = next(line for line in command.splitlines() if line.startswith('gyrocompass_node '))
    argv = shlex.split(line)
    return [str(BIN / argv[0]), *argv[1:]]


def stamped(msg, ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = (int(x) for x in ns_to_sec_nanosec(ns))
    return msg


def test_the_readme_s_follow_example_runs_as_written():
    argv = readme_command()
    assert '-r' in argv and 'odom:=/vessel/odom' in argv
    sim = SpunNode('vessel_simulator', DOMAIN_ID, TRANSPORT)
    states: list = []
    with sim.lock:
        odom = sim.node.create_publisher(Odometry, '/vessel/odom', KEEP_ALL)
        fix = sim.node.create_publisher(NavSatFix, '/vessel/gnss/fix', KEEP_ALL)
        state_sub = sim.node.create_subscription(GyroState, '/gyrocompass/state', states.append, KEEP_ALL)
    proc = subprocess.Popen(argv, env=dict(os.environ, **TRANSPORT), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    track = straight(n=40, speed_kn=12.0, course_deg=30.0, latitude_deg=54.5)
    try:
        deadline = time.monotonic() + 30.0
        # Both ways matched: the node's subscriptions to the simulator, and its publisher to this listener.
        while odom.get_subscription_count() == 0 or fix.get_subscription_count() == 0 or \
                state_sub.get_publisher_count() == 0:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, 'the node did not subscribe to the remapped topics'
            time.sleep(0.05)
        time.sleep(0.5)  # the node's side of the match settles too
        for s in track.samples():
            f = NavSatFix(latitude=math.degrees(s.latitude_rad), longitude=math.degrees(s.longitude_rad),
                          status=NavSatStatus(status=NavSatStatus.STATUS_FIX))
            fix.publish(stamped(f, s.stamp_ns))
            time.sleep(0.02)
            o = Odometry(child_frame_id='ship')
            o.header.frame_id = 'map'
            yaw = math.pi / 2 - s.heading_rad
            o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
            o.twist.twist.linear.x = s.speed_mps  # no drift: the ship goes where it heads
            odom.publish(stamped(o, s.stamp_ns))
        while not states and time.monotonic() < deadline + 10.0:
            time.sleep(0.05)
        time.sleep(0.5)
    finally:
        status = stop_process(proc, signal.SIGINT) if proc.poll() is None else proc.returncode
        stderr = proc.stderr.read()
        sim.close()
    assert status == 0 and 'Traceback' not in stderr, stderr
    assert 'following Odometry on /vessel/odom with NavSatFix on /vessel/gnss/fix' in stderr
    assert states, stderr
    first = states[0].header.stamp
    assert first.sec * 1_000_000_000 + first.nanosec == int(track.stamp_ns[0])
    assert all(abs(math.remainder(m.true_heading - math.radians(30.0), 2 * math.pi)) < 1e-9 for m in states)
    assert all(m.motion_input == GyroState.MOTION_LIVE for m in states)
