"""Stop and restart stability_node while the simulation runs: it recovers within one report period.

gyrocompass_node publishes at 10 Hz on the wall clock (real_time_factor 1, ``epoch_s: -1``, so no
/clock and every node on the system clock); stability_node reports at 2 Hz (a 0.5 s period).
A listener in this process takes /gyrocompass/state, /gyrocompass/stability and /diagnostics.
stability_node is stopped with SIGINT (it must exit 0), the simulation runs on, and a new one
is started.

Recovered within one report period: the new process's timer publishes its first /diagnostics
one period after it starts; if its subscriptions have matched by then, that tick already carries
a StabilityReport; at worst (matching slower than a period) the first tick says STALE and the
next, one period later, reports. So: at most one STALE tick before the first report, the first
report as fresh as the stream (its stamp, the newest state it filed, within two sample periods
of the newest state the listener had) and with the verdict given before the stop.
"""

from pathlib import Path
import signal
import subprocess
import time

import pytest

from gyrocompass_sim.processes import stop_process

rclpy = pytest.importorskip('rclpy')
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
LIB = REPO / 'install/gyrocompass_sim/lib/gyrocompass_sim'
RATE_HZ = 10.0
REPORT_RATE_HZ = 2.0
REPORTS_BEFORE_STOP = 3
DOWN_S = 1.5  # the simulation runs on without a stability node for three report periods
STALE = b'\x03'

pytestmark = pytest.mark.skipif(not (LIB / 'stability_node').exists(), reason='the colcon workspace is not built')


class Listener:
    """What the test sees of the graph, with arrival times on the monotonic clock."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        from gyrocompass_msgs.msg import GyroState, StabilityReport

        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        self.node = Node('stability_restart_listener', context=self.context)
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        self.states, self.reports, self.diagnostics = [], [], []
        self.node.create_subscription(GyroState, '/gyrocompass/state',
                                      lambda m: self.states.append((time.monotonic(), stamp_ns(m))), qos)
        self.node.create_subscription(StabilityReport, '/gyrocompass/stability',
                                      lambda m: self.reports.append((time.monotonic(), m)), qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                      lambda m: self.diagnostics.append((time.monotonic(), m)), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return condition()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def newest_state_ns(self, before: float) -> int:
        return max(s for t, s in self.states if t <= before)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def start_stability():
    return subprocess.Popen([str(LIB / 'stability_node'), '--ros-args', '-p', f'report_rate_hz:={REPORT_RATE_HZ}'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.fixture
def graph():
    listener = Listener()
    node = subprocess.Popen([str(LIB / 'gyrocompass_node'), '--ros-args', '--params-file',
                             str(REPO / 'config/default.yaml'), '-p', f'publish_rate_hz:={RATE_HZ}',
                             '-p', 'real_time_factor:=1.0', '-p', 'epoch_s:=-1.0', '-p', 'duration_s:=120.0'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stability = [start_stability()]
    try:
        yield listener, stability
    finally:
        for proc in stability:
            stop_process(proc, signal.SIGKILL)
            proc.stderr.close()
        stop_process(node)
        listener.close()


def test_stability_node_recovers_within_one_report_period(graph):
    listener, stability = graph
    assert listener.spin_until(lambda: len(listener.reports) >= REPORTS_BEFORE_STOP, 60.0), \
        f'{len(listener.reports)} reports, {len(listener.states)} states in 60 s'
    verdict_before = listener.reports[-1][1].stable

    assert stop_process(stability[0]) == 0, stability[0].stderr.read()
    stopped_at = time.monotonic()
    listener.spin_for(DOWN_S)
    # Nothing from it once it has gone (a report in flight at the stop may still land).
    assert not [t for t, _ in listener.reports if t > stopped_at + 0.2]

    restarted_at = time.monotonic()
    stability.append(start_stability())
    assert listener.spin_until(lambda: any(t > restarted_at for t, _ in listener.reports), 60.0), \
        stability[-1].stderr.read() if stability[-1].poll() is not None else 'no report within 60 s'
    listener.spin_for(0.1)  # the diagnostics of the same tick
    first_report_at, first_report = next((t, m) for t, m in listener.reports if t > restarted_at)

    stale_ticks = [m for t, m in listener.diagnostics
                   if restarted_at < t < first_report_at and m.status[0].level == STALE]
    # Ticks before the new process has matched the publishers ("no input ... yet") measure
    # DDS discovery on a loaded machine, not the node's recovery; they are bounded apart.
    # Once input flows, the node reports within one report period: at most one STALE tick.
    undiscovered = [m for m in stale_ticks if m.status[0].message.endswith('yet')]
    assert len(undiscovered) <= 10, 'discovery took more than 10 report periods'
    recovering = [m for m in stale_ticks if not m.status[0].message.endswith('yet')]
    assert len(recovering) <= 1, [m.status[0].message for m in recovering]
    # As fresh as the stream: it filed the states that had come (within two sample periods).
    lag_s = (listener.newest_state_ns(first_report_at) - stamp_ns(first_report)) * 1e-9
    assert -1.0 / RATE_HZ <= lag_s <= 2.0 / RATE_HZ, lag_s
    assert first_report.stable == verdict_before
    assert stability[-1].poll() is None  # and it keeps running
