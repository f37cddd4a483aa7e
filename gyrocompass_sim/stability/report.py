"""The stability report of one segment: the analyses of physics/stability_* gathered as StabilityReport.msg.

Used by ``stability_node`` (live, from the message streams) and by ``gyrocompass
stability`` (offline, for every segment of a scenario); no rclpy here.

Two verdicts (Koshlyakov (1962), eqs. (2.2)-(2.4) and (4.4)-(4.6)):

- frozen time: Omega held at each instant, the Hurwitz criterion of (2.2): stable
  exactly when |Omega| < nu (2.3), unstable when |Omega| > nu (2.4), with any dissipation;
- periodic: on a turn Omega(t) is periodic, and the Floquet multipliers of the
  monodromy over one period decide. Averaging (4.4)-(4.6) predicts the motion to stay
  asymptotically stable even where |Omega(t)| > nu for part of the turn.

``stable`` is the periodic verdict on a turn and the frozen-time one elsewhere.
The turn analyses are cached per segment (an lru_cache keyed by the frozen segment,
nu and the damping), so a node fed at 1000 Hz never recomputes them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import functools
import math

import numpy as np

from gyrocompass_sim.physics import stability_floquet, stability_frozen
from gyrocompass_sim.physics.earth import EARTH, Earth
from gyrocompass_sim.physics.koshlyakov import Damping
from gyrocompass_sim.physics.motion import PlannedSegment, SegmentKind
from gyrocompass_sim.physics.segment_omega import segment_omega_rad_s
from gyrocompass_sim.physics.signal_estimates import OscillationEstimate
from gyrocompass_sim.physics.stability_frozen import NEUTRAL, STABLE, UNSTABLE

NAN4 = (math.nan,) * 4

# diagnostic_msgs/DiagnosticStatus levels (as ints: no ROS here).
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}

# Samples of Omega along a cruise or accelerate segment for its frozen-time fields:
# Omega changes there only with the latitude (and at the segment's jumps), smoothly.
SEGMENT_SAMPLES = 2049

# The fields of Bashirov's nonlinear model in StabilityReport.msg.
NONLINEAR_FIELDS = ('angular_momentum', 'pendulosity', 'slow_period_quadrature_s', 'slow_period_closed_form_s',
                    'nutation_frequency', 'slow_frequency', 'equilibrium_tilt_plus', 'equilibrium_tilt_minus',
                    'slow_motion_case')


@dataclass(frozen=True)
class StabilityReport:
    """StabilityReport.msg as a frozen dataclass: the same field names, SI units, NaN where a field does not apply.

    ``stamp_ns`` and ``frame_id`` are the message's header; ``verdict`` and
    ``frozen_verdict`` (``stable``, ``neutral`` or ``unstable``) say more than the bools
    (``neutral``: no root to the right of the axis, but no decay either, as without
    dissipation). Arrays are tuples of 4 floats.
    """

    model: str
    segment_index: int
    segment_kind: str
    omega: float
    schuler_frequency: float
    margin: float
    max_omega_ratio: float
    frozen_stable: bool
    hurwitz: tuple
    roots_real: tuple
    roots_imag: tuple
    decay_time_constant_s: float
    damped_period_s: float
    periodic: bool
    period_s: float
    floquet_multipliers_abs: tuple
    floquet_exponents_real: tuple
    floquet_exponents_imag: tuple
    averaged_exponents_real: tuple
    averaged_exponents_imag: tuple
    averaging_error: float
    stable: bool
    predicted_decay_rate: float
    predicted_period_s: float
    measured_decay_rate: float = math.nan
    measured_period_s: float = math.nan
    angular_momentum: float = math.nan
    pendulosity: float = math.nan
    slow_period_numerical_s: float = math.nan
    slow_period_quadrature_s: float = math.nan
    slow_period_closed_form_s: float = math.nan
    nutation_frequency: float = math.nan
    slow_frequency: float = math.nan
    equilibrium_tilt_plus: float = math.nan
    equilibrium_tilt_minus: float = math.nan
    slow_motion_case: str = ''
    stamp_ns: int = 0
    frame_id: str = ''
    verdict: str = UNSTABLE
    frozen_verdict: str = UNSTABLE

    def message_fields(self) -> dict:
        """The values of StabilityReport.msg's fields (all but ``header``), by name."""
        out = asdict(self)
        for extra in EXTRA_FIELDS:
            out.pop(extra)
        return out

    def to_json(self) -> dict:
        """message_fields() with NaN and +-inf as None (JSON has neither) and tuples as lists."""
        return {k: _json_value(v) for k, v in self.message_fields().items()}


EXTRA_FIELDS = ('stamp_ns', 'frame_id', 'verdict', 'frozen_verdict')
MESSAGE_FIELDS = tuple(f.name for f in fields(StabilityReport) if f.name not in EXTRA_FIELDS)


def _json_value(v):
    if isinstance(v, tuple):
        return [_json_value(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _floats(values) -> tuple:
    return tuple(float(x) for x in values)


@functools.lru_cache(maxsize=64)
def turn_analysis(planned: PlannedSegment, nu_rad_s: float, damping: Damping,
                  earth: Earth = EARTH) -> stability_floquet.TurnAnalysis:
    """The Floquet analysis of a turn, computed once per (segment, nu, damping, Earth): the monodromy
    of Koshlyakov (1962), eq. (1.7), over the turn's period, beside the averaging of eqs. (4.4)-(4.6)."""
    return stability_floquet.analyse_turn(planned, nu_rad_s, damping, earth)


@dataclass(frozen=True)
class OmegaRange:
    """min and max of |Omega| over (the part seen so far of) a segment, rad/s."""

    min_abs: float
    max_abs: float

    def including(self, omega_rad_s: float) -> 'OmegaRange':
        w = abs(omega_rad_s)
        return OmegaRange(min(self.min_abs, w), max(self.max_abs, w))


def nonlinear_model_fields(model: str, scenario=None, latitude_rad: float = math.nan) -> dict:
    """The Bashirov (1983), sec. 5 fields of the report (the slow period by the quadrature (5.1) and
    in closed form (5.19)-(5.20), the equilibria of (4.8)), from physics.bashirov_periods.slow_motion_summary.

    {} for the koshlyakov model, and when that module, or the scenario to read the
    gyro's parameters from, is not there. (The one place the nonlinear model enters
    the report: what ``params`` it takes is bashirov_periods' business.)
    """
    if model == 'koshlyakov' or scenario is None:
        return {}
    try:
        from gyrocompass_sim.physics import bashirov_periods
        from gyrocompass_sim.physics.bashirov import BashirovParameters
    except ImportError:
        return {}
    values = scenario.parameter_dict
    names = {f.name for f in fields(BashirovParameters)}
    params = BashirovParameters(**{k: (tuple(v) if isinstance(v, list) else v)
                                   for k, v in ((key.split('.', 1)[1], val) for key, val in values.items()
                                                if key.startswith('bashirov.')) if k in names})
    lat = scenario.start.latitude_rad if math.isnan(latitude_rad) else latitude_rad
    summary = bashirov_periods.slow_motion_summary(params, lat, scenario.gyro.initial_alpha_rad,
                                                   scenario.gyro.initial_beta_rad, earth=scenario.earth)
    return {name: getattr(summary, name) for name in NONLINEAR_FIELDS}


def build_report(*, model: str, segment_index: int, segment_kind: str, omega_rad_s: float, nu_rad_s: float,
                 damping: Damping, omega_range: OmegaRange,
                 turn: stability_floquet.TurnAnalysis | None = None,
                 measured: OscillationEstimate | None = None, nonlinear: dict | None = None,
                 stamp_ns: int = 0, frame_id: str = '') -> StabilityReport:
    """The report of a segment at the instant where Omega = ``omega_rad_s``.

    Frozen time: the roots and Hurwitz determinants of Koshlyakov (1962), eq. (2.2), the
    margin nu - |Omega| of (2.3); on a turn the Floquet verdict of ``turn`` decides.

    Args:
        omega_range: |Omega| over the segment (for a cruise or accelerate segment; a
            turn's comes from ``turn``, over min(duration, one period)).
        turn: the Floquet analysis when the segment is a turn.
        measured: the estimate from the state stream, if any.
        nonlinear: fields of Bashirov's model (nonlinear_model_fields).
    """
    now = stability_frozen.frozen_analysis(omega_rad_s, nu_rad_s, damping)
    if turn is not None:
        w_max, w_min = turn.omega_max_abs, turn.omega_min_abs
        frozen_verdict = turn.frozen_verdict
        verdict = turn.verdict
        margin = nu_rad_s - w_max
        slow = turn.slowest_exponent
        predicted_rate = -slow.real
        predicted_period = stability_frozen.damped_period_s(slow)
        periodic = dict(
            periodic=True, period_s=turn.period_s,
            floquet_multipliers_abs=_floats(np.abs(turn.multipliers)),
            floquet_exponents_real=_floats(turn.exponents.real),
            floquet_exponents_imag=_floats(turn.exponents.imag),
            averaged_exponents_real=_floats(turn.averaged.real),
            averaged_exponents_imag=_floats(turn.averaged.imag),
            averaging_error=turn.averaging_error)
    else:
        w_max, w_min = omega_range.max_abs, omega_range.min_abs
        frozen_verdict = stability_frozen.frozen_verdict_over(w_min, w_max, nu_rad_s, damping)
        verdict = frozen_verdict
        margin = now.margin_rad_s
        predicted_rate = now.slowest_decay_rate_per_s
        predicted_period = now.damped_period_s
        periodic = dict(periodic=False, period_s=math.nan, floquet_multipliers_abs=NAN4,
                        floquet_exponents_real=NAN4, floquet_exponents_imag=NAN4,
                        averaged_exponents_real=NAN4, averaged_exponents_imag=NAN4, averaging_error=math.nan)
    extra = dict(nonlinear or {})
    if measured is not None:
        extra.update(measured_decay_rate=measured.decay_rate_per_s, measured_period_s=measured.period_s)
        if model != 'koshlyakov':
            extra['slow_period_numerical_s'] = measured.period_s
    return StabilityReport(
        model=model, segment_index=int(segment_index), segment_kind=segment_kind,
        omega=float(omega_rad_s), schuler_frequency=float(nu_rad_s), margin=float(margin),
        max_omega_ratio=float(w_max / nu_rad_s),
        frozen_stable=frozen_verdict == STABLE,
        hurwitz=_floats(now.hurwitz), roots_real=_floats(now.roots.real), roots_imag=_floats(now.roots.imag),
        decay_time_constant_s=now.decay_time_constant_s, damped_period_s=now.damped_period_s,
        stable=verdict == STABLE,
        predicted_decay_rate=float(predicted_rate), predicted_period_s=float(predicted_period),
        stamp_ns=int(stamp_ns), frame_id=frame_id, verdict=verdict, frozen_verdict=frozen_verdict,
        **periodic, **extra)


def diagnostic_level(report: StabilityReport, warn_margin_ratio: float) -> tuple:
    """(level, message) by diagnostic_updater's conventions (STALE is the caller's: it knows the time).

    ERROR: unstable (Koshlyakov (1962), eq. (2.4), or a Floquet multiplier outside the
    unit circle). WARN: the frozen-time criterion (2.3) fails somewhere on the segment
    though the periodic analysis is stable; or the margin nu - |Omega| is below
    ``warn_margin_ratio`` nu; or the motion is only neutrally stable (no dissipation).
    OK otherwise.
    """
    ratio = report.margin / report.schuler_frequency
    if report.verdict == UNSTABLE:
        if report.periodic:
            return ERROR, (f'unstable: Floquet multiplier {max(report.floquet_multipliers_abs):.6g} > 1 '
                           f'on the {report.segment_kind} (segment {report.segment_index})')
        return ERROR, (f'unstable: |Omega| / nu = {report.max_omega_ratio:.3g} > 1 with dissipation '
                       f'(Koshlyakov (1962), eq. (2.4)), segment {report.segment_index}')
    if report.verdict == NEUTRAL:
        return WARN, 'neutrally stable: no dissipation, oscillations do not decay'
    if report.periodic and not report.frozen_stable:
        return WARN, (f'frozen-time criterion violated (max |Omega| / nu = {report.max_omega_ratio:.3g}) '
                      f'but the turn is stable (Floquet, max |multiplier| '
                      f'{max(report.floquet_multipliers_abs):.6g})')
    if ratio < warn_margin_ratio:
        return WARN, f'stable, small margin: (nu - |Omega|) / nu = {ratio:.3g} < {warn_margin_ratio:g}'
    return OK, f'stable, margin (nu - |Omega|) / nu = {ratio:.3g}'


def segment_omega_range(planned: PlannedSegment, horizon_s: float, earth: Earth = EARTH) -> OmegaRange:
    """min and max |Omega| of Koshlyakov (1962), eq. (1.5), over the first ``horizon_s`` of a cruise or
    accelerate segment (closed-form latitude)."""
    length = min(planned.segment.duration_s, horizon_s)
    tau = np.linspace(0.0, length, SEGMENT_SAMPLES) if length > 0.0 else np.zeros(1)
    w = np.abs(segment_omega_rad_s(planned, tau, earth))
    return OmegaRange(float(np.min(w)), float(np.max(w)))


def segment_report(planned: PlannedSegment, nu_rad_s: float, damping: Damping, model: str = 'koshlyakov',
                   horizon_s: float = math.inf, earth: Earth = EARTH,
                   nonlinear: dict | None = None) -> StabilityReport:
    """The report of a planned segment, at its first instant (tau = 0): Omega of Koshlyakov (1962),
    eq. (1.5), judged by (2.2)-(2.4), and on a turn by the Floquet multipliers of (1.7).

    Args:
        horizon_s: how much of an open-ended segment the frozen-time fields cover (the
            run's end); only its start if the run has no end.
    """
    omega0 = float(segment_omega_rad_s(planned, 0.0, earth))
    turn = turn_analysis(planned, nu_rad_s, damping, earth) if planned.segment.kind == SegmentKind.TURN else None
    horizon = horizon_s if math.isfinite(horizon_s) else 0.0
    rng = segment_omega_range(planned, horizon, earth) if turn is None else OmegaRange(abs(omega0), abs(omega0))
    return build_report(model=model, segment_index=planned.index, segment_kind=planned.segment.kind,
                        omega_rad_s=omega0, nu_rad_s=nu_rad_s, damping=damping, omega_range=rng, turn=turn,
                        nonlinear=nonlinear, stamp_ns=round(planned.start_time_s * 1e9))


def scenario_reports(scenario) -> list:
    """One report per planned segment of a scenario (gyrocompass_sim.sim.scenario.Scenario)."""
    nu = scenario.earth.schuler_frequency_rad_s
    end = scenario.end_time_s
    nonlinear = nonlinear_model_fields(scenario.model, scenario)
    out = []
    for planned in scenario.route.planned:
        horizon = end - planned.start_time_s if math.isfinite(end) else math.inf
        out.append(segment_report(planned, nu, scenario.gyro.damping, scenario.model, horizon, scenario.earth,
                                  nonlinear))
    return out
