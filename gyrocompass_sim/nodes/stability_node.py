"""``stability_node``: live stability diagnostics of the simulated gyrocompass.

Subscribes to ``/gyrocompass/state`` (GyroState: Omega, nu, b1, b2, alpha1, delta1) and
``/ship/motion`` (ShipMotion: segment index and kind, latitude, heading, speed, rate of
turn); publishes ``/gyrocompass/stability`` (StabilityReport) and ``/diagnostics``
(DiagnosticArray, diagnostic_updater's conventions) at ``report_rate_hz`` on the node's
clock, so with ``use_sim_time`` every report and every staleness check follows
simulation time, never the wall clock.

Per message it only files the sample: a running min/max of |Omega| over the segment
and a bin average of the state for the signal estimates. A turn's Floquet analysis is
made once per segment, from the first ShipMotion of the turn (where on the circle does
not matter: a shifted start gives a similar monodromy matrix), and cached. The node
does not know how long a turn lasts, so its frozen-time fields cover a full period
(``gyrocompass stability`` covers min(duration, period)). The signal estimate is
redone at most every ``estimate_every_s`` of simulation time. With ``use_sim_time``
the node's clock stands still when /clock does: staleness is then measured in
simulation time too (no input while the simulation runs on).

Levels: OK stable with margin; WARN frozen-time criterion violated on a turn the
Floquet analysis finds stable, or (nu - |Omega|) / nu < ``warn_margin_ratio``, or only
neutrally stable (no dissipation); ERROR unstable; STALE no input for ``stale_timeout_s``.
"""

from __future__ import annotations

import os

# Two cores are shared with the simulation: BLAS threads only contend for them, and a
# small SVD then takes 100x longer (set before numpy is first imported).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from collections import deque  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402

import rclpy  # noqa: E402
from rclpy._rclpy_pybind11 import RCLError  # noqa: E402
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from gyrocompass_msgs.msg import GyroState, ShipMotion, StabilityReport  # noqa: E402

from gyrocompass_sim import params, topics  # noqa: E402
from gyrocompass_sim.nodes.ros_parameters import declare_and_read, ros_init_error  # noqa: E402
from gyrocompass_sim.physics.earth import EARTH  # noqa: E402
from gyrocompass_sim.physics.koshlyakov import Damping  # noqa: E402
from gyrocompass_sim.physics.motion import PlannedSegment, Segment, ShipState  # noqa: E402
from gyrocompass_sim.physics.signal_estimates import estimate_oscillation  # noqa: E402
from gyrocompass_sim.scenario import load_scenario  # noqa: E402
from gyrocompass_sim import stability_report as sr  # noqa: E402

NODE_NAME = 'stability_node'
STATUS_NAME = 'gyrocompass stability'
MIN_PERIODS = 1.5

_P = params.ParamSpec
PARAMETERS = (
    _P('report_rate_hz', params.DOUBLE, 1.0, 'Hz', 'rate of /gyrocompass/stability and /diagnostics, on the '
       "node's clock (simulation time with use_sim_time)", min_value=0.001, max_value=100.0),
    _P('stale_timeout_s', params.DOUBLE, 5.0, 's', 'STALE when no state or motion message came for this long',
       min_value=0.001, max_value=1e6),
    _P('warn_margin_ratio', params.DOUBLE, 0.1, '', 'WARN when (nu - |Omega|) / nu falls below this',
       min_value=0.0, max_value=1.0),
    _P('hardware_id', params.STRING, 'gyrocompass_sim', '', 'hardware_id of the diagnostic status'),
    _P('estimate_window_s', params.DOUBLE, 20000.0, 's', 'trailing window of the state stream for the measured '
       'decay rate and period (simulation time)', min_value=1.0, max_value=1e8),
    _P('estimate_bin_s', params.DOUBLE, 10.0, 's', 'the state stream is averaged over bins of this length '
       'before the estimate', min_value=1e-3, max_value=1e5),
    _P('estimate_every_s', params.DOUBLE, 60.0, 's', 'simulation time between two signal estimates',
       min_value=0.0, max_value=1e6),
    _P('input_depth', params.INTEGER, 100, '', 'queue depth of the best-effort subscriptions',
       min_value=1, max_value=100000),
    _P('scenario_file', params.STRING, '', '', "the gyrocompass_node's parameter file, read only for the "
       "nonlinear (Bashirov) model's fields of the report; '' = none"),
)


class SignalWindow:
    """Bin averages of a (real or complex) signal over a trailing window of simulation time."""

    def __init__(self, bin_s: float, window_s: float):
        self.bin_s = bin_s
        self.bins = deque(maxlen=max(2, int(math.ceil(window_s / bin_s)) + 1))
        self.current = None
        self.total = 0.0
        self.count = 0
        self.version = 0

    def clear(self) -> None:
        self.bins.clear()
        self.current, self.total, self.count = None, 0.0, 0
        self.version += 1

    def add(self, t_s: float, value) -> None:
        k = math.floor(t_s / self.bin_s)
        if k != self.current:
            if self.count:
                self.bins.append(((self.current + 0.5) * self.bin_s, self.total / self.count))
                self.version += 1
            self.current, self.total, self.count = k, 0.0, 0
        self.total += value
        self.count += 1

    def arrays(self):
        return [t for t, _ in self.bins], [v for _, v in self.bins]


class SegmentTracker:
    """What the node knows of the segment in progress."""

    def __init__(self, index: int, kind: str, planned: PlannedSegment | None):
        self.index = index
        self.kind = kind
        self.planned = planned
        self.omega_range = None
        self.estimate = None
        self.estimate_version = -1
        self.estimate_t_s = -math.inf

    def include(self, omega: float) -> None:
        if math.isfinite(omega):
            self.omega_range = (sr.OmegaRange(abs(omega), abs(omega)) if self.omega_range is None
                                else self.omega_range.including(omega))


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _kv(key: str, value) -> KeyValue:
    if isinstance(value, float):
        value = f'{value:.6g}'
    return KeyValue(key=key, value=str(value))


class StabilityNode(Node):
    """Stability of the gyrocompass on the segment in progress, as StabilityReport and diagnostics."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        v = declare_and_read(self, PARAMETERS)
        self.warn_margin_ratio = v['warn_margin_ratio']
        self.stale_timeout_ns = round(v['stale_timeout_s'] * 1e9)
        self.hardware_id = v['hardware_id']
        self.estimate_every_s = v['estimate_every_s']
        self.window = SignalWindow(v['estimate_bin_s'], v['estimate_window_s'])
        self.scenario = load_scenario(v['scenario_file']) if v['scenario_file'] else None
        self.nonlinear = {}
        # Best effort takes from reliable and best-effort publishers alike, and never
        # slows an as-fast-as-possible simulation waiting for our acknowledgements.
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=v['input_depth'],
                         reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(GyroState, topics.STATE, self._on_state, qos)
        self.create_subscription(ShipMotion, topics.MOTION, self._on_motion, qos)
        self.report_pub = self.create_publisher(StabilityReport, topics.STABILITY, 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.timer = self.create_timer(1.0 / v['report_rate_hz'], self._on_timer)
        self.state = None            # the latest GyroState filed
        self.pending = None          # a GyroState waiting for the ShipMotion of its sample
        self.motion_sequence = -1
        self.segment = None
        self.last_input_ns = None
        self.last_report = None
        self.received = 0

    # ---- input -------------------------------------------------------------------------

    def _touch(self) -> None:
        self.last_input_ns = self.get_clock().now().nanoseconds
        self.received += 1

    def _on_state(self, msg: GyroState) -> None:
        self._touch()
        if self.pending is not None:
            self._file_state(self.pending)
        if msg.sequence == self.motion_sequence:
            self._file_state(msg)
            self.pending = None
        else:
            self.pending = msg

    def _on_motion(self, msg: ShipMotion) -> None:
        self._touch()
        if msg.sequence < self.motion_sequence:  # a new run
            self.segment = None
        self.motion_sequence = msg.sequence
        if self.segment is None or msg.segment_index != self.segment.index or msg.segment_kind != self.segment.kind:
            self._new_segment(msg)
        if self.pending is not None and self.pending.sequence == msg.sequence:
            self._file_state(self.pending)
            self.pending = None

    def _new_segment(self, msg: ShipMotion) -> None:
        planned = None
        if msg.segment_kind == 'turn' and msg.rate_of_turn != 0.0:
            # Any point of the circle will do (see the module docstring).
            planned = PlannedSegment(int(msg.segment_index), Segment('turn', math.inf, float(msg.rate_of_turn)), 0.0,
                                     ShipState(float(msg.latitude), float(msg.longitude), float(msg.heading),
                                               float(msg.speed)))
        self.segment = SegmentTracker(int(msg.segment_index), msg.segment_kind, planned)
        self.window.clear()

    def _file_state(self, msg: GyroState) -> None:
        self.state = msg
        if self.segment is not None:
            self.segment.include(msg.omega)
        t_s = _stamp_ns(msg.header.stamp) * 1e-9
        if math.isfinite(msg.alpha1) and math.isfinite(msg.delta1):
            self.window.add(t_s, complex(msg.alpha1, msg.delta1))
        else:
            value = msg.heading_error - msg.speed_deviation
            if math.isfinite(value):
                self.window.add(t_s, value)

    # ---- output ------------------------------------------------------------------------

    def _on_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self.pending is not None:
            self._file_state(self.pending)
            self.pending = None
        if self.last_input_ns is None:
            self._publish_diagnostics(sr.STALE, f'no input on {topics.STATE} and {topics.MOTION} yet', [], now_ns)
            return
        age_s = (now_ns - self.last_input_ns) * 1e-9
        if now_ns - self.last_input_ns > self.stale_timeout_ns:
            self._publish_diagnostics(sr.STALE, f'no input for {age_s:.3g} s', self._values(self.last_report, age_s),
                                      now_ns)
            return
        if self.state is None or self.segment is None:
            missing = topics.STATE if self.state is None else topics.MOTION
            self._publish_diagnostics(sr.STALE, f'no input on {missing} yet', [], now_ns)
            return
        report = self._report()
        if report is None:
            self._publish_diagnostics(sr.WARN, 'the state carries no Omega or nu', [], now_ns)
            return
        self.last_report = report
        level, text = sr.diagnostic_level(report, self.warn_margin_ratio)
        self.report_pub.publish(self._message(report))
        self._publish_diagnostics(level, text, self._values(report, age_s), now_ns)

    def _report(self) -> sr.StabilityReport | None:
        s, seg = self.state, self.segment
        nu = float(s.schuler_frequency)
        if not (math.isfinite(s.omega) and math.isfinite(nu)) or nu <= 0.0:
            return None
        # A model without Koshlyakov's dissipation sends NaN: it has none.
        damping = Damping(*(float(b) if math.isfinite(b) else 0.0 for b in (s.damping_b1, s.damping_b2)))
        if s.model != 'koshlyakov' and self.scenario is not None and not self.nonlinear:
            self.nonlinear = sr.nonlinear_model_fields(s.model, self.scenario)
        turn = sr.turn_analysis(seg.planned, nu, damping, EARTH) if seg.planned is not None else None
        rng = seg.omega_range or sr.OmegaRange(abs(s.omega), abs(s.omega))
        self._update_estimate(seg, turn, nu, damping)
        return sr.build_report(model=s.model, segment_index=seg.index, segment_kind=seg.kind,
                               omega_rad_s=float(s.omega), nu_rad_s=nu, damping=damping, omega_range=rng,
                               turn=turn, measured=seg.estimate,
                               nonlinear=self.nonlinear if s.model != 'koshlyakov' else None,
                               stamp_ns=_stamp_ns(s.header.stamp),
                               frame_id=s.header.frame_id)

    def _update_estimate(self, seg: SegmentTracker, turn, nu: float, damping: Damping) -> None:
        t_s = _stamp_ns(self.state.header.stamp) * 1e-9
        if seg.estimate_version == self.window.version or t_s - seg.estimate_t_s < self.estimate_every_s:
            return
        t, y = self.window.arrays()
        expected_period = 2.0 * math.pi / nu
        is_complex = bool(y) and isinstance(y[0], complex)
        n_modes = (2 if damping.b1_per_s == damping.b2_per_s else 4) if is_complex else 1
        seg.estimate = estimate_oscillation(t, y, n_modes=n_modes, offset=not is_complex, min_periods=MIN_PERIODS,
                                            min_duration_s=MIN_PERIODS * expected_period)
        seg.estimate_version, seg.estimate_t_s = self.window.version, t_s

    def _message(self, report: sr.StabilityReport) -> StabilityReport:
        msg = StabilityReport()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(report.stamp_ns, 1_000_000_000)
        msg.header.frame_id = report.frame_id
        for name, value in report.message_fields().items():
            setattr(msg, name, list(value) if isinstance(value, tuple) else value)
        return msg

    def _values(self, report: sr.StabilityReport | None, age_s: float) -> list:
        values = [_kv('input age [s]', age_s), _kv('messages received', self.received)]
        if report is None:
            return values
        r = report
        values += [
            _kv('model', r.model), _kv('segment index', r.segment_index), _kv('segment kind', r.segment_kind),
            _kv('verdict', r.verdict), _kv('frozen-time verdict', r.frozen_verdict),
            _kv('Omega [rad/s]', r.omega), _kv('nu [rad/s]', r.schuler_frequency),
            _kv('margin (nu - |Omega|) / nu', r.margin / r.schuler_frequency),
            _kv('max |Omega| / nu', r.max_omega_ratio),
            _kv('decay time constant [s]', r.decay_time_constant_s), _kv('damped period [s]', r.damped_period_s),
            _kv('periodic', r.periodic),
        ]
        if r.periodic:
            values += [_kv('period T [s]', r.period_s),
                       _kv('max |Floquet multiplier|', max(r.floquet_multipliers_abs)),
                       _kv('max Re Floquet exponent [1/s]', max(r.floquet_exponents_real)),
                       _kv('max Re averaged exponent [1/s]', max(r.averaged_exponents_real)),
                       _kv('averaging error [1/s]', r.averaging_error)]
        values += [_kv('predicted decay rate [1/s]', r.predicted_decay_rate),
                   _kv('predicted period [s]', r.predicted_period_s),
                   _kv('measured decay rate [1/s]', r.measured_decay_rate),
                   _kv('measured period [s]', r.measured_period_s)]
        return values

    def _publish_diagnostics(self, level: int, text: str, values: list, now_ns: int) -> None:
        status = DiagnosticStatus(level=bytes([level]), name=f'{self.get_name()}: {STATUS_NAME}', message=text,
                                  hardware_id=self.hardware_id, values=values)
        array = DiagnosticArray(status=[status])
        array.header.stamp.sec, array.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
        self.diag_pub.publish(array)


def main(args=None) -> int:
    """Entry point of ``ros2 run gyrocompass_sim stability_node``; 0 on SIGINT/SIGTERM, 2 on bad parameters."""
    try:
        rclpy.init(args=args)
    except RCLError as err:
        print(f'{NODE_NAME}: error: {ros_init_error(err)}', file=sys.stderr)
        return 2
    node = None
    executor = SingleThreadedExecutor()
    status = 0
    try:
        node = StabilityNode()
        executor.add_node(node)
        executor.spin()
    except params.ConfigError as err:
        print(f'{NODE_NAME}: error: {err}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
