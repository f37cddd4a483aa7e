"""stability_node driven in-process by a test publisher, and its executable as a subprocess.

Every ROS process here stays on loopback (tests/conftest.py sets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a per-run ROS_DOMAIN_ID).
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

rclpy = pytest.importorskip('rclpy')
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from gyrocompass_msgs.msg import GyroState, ShipMotion, StabilityReport  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from gyrocompass_sim.stability import report as sr  # noqa: E402
from gyrocompass_sim.sim import topics  # noqa: E402
from gyrocompass_sim.nodes.stability_node import StabilityNode  # noqa: E402
from gyrocompass_sim.physics.earth import EARTH  # noqa: E402
from gyrocompass_sim.physics.koshlyakov import Damping, state_rate  # noqa: E402
from gyrocompass_sim.physics.motion import PlannedSegment, Segment, ShipState  # noqa: E402
from gyrocompass_sim.physics.segment_omega import segment_omega_rad_s  # noqa: E402
from gyrocompass_sim.physics.stability_frozen import frozen_analysis  # noqa: E402
from tests.ros_harness import PeerHarness, refused_at_start_up  # noqa: E402

NU = EARTH.schuler_frequency_rad_s
U = EARTH.rotation_rate_rad_s
B = 2.5e-4
KNOT = 1852.0 / 3600.0
LEVEL = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN', DiagnosticStatus.ERROR: 'ERROR',
         DiagnosticStatus.STALE: 'STALE'}
EXECUTABLE = Path(__file__).resolve().parents[2] / 'install/gyrocompass_sim/lib/gyrocompass_sim/stability_node'


def to_time(t_s: float) -> Time:
    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Harness(PeerHarness):
    """The node under test, a publisher of its inputs and a collector of its outputs, on one executor."""

    def __init__(self, **params):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context)
        overrides = [Parameter(k, value=v) for k, v in {'report_rate_hz': 20.0, **params}.items()]
        self.node = StabilityNode(context=self.context, parameter_overrides=overrides)
        self.peer = Node('stability_test_peer', context=self.context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.state_pub = self.peer.create_publisher(GyroState, topics.STATE, qos)
        self.motion_pub = self.peer.create_publisher(ShipMotion, topics.MOTION, qos)
        self.clock_pub = self.peer.create_publisher(Clock, topics.CLOCK, 10)
        self.diagnostics, self.reports = [], []
        self.peer.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diagnostics.append, 100)
        self.peer.create_subscription(StabilityReport, topics.STABILITY, self.reports.append, 100)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.peer)
        self.sequence = 0
        # Discovery: every publisher matched before anything is sent (best effort drops nothing after that here).
        assert self.wait_for(lambda: self.state_pub.get_subscription_count() >= 1
                             and self.motion_pub.get_subscription_count() >= 1
                             and self.node.diag_pub.get_subscription_count() >= 1
                             and self.node.report_pub.get_subscription_count() >= 1, 10.0)

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def publish_sample(self, t_s, omega, *, segment=(0, 'cruise'), motion=None, alpha1=0.0, delta1=0.0,
                       b1=B, b2=B, nu=NU, model='koshlyakov'):
        """One GyroState and the ShipMotion of the same sample, as gyrocompass_node sends them."""
        state = GyroState(sequence=self.sequence, model=model, omega=float(omega), schuler_frequency=nu,
                          damping_b1=b1, damping_b2=b2, alpha1=float(alpha1), delta1=float(delta1))
        state.header.stamp = to_time(t_s)
        state.header.frame_id = 'gyrocompass'
        lat, heading, speed, rate = motion or (math.radians(45.0), 0.0, 0.0, 0.0)
        ship = ShipMotion(sequence=self.sequence, latitude=lat, heading=heading, speed=speed, rate_of_turn=rate,
                          segment_index=segment[0], segment_kind=segment[1])
        ship.header.stamp = to_time(t_s)
        self.state_pub.publish(state)
        self.motion_pub.publish(ship)
        self.sequence += 1

    def feed(self, times, omegas, **kw):
        for t, w in zip(times, omegas):
            self.publish_sample(t, w, **kw)
            self.executor.spin_once(timeout_sec=0.0)

    def status(self, i=-1):
        return self.diagnostics[i].status[0]

    def wait_level(self, level: str, timeout_s: float = 5.0) -> bool:
        """Until the latest diagnostic has ``level`` (and, unless STALE, a report came too: the
        two topics arrive in either order)."""
        return self.wait_for(lambda: self.diagnostics and LEVEL[self.status().level] == level
                             and (level == 'STALE' or self.reports), timeout_s)


@pytest.fixture
def harness(request):
    h = Harness(**getattr(request, 'param', {}))
    yield h
    h.close()


def test_stale_before_any_input_named_by_diagnostic_updater_conventions(harness):
    assert harness.wait_for(lambda: harness.diagnostics, 3.0)
    s = harness.status()
    assert LEVEL[s.level] == 'STALE'
    assert s.name == 'stability_node: gyrocompass stability'
    assert s.hardware_id == 'gyrocompass_sim'
    assert not harness.reports


def test_ok_on_a_cruise_with_the_frozen_time_numbers(harness):
    omega = U * math.sin(math.radians(45.0))
    harness.feed(np.arange(0.0, 5.0), [omega] * 5)
    assert harness.wait_level('OK')
    # Reports tick at 20 Hz while the five samples arrive, so earlier ones may carry an earlier stamp;
    # the node must come to stamp its report with the latest input's time (4 s), never its own clock.
    assert harness.wait_for(lambda: harness.reports and harness.reports[-1].header.stamp.sec == 4)
    r = harness.reports[-1]
    expected = frozen_analysis(omega, NU, Damping(B, B))
    assert r.frozen_stable and r.stable and not r.periodic
    assert r.omega == pytest.approx(omega)
    np.testing.assert_allclose(r.roots_real, expected.roots.real, rtol=1e-12)
    np.testing.assert_allclose(r.hurwitz, expected.hurwitz, rtol=1e-12)
    assert math.isnan(r.period_s) and all(math.isnan(x) for x in r.floquet_multipliers_abs)
    assert (r.header.stamp.sec, r.header.stamp.nanosec) == (4, 0)  # the latest input's stamp
    assert r.header.frame_id == 'gyrocompass'
    values = {kv.key: kv.value for kv in harness.status().values}
    assert values['verdict'] == 'stable' and values['segment kind'] == 'cruise'


def test_warn_when_the_margin_is_below_the_threshold(harness):
    harness.feed(np.arange(0.0, 3.0), [0.95 * NU] * 3)
    assert harness.wait_level('WARN')
    assert 'margin' in harness.status().message
    assert harness.reports[-1].stable


def test_error_when_omega_exceeds_nu_with_dissipation(harness):
    harness.feed(np.arange(0.0, 3.0), [1.5 * NU] * 3, b1=1e-9, b2=1e-9)
    assert harness.wait_level('ERROR')
    assert not harness.reports[-1].stable and not harness.reports[-1].frozen_stable


def test_warn_when_no_dissipation(harness):
    harness.feed(np.arange(0.0, 3.0), [0.3 * NU] * 3, b1=0.0, b2=0.0)
    assert harness.wait_level('WARN')
    assert 'neutral' in harness.status().message


def test_warn_on_a_turn_that_breaks_the_frozen_criterion_but_is_floquet_stable(harness):
    # 70 deg N, 20 kn, 3 deg/s: Omega(t) peaks at ~3 nu, the Floquet multipliers stay inside the unit circle.
    lat, speed, rate = math.radians(70.0), 20.0 * KNOT, math.radians(3.0)
    planned = PlannedSegment(1, Segment('turn', math.inf, rate), 0.0, ShipState(lat, 0.0, math.pi, speed))
    tau = np.arange(0.0, 10.0, 0.5)
    omegas = segment_omega_rad_s(planned, tau)
    harness.feed(np.arange(0.0, 2.0), [U * math.sin(lat)] * 2)
    for t, w in zip(tau, omegas):
        harness.publish_sample(2.0 + t, w, segment=(1, 'turn'),
                               motion=(lat, (math.pi + rate * t) % (2 * math.pi), speed, rate))
        harness.executor.spin_once(timeout_sec=0.0)
    assert harness.wait_for(lambda: harness.reports and harness.reports[-1].periodic)
    assert harness.wait_level('WARN')
    assert 'frozen-time criterion violated' in harness.status().message
    r = harness.reports[-1]
    assert r.segment_index == 1 and r.segment_kind == 'turn'
    assert r.period_s == pytest.approx(120.0)
    assert r.stable and not r.frozen_stable and r.max_omega_ratio > 1.0
    assert max(r.floquet_multipliers_abs) < 1.0
    # Where on the circle the node started its analysis does not matter.
    ref = sr.turn_analysis(planned, NU, Damping(B, B))
    np.testing.assert_allclose(r.floquet_exponents_real, ref.exponents.real, rtol=0, atol=1e-12)
    # Several more reports on the same segment: it was analysed once.
    misses = sr.turn_analysis.cache_info().misses
    count = len(harness.reports)
    assert harness.wait_for(lambda: len(harness.reports) >= count + 4)
    assert sr.turn_analysis.cache_info().misses == misses


@pytest.mark.parametrize('harness', [{'stale_timeout_s': 0.3}], indirect=True)
def test_stale_after_the_input_stops(harness):
    harness.feed(np.arange(0.0, 3.0), [U * 0.7] * 3)
    assert harness.wait_level('OK')
    assert harness.wait_level('STALE', timeout_s=3.0)
    assert 'no input for' in harness.status().message


@pytest.mark.parametrize('harness', [{'use_sim_time': True, 'stale_timeout_s': 5.0}], indirect=True)
def test_reports_follow_simulation_time(harness):
    harness.clock_pub.publish(Clock(clock=to_time(1000.0)))
    harness.spin(0.2)
    harness.feed([999.0, 1000.0], [U * 0.7] * 2)
    harness.clock_pub.publish(Clock(clock=to_time(1001.0)))
    assert harness.wait_level('OK')
    stamp = harness.diagnostics[-1].header.stamp
    assert 1000 <= stamp.sec <= 1001  # simulation time, not the wall clock's ~1.7e9 s
    # The wall clock runs on, the simulation clock stands still: not stale.
    harness.diagnostics.clear()
    harness.spin(0.5)
    assert all(LEVEL[d.status[0].level] != 'STALE' for d in harness.diagnostics)
    # Six simulated seconds without input: stale.
    for t in np.arange(1001.5, 1008.0, 0.5):
        harness.clock_pub.publish(Clock(clock=to_time(t)))
        harness.spin(0.02)
    assert harness.wait_level('STALE', timeout_s=3.0)


@pytest.mark.parametrize('harness', [{'estimate_every_s': 0.0, 'estimate_bin_s': 10.0}], indirect=True)
def test_measured_decay_rate_and_period_from_the_state_stream(harness):
    # The state of (1.7) at 45 deg on a fixed base, sampled every 10 s for 2 Schuler
    # periods: the measured slowest mode within 1 % of the predicted root of (2.2).
    omega = U * math.sin(math.radians(45.0))
    t = np.arange(0.0, 2.0 * 2.0 * math.pi / NU, 10.0)
    x0 = np.array([300.0 * math.radians(3.0), 0.0, 0.0, 0.0])
    x = solve_ivp(lambda _, y: state_rate(y, omega, NU, Damping(B, B)), (0.0, t[-1]), x0, method='DOP853',
                  rtol=1e-11, atol=1e-12, t_eval=t).y
    for k in range(t.size):
        harness.publish_sample(t[k], omega, alpha1=x[0, k], delta1=x[2, k])
        if k % 20 == 0:
            harness.spin(0.01)
    assert harness.wait_for(lambda: harness.reports and math.isfinite(harness.reports[-1].measured_decay_rate),
                            timeout_s=10.0)
    r = harness.reports[-1]
    assert r.measured_decay_rate == pytest.approx(r.predicted_decay_rate, rel=0.01)
    assert r.measured_period_s == pytest.approx(r.predicted_period_s, rel=0.01)


@pytest.mark.parametrize('harness', [{'estimate_every_s': 0.0}], indirect=True)
def test_measured_fields_are_nan_until_one_and_a_half_periods(harness):
    omega = U * 0.7
    t = np.arange(0.0, 0.5 * 2.0 * math.pi / NU, 10.0)
    for k in range(t.size):
        harness.publish_sample(t[k], omega, alpha1=math.cos(NU * t[k]), delta1=math.sin(NU * t[k]))
    assert harness.wait_for(lambda: harness.reports)
    harness.spin(0.2)
    assert math.isnan(harness.reports[-1].measured_decay_rate) and math.isnan(harness.reports[-1].measured_period_s)


BASHIROV_SCENARIO = """\
gyrocompass_node:
  ros__parameters:
    model: bashirov
    start:
      latitude_deg: 45.0
    gyro:
      initial_azimuth_error_deg: 5.0
"""


@pytest.fixture
def bashirov_harness(tmp_path):
    path = tmp_path / 'bashirov.yaml'
    path.write_text(BASHIROV_SCENARIO)
    h = Harness(scenario_file=str(path))
    yield h
    h.close()


def test_nonlinear_model_fields_from_the_scenario_file_and_no_dissipation(bashirov_harness):
    from gyrocompass_sim.sim.scenario import load_scenario
    h = bashirov_harness
    expected = sr.nonlinear_model_fields('bashirov', load_scenario(h.node.get_parameter('scenario_file').value))
    if not expected:
        pytest.skip('gyrocompass_sim.physics.bashirov_periods not importable')
    omega = U * math.sin(math.radians(45.0))
    for t in range(3):
        h.publish_sample(float(t), omega, model='bashirov', b1=math.nan, b2=math.nan, alpha1=math.nan,
                         delta1=math.nan)
    assert h.wait_level('WARN')
    assert 'neutral' in h.status().message  # Bashirov's gyrocompass has no dissipation
    r = h.reports[-1]
    assert r.model == 'bashirov'
    assert r.angular_momentum == pytest.approx(expected['angular_momentum'])
    assert r.slow_period_quadrature_s == pytest.approx(expected['slow_period_quadrature_s'])
    assert r.slow_motion_case == expected['slow_motion_case']


def ros_env():
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.mark.skipif(not EXECUTABLE.exists(), reason='colcon workspace not built')
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_executable_reports_stale_and_exits_cleanly_on_a_signal(sig):
    proc = subprocess.Popen([sys.executable, str(EXECUTABLE), '--ros-args', '-p', 'report_rate_hz:=10.0'],
                            env=ros_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = Node('stability_probe', context=context)
    got = []
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, got.append, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        end = time.monotonic() + 20.0
        while not got and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=20)
    assert got and LEVEL[got[-1].status[0].level] == 'STALE'
    assert got[-1].status[0].name == 'stability_node: gyrocompass stability'
    assert proc.returncode == 0, err
    assert 'Traceback' not in err


@pytest.mark.skipif(not EXECUTABLE.exists(), reason='colcon workspace not built')
def test_executable_refuses_a_bad_parameter_in_one_line():
    message = refused_at_start_up([sys.executable, EXECUTABLE, '--ros-args', '-p', 'warn_margin_ratio:=2.0'],
                                  'stability_node', ros_env(), timeout_s=30.0)
    assert message.startswith('parameter warn_margin_ratio')
