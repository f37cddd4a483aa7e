"""Two compasses side by side, a stability node and a heading monitor in one graph, recorded and checked.

Every process is the installed executable, in a ROS domain of this module's own, UDP on
loopback. The compass in the root namespace publishes the ship; the one in /gyro2 was switched
on 8 deg off its equilibrium, so the monitor sees heading A - heading B of about -8 deg, above
its 5 deg threshold. The recorder records both compasses, /ship/motion, the monitor's topics and
/diagnostics; ``gyrocompass check`` re-runs each compass from its own configuration record.
"""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from gyrocompass_sim.bag.reader import BagReader  # noqa: E402
from gyrocompass_sim.processes import stop_process  # noqa: E402
from gyrocompass_sim.sim import topics  # noqa: E402
from gyrocompass_sim.stability import report as sr  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from gyrocompass_msgs.msg import Heading  # noqa: E402

from tests.ros_harness import SpunNode  # noqa: E402

BIN = Path(__file__).resolve().parents[2] / 'install/gyrocompass_sim/lib/gyrocompass_sim'
DOMAIN_ID = random.Random(os.getpid() + 7).randrange(40, 100)
ENV = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
           FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
SECOND = '/gyro2'
OFFSET_DEG = 8.0
RATE_HZ = 10.0
DURATION_S = 120.0
REAL_TIME_FACTOR = 20.0  # 6 s of wall time
COMPASS = ['-p', 'duration_s:=%g' % DURATION_S, '-p', 'publish_rate_hz:=%g' % RATE_HZ,
           '-p', 'real_time_factor:=%g' % REAL_TIME_FACTOR, '-p', 'start.latitude_deg:=50.0',
           '-p', 'nmea.rate_hz:=1.0', '-p', 'wait_for_subscribers:=1']

pytestmark = pytest.mark.skipif(not (BIN / 'heading_monitor').exists(), reason='the workspace is not built')


def _start(executable: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / executable), '--ros-args', *args], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope='module')
def two_compass_bag(tmp_path_factory):
    """Run the graph once; the bag directory, and each process's (exit status, stderr)."""
    bag = tmp_path_factory.mktemp('two') / 'bag'
    started = {}
    try:
        started['recorder'] = _start('recorder_node', '-p', f'output:={bag}',
                                     '-p', f"compass_namespaces:=['{SECOND}']")
        started['monitor'] = _start('heading_monitor', '-p', 'delay_s:=1.0',
                                    '-p', f'heading_b_topic:={topics.compass_topics(SECOND).heading}')
        started['stability'] = _start('stability_node', '-r', f'__ns:={SECOND}')
        started['first'] = _start('gyrocompass_node', *COMPASS, '-p', 'seed:=1')
        started['second'] = _start('gyrocompass_node', *COMPASS, '-r', f'__ns:={SECOND}', '-p', 'seed:=2',
                                   '-p', 'publish_ship:=false',
                                   '-p', f'gyro.initial_azimuth_error_deg:={OFFSET_DEG}')
        deadline = time.monotonic() + 120.0
        for name in ('first', 'second'):
            started[name].wait(timeout=max(deadline - time.monotonic(), 1.0))
        time.sleep(1.5)  # the monitor's last reports (1 Hz) reach the recorder
        results = {}
        for name in ('monitor', 'stability', 'recorder', 'first', 'second'):
            proc = started[name]
            status = stop_process(proc, signal.SIGINT) if proc.poll() is None else proc.returncode
            results[name] = (status, proc.stderr.read())
    finally:
        for proc in started.values():
            if proc.poll() is None:
                stop_process(proc, signal.SIGKILL)
    return bag, results


def test_every_process_ends_cleanly(two_compass_bag):
    _, results = two_compass_bag
    for name, (status, err) in results.items():
        assert status == 0 and 'Traceback' not in err, (name, err)


def test_each_compass_publishes_under_its_namespace_and_only_the_first_the_ship(two_compass_bag):
    bag, _ = two_compass_bag
    first, second = topics.compass_topics(), topics.compass_topics(SECOND)
    with BagReader(bag) as reader:
        counts = {t.name: t.message_count for t in reader.metadata.topics}
        assert set(reader.configs) == {'/', SECOND}
        assert reader.configs[SECOND]['publish_ship'] is False
        ship = sum(1 for _ in reader.messages([topics.MOTION]))
    samples = round(DURATION_S * RATE_HZ) + 1
    for name in (first.heading, first.imu, first.state, second.heading, second.imu, second.state):
        assert counts.get(name) == samples, name
    assert ship == samples  # one publisher: the first compass's ship
    assert counts.get(second.stability, 0) > 0 and first.stability not in counts


def test_gyrocompass_check_reproduces_both_compasses(two_compass_bag):
    bag, _ = two_compass_bag
    done = subprocess.run([sys.executable, '-m', 'gyrocompass_sim', 'check', str(bag)], env=ENV,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'OK (structure, reproduction, stability)' in done.stdout


def test_the_monitor_sees_the_offset_and_warns(two_compass_bag):
    bag, _ = two_compass_bag
    with BagReader(bag) as reader:
        differences = [math.degrees(m.data) for _, m in reader.deserialized(['/heading_monitor/difference'])]
        statuses = [s for _, array in reader.deserialized([topics.DIAGNOSTICS]) for s in array.status]
        sentences = [m.data for _, m in reader.deserialized(['/heading_monitor/nmea'])]
    assert differences
    # B reads high by the switch-on offset, decaying with the 84-min Schuler swing (cos(nu t) >= 0.98
    # over the 120 s), plus the few samples' lead one compass may have on the other (0.01 deg each).
    assert all(-OFFSET_DEG - 0.2 < d < -OFFSET_DEG * 0.95 for d in differences), (min(differences), max(differences))
    monitor = [s for s in statuses if s.name == 'heading_monitor: heading difference']
    stability = [s for s in statuses if s.name == 'gyro2/stability_node: gyrocompass stability']
    assert monitor and stability
    assert {ord(s.level) for s in monitor} >= {sr.WARN}
    assert any(',001,A,V,HEADING DIFFERENCE*' in sentence for sentence in sentences), sentences


def test_the_two_compass_bag_replays_both_compasses(two_compass_bag):
    bag, _ = two_compass_bag
    wanted = [topics.HEADING, topics.compass_topics(SECOND).heading]
    with BagReader(bag) as reader:
        recorded = {t: [m.data for m in reader.messages([t])] for t in wanted}
    listener = SpunNode('two_compass_replay_listener', DOMAIN_ID,
                        {k: ENV[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                             'FASTDDS_BUILTIN_TRANSPORTS')})
    received = {t: [] for t in wanted}
    try:
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
        with listener.lock:
            for topic in wanted:
                listener.node.create_subscription(Heading, topic, received[topic].append, qos, raw=True)
        done = subprocess.run([sys.executable, '-m', 'gyrocompass_sim', 'replay', str(bag), '--rate', '10',
                               '--topics', *wanted, '--wait-for-subscribers', '--delay', '0.5'],
                              env=ENV, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        deadline = time.monotonic() + 10.0
        while any(len(received[t]) < len(recorded[t]) for t in wanted) and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        listener.close()
    for topic in wanted:
        # Each payload as recorded, up to the zeros DDS pads it with to a multiple of 4 bytes.
        assert [d[:len(r)] for d, r in zip(received[topic], recorded[topic])] == recorded[topic], topic
        assert len(received[topic]) == len(recorded[topic]), topic


@pytest.mark.parametrize('namespace', ['/', SECOND], ids=['root', 'second'])
def test_report_and_plot_read_the_compass_that_compass_names(two_compass_bag, namespace):
    """The root compass was switched on true, the second OFFSET_DEG off: each command reads the one it is given."""
    from gyrocompass_sim.commands import plot, report
    from gyrocompass_sim.sim.scenario import scenario_from_parameters

    bag, _ = two_compass_bag
    trace, _ = report.read_trace(bag, namespace)
    data = plot.load_run(bag, namespace=namespace)
    with BagReader(bag) as reader:
        config = reader.configs[namespace]
    offset = config['gyro.initial_azimuth_error_deg']
    assert offset == (OFFSET_DEG if namespace == SECOND else 0.0)
    # The swing from the switch-on offset decays as cos(nu t) >= 0.98 over the 120 s (no noise configured).
    for error_rad in (trace.heading_error_rad, data.state.heading_error_rad):
        error_deg = np.degrees(error_rad)
        assert np.all(error_deg <= offset + 1e-6) and np.all(error_deg >= 0.98 * offset - 1e-6)
    assert scenario_from_parameters(config).config_hash()[:12] in data.title


INVALID_NAMESPACE = "--compass: namespace 'gyro2' is not a valid ROS namespace"


@pytest.mark.parametrize('argv, message', [
    (['report', '{bag}', '--compass', '/gyro3'], 'no messages on /gyro3/gyrocompass/state'),
    (['plot', '{bag}', '--compass', '/gyro3', '-o', '{out}'], 'no messages on /gyro3/gyrocompass/state'),
    (['report', '{bag}', '--compass', 'gyro2'], INVALID_NAMESPACE),
    (['plot', '{bag}', '--compass', 'gyro2', '-o', '{out}'], INVALID_NAMESPACE),
], ids=['report-absent', 'plot-absent', 'report-invalid', 'plot-invalid'])
def test_a_compass_the_bag_lacks_is_one_line_and_exit_2(two_compass_bag, tmp_path, capsys, argv, message):
    from gyrocompass_sim.commands import cli

    bag, _ = two_compass_bag
    status = cli.main([a.format(bag=bag, out=tmp_path / 'x.png') for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and message in err[0], err


def test_plot_of_the_second_compass_writes_its_figure(two_compass_bag, tmp_path, capsys):
    from gyrocompass_sim.commands import cli

    bag, _ = two_compass_bag
    out = tmp_path / 'second.png'
    assert cli.main(['plot', str(bag), '--compass', SECOND, '-o', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
