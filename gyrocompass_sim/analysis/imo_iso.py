"""The IMO A.424(XI) / A.821(19) and ISO 22090-1 checks that a simulation can make.

Computed from arrays (numpy only); reading a bag is the job of
:mod:`gyrocompass_sim.commands.report`. Inside: SI units and radians. The rows of the report
are the boundary where degrees appear: angles in deg, times in s.

The quantity judged everywhere is the error of the published heading as a user receives it,

    e(t) = published heading - true heading,

wrapped to (-pi, pi]. IMO A.424 4.2.3 states its under-way figures (+-0.25 deg sec(phi)
residual, +-2 deg after a rapid speed change, +-3 deg after a 180 deg course change) for a
compass *with speed and course correction applied*; the simulated compass applies it itself
(:mod:`gyrocompass_sim.sim.corrector`), so e is the corrected output and the report subtracts
nothing. A compass run without a corrector (``corrector.mode: none``) publishes its raw
heading, alpha* included, and is judged on that. On a ship at rest alpha* = 0 and the
correction is zero, which is where the static checks of ISO 22090-1 (settling, settle point)
are defined.

Comparisons allow ``Criteria.rounding_tolerance_deg`` (1e-9 deg): published readings are
quantised to 0.1 deg, so a band or an error of exactly a limit is common, and its
floating-point value may land a few ulps either side of it.

Koshlyakov's ideal compass has no deviation after a manoeuvre: its tuning condition (1.2)
holds by construction, so a manoeuvre changes alpha* and Omega but excites no swing. The
error after a manoeuvre is then the corrector's residual and the noise alone, and a row that
passes says so (:data:`IDEAL_MODEL_BASIS`) instead of a plain PASS.

The static checks (settling time, settle point error, RMS) use only the part of the trace
before the first manoeuvre starts: a manoeuvre is not part of ISO's settling procedure.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from gyrocompass_sim.physics.angles import wrap_pi
from gyrocompass_sim.physics.earth import EARTH
from gyrocompass_sim.physics.motion import SegmentKind

COURSE_CHANGE = 'course_change'
IDEAL_MODEL_BASIS = 'met by construction of the ideal model'
SPEED_CHANGE = 'speed_change'
_MANOEUVRE_OF_SEGMENT = {SegmentKind.CRUISE: None, SegmentKind.TURN: COURSE_CHANGE,
                         SegmentKind.ACCELERATE: SPEED_CHANGE}


@dataclass(frozen=True)
class Criteria:
    """Limits and procedure of the checks, with the figures of the standards as defaults.

    Attributes:
        settling_time_s: IMO A.424 4.1.1: settle within 6 h.
        settle_band_deg: ISO 22090-1 3.10: three readings 30 min apart within a 0.7 deg band.
        settle_interval_s: ISO 22090-1 3.10: 30 min between those readings.
        settle_point_error_deg: IMO A.424 4.1.2: +-0.75 deg x sec(latitude).
        settle_point_rms_deg: IMO A.424 4.1.2: RMS about the mean < 0.25 deg x sec(latitude).
        settle_point_readings: ISO 22090-1 3.11 / IMO A.424 4.1.2: the mean of 10 readings ...
        settle_point_interval_s: ... at 20 min intervals.
        residual_under_way_deg: IMO A.424 4.2 (under way): residual steady-state error under way, after the
            speed correction, +-0.25 deg x sec(latitude); judged on the mean error of each
            steady stretch under way (settled, off manoeuvres and the window after them).
        error_after_course_change_deg: IMO A.424 4.2.3 (20 kn): +-3 deg after a 180 deg turn.
        error_after_speed_change_deg: IMO A.424 4.2.3 (20 kn): +-2 deg after a rapid speed change.
        course_change_tolerance_deg: a turn counts as "180 deg" if |change| is within this of 180.
        rounding_tolerance_deg: every comparison with a limit allows this much: far below the
            0.1 deg display resolution, far above the rounding of readings that are multiples of it.
        min_window_after_manoeuvre_s: how long after a manoeuvre the trace must go on (before the
            next manoeuvre or its end) for a PASS to be given: one undamped Schuler period
            2 pi / nu (84.4 min), long enough for the first and largest swing of the damped
            oscillation the manoeuvre excites. A shorter window can still give a FAIL.
    """

    settling_time_s: float = 6.0 * 3600.0
    settle_band_deg: float = 0.7
    settle_interval_s: float = 30.0 * 60.0
    settle_point_error_deg: float = 0.75
    settle_point_rms_deg: float = 0.25
    settle_point_readings: int = 10
    settle_point_interval_s: float = 20.0 * 60.0
    residual_under_way_deg: float = 0.25
    error_after_course_change_deg: float = 3.0
    error_after_speed_change_deg: float = 2.0
    course_change_tolerance_deg: float = 10.0
    min_window_after_manoeuvre_s: float = EARTH.schuler_period_s
    rounding_tolerance_deg: float = 1e-9


@dataclass(frozen=True)
class Manoeuvre:
    """One manoeuvre found in the ship's motion.

    Attributes:
        kind: COURSE_CHANGE (one or more consecutive turn segments) or SPEED_CHANGE (one or
            more consecutive accelerate segments).
        start_s: time of the first sample in the manoeuvre, s.
        end_s: time of the first sample after it, s; inf if the trace ends during it (there is
            then nothing after it to judge).
        heading_change_rad: signed change of true heading over it, rad, positive = starboard.
        speed_change_mps: change of speed over it, m/s.
    """

    kind: str
    start_s: float
    end_s: float
    heading_change_rad: float
    speed_change_mps: float


@dataclass(frozen=True)
class CompassTrace:
    """What the report is computed from: arrays of shape (N,), all sampled at ``t_s``.

    Attributes:
        t_s: simulation time, s, strictly increasing.
        heading_error_rad: published - true heading, rad (the corrected output when the
            compass's corrector is on).
        latitude_rad: the ship's latitude, rad.
        manoeuvres: from :func:`find_manoeuvres`, in time order.
        switch_on_s: when the compass was switched on, s; None = at ``t_s[0]``; NaN = unknown
            (the recording started later), which makes the settling time n/a.
        speed_mps: (N,) the ship's speed, m/s; None = unknown, which makes the under-way
            residual n/a.
    """

    t_s: np.ndarray
    heading_error_rad: np.ndarray
    latitude_rad: np.ndarray
    manoeuvres: tuple[Manoeuvre, ...] = ()
    switch_on_s: float | None = None
    speed_mps: np.ndarray | None = None

    def __post_init__(self):
        names = ('t_s', 'heading_error_rad', 'latitude_rad') + (('speed_mps',) if self.speed_mps is not None else ())
        arrays = [np.array(getattr(self, name), dtype=float) for name in names]
        for name, array in zip(names, arrays):
            if array.ndim != 1 or array.shape != arrays[0].shape:
                raise ValueError(f'{name}: must be 1-D with the shape of t_s {arrays[0].shape}, '
                                 f'got {array.shape}')
            if not np.all(np.isfinite(array)):
                raise ValueError(f'{name}: must be finite everywhere')
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if arrays[0].size == 0:
            raise ValueError('t_s: the trace is empty')
        if np.any(np.diff(arrays[0]) <= 0.0):
            raise ValueError('t_s: must be strictly increasing')
        object.__setattr__(self, 'manoeuvres',
                           tuple(sorted(self.manoeuvres, key=lambda m: m.start_s)))
        if self.switch_on_s is None:
            object.__setattr__(self, 'switch_on_s', float(arrays[0][0]))

    @property
    def residual_error_rad(self) -> np.ndarray:
        """The heading error wrapped to (-pi, pi], rad: the residual a user sees (module docstring)."""
        return wrap_pi(self.heading_error_rad)


@dataclass(frozen=True)
class ReportRow:
    """One line of the report.

    Attributes:
        name: stable identifier of the check.
        value: measured value in ``unit``; NaN if the check cannot be made on the trace,
            inf for a settling time when the compass never settled.
        unit: 's' or 'deg'.
        limit: the limit in ``unit`` (sec(latitude) already applied where the standard says so).
        passed: True / False, or None when the check cannot be made.
        relation: how value is compared with limit: '<=', '<' or '|x|<='.
        basis: '' or IDEAL_MODEL_BASIS: what a pass rests on.
    """

    name: str
    value: float
    unit: str
    limit: float
    passed: bool | None
    relation: str = '<='
    basis: str = ''


def find_manoeuvres(t_s: np.ndarray, segment_index: np.ndarray,
                    segment_kind: Sequence[str], true_heading_rad: np.ndarray,
                    speed_mps: np.ndarray) -> tuple[Manoeuvre, ...]:
    """The course changes and speed changes in a ship's motion, from its segment arrays.

    Consecutive segments of kind 'turn' (e.g. two 90 deg turns one after the other) are one
    COURSE_CHANGE; consecutive 'accelerate' segments are one SPEED_CHANGE. The heading and
    speed changes are taken from the sample before the manoeuvre to the sample after it, the
    heading unwrapped sample to sample (so the samples must be closer than a half turn).

    Args:
        t_s: (N,) sample times, s, strictly increasing.
        segment_index: (N,) 0-based segment index, non-decreasing.
        segment_kind: (N,) 'cruise', 'turn' or 'accelerate'.
        true_heading_rad: (N,) true heading, rad.
        speed_mps: (N,) speed over ground, m/s.
    """
    t_s = np.asarray(t_s, dtype=float)
    index = np.asarray(segment_index)
    heading = np.asarray(true_heading_rad, dtype=float)
    speed = np.asarray(speed_mps, dtype=float)
    kinds = list(segment_kind)
    if not (t_s.ndim == 1 and index.shape == heading.shape == speed.shape == t_s.shape
            and len(kinds) == t_s.size):
        raise ValueError('find_manoeuvres: the arrays must be 1-D and of one length')
    if np.any(np.diff(index.astype(np.int64)) < 0):
        raise ValueError('segment_index: must not decrease')
    unknown = sorted(set(kinds) - set(_MANOEUVRE_OF_SEGMENT))
    if unknown:
        raise ValueError(f'segment_kind {unknown[0]!r}: must be one of cruise, turn, accelerate')
    manoeuvre_of = [_MANOEUVRE_OF_SEGMENT[kind] for kind in kinds]
    found = []
    first = 0
    while first < t_s.size:
        kind = manoeuvre_of[first]
        last = first
        while last + 1 < t_s.size and manoeuvre_of[last + 1] == kind:
            last += 1
        if kind is not None:
            before = max(first - 1, 0)
            after = min(last + 1, t_s.size - 1)
            unwrapped = np.unwrap(heading[before:after + 1])
            end_s = float(t_s[after]) if after > last else math.inf
            found.append(Manoeuvre(kind=kind, start_s=float(t_s[first]), end_s=end_s,
                                   heading_change_rad=float(unwrapped[-1] - unwrapped[0]),
                                   speed_change_mps=float(speed[after] - speed[before])))
        first = last + 1
    return tuple(found)


def _static_part(trace: CompassTrace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, residual error and latitude before the first manoeuvre starts."""
    keep = np.ones(trace.t_s.shape, dtype=bool)
    if trace.manoeuvres:
        keep = trace.t_s < trace.manoeuvres[0].start_s
    return trace.t_s[keep], trace.residual_error_rad[keep], trace.latitude_rad[keep]


def settled_time(t_s: np.ndarray, error_rad: np.ndarray,
                 criteria: Criteria = Criteria()) -> float:
    """Earliest instant the compass is settled per ISO 22090-1 3.10, s; NaN if it never is.

    Settled: three readings taken at 30 min intervals lie within a 0.7 deg band. The first
    reading is tried at every sample time t_i; the readings at t_i + 30 min and t_i + 60 min
    are linearly interpolated. ISO 22090-1 3.10 (note) ends the settling time at the *third*
    reading of the settle, so the instant returned is t_i + 60 min for the earliest such t_i.

    Args:
        t_s: (N,) sample times, s, strictly increasing.
        error_rad: (N,) compass error, rad.
    """
    span = 2.0 * criteria.settle_interval_s
    first = t_s[t_s + span <= t_s[-1]]
    if first.size == 0:
        return math.nan
    readings = np.stack([np.interp(first + k * criteria.settle_interval_s, t_s, error_rad)
                         for k in range(3)])
    band = readings.max(axis=0) - readings.min(axis=0)
    settled = np.flatnonzero(band <= math.radians(criteria.settle_band_deg + criteria.rounding_tolerance_deg))
    return float(first[settled[0]] + span) if settled.size else math.nan


def _settling_row(t_s, switch_on_s, settled_s, criteria) -> ReportRow:
    """IMO A.424 4.1.1: settled within 6 h of switch-on, settled as ISO 22090-1 3.10 defines it."""
    limit = criteria.settling_time_s
    row = dict(name='settling_time', unit='s', limit=limit, relation='<=')
    if not math.isfinite(switch_on_s):
        return ReportRow(value=math.nan, passed=None, **row)
    if math.isfinite(settled_s):
        value = settled_s - switch_on_s
        return ReportRow(value=value, passed=bool(value <= limit), **row)  # times: no rounding
    # Never settled: a FAIL only if the trace covers the whole allowed time.
    if t_s.size and t_s[-1] >= switch_on_s + limit:
        return ReportRow(value=math.inf, passed=False, **row)
    return ReportRow(value=math.nan, passed=None, **row)


def _settle_point_rows(t_s, error_rad, latitude_rad, settled_s, criteria) -> list[ReportRow]:
    """ISO 22090-1 3.11 / IMO A.424 4.1.2: the mean of the readings at t_settled + k * 20 min,
    k = 0 .. 9 (the first reading is the one that completed the settle), and their RMS about
    that mean; limits times sec(phi), phi the mean latitude at the readings."""
    times = settled_s + criteria.settle_point_interval_s * np.arange(
        criteria.settle_point_readings)
    secant = math.nan
    if math.isfinite(settled_s) and times[-1] <= t_s[-1]:
        readings = np.interp(times, t_s, error_rad)
        secant = 1.0 / math.cos(float(np.mean(np.interp(times, t_s, latitude_rad))))
        mean = float(np.mean(readings))
        error_deg = math.degrees(mean)
        rms_deg = math.degrees(float(np.sqrt(np.mean((readings - mean) ** 2))))
    if math.isnan(secant):
        return [ReportRow('settle_point_error', math.nan, 'deg', criteria.settle_point_error_deg,
                          None, '|x|<='),
                ReportRow('settle_point_rms', math.nan, 'deg', criteria.settle_point_rms_deg,
                          None, '<')]
    error_limit = criteria.settle_point_error_deg * secant
    rms_limit = criteria.settle_point_rms_deg * secant
    tolerance = criteria.rounding_tolerance_deg
    return [ReportRow('settle_point_error', error_deg, 'deg', error_limit,
                      bool(abs(error_deg) <= error_limit + tolerance), '|x|<='),
            ReportRow('settle_point_rms', rms_deg, 'deg', rms_limit,
                      bool(rms_deg < rms_limit - tolerance), '<')]


def _error_after_row(trace: CompassTrace, name: str, events: Sequence[Manoeuvre],
                     limit_deg: float, criteria: Criteria) -> ReportRow:
    """IMO A.424 4.2.3: max |residual error| from the end of each manoeuvre to the start of the
    next one (any kind) or the end of the trace; the worst over ``events``. A window shorter than
    ``criteria.min_window_after_manoeuvre_s`` can only contribute a FAIL."""
    error_deg = np.degrees(np.abs(trace.residual_error_rad))
    starts = [m.start_s for m in trace.manoeuvres]
    complete, exceeding = [], []
    for event in events:
        later = [s for s in starts if s >= event.end_s and s > event.start_s]
        stop = min(later) if later else math.inf
        window = (trace.t_s >= event.end_s) & (trace.t_s < stop)
        if not np.any(window):
            continue
        worst = float(np.max(error_deg[window]))
        length = min(stop, float(trace.t_s[-1])) - event.end_s
        if worst > limit_deg + criteria.rounding_tolerance_deg:
            exceeding.append(worst)
        elif length >= criteria.min_window_after_manoeuvre_s:
            complete.append(worst)
    if exceeding:
        return ReportRow(name, max(exceeding), 'deg', limit_deg, False, '|x|<=')
    if complete:
        return ReportRow(name, max(complete), 'deg', limit_deg, True, '|x|<=', IDEAL_MODEL_BASIS)
    return ReportRow(name, math.nan, 'deg', limit_deg, None, '|x|<=')


def _under_way_row(trace: CompassTrace, settled_s: float, criteria: Criteria) -> ReportRow:
    """IMO A.424 4.2 (under way): the worst |mean error| over the steady stretches under way.

    A steady stretch: speed > 0, at or after the settle, outside every manoeuvre and the
    ``min_window_after_manoeuvre_s`` after it, and itself at least that long, so that its
    mean spans a Schuler period. The limit is 0.25 deg x sec(mean latitude of the stretch).
    """
    none = ReportRow('residual_error_under_way', math.nan, 'deg', criteria.residual_under_way_deg, None, '|x|<=')
    if trace.speed_mps is None or not math.isfinite(settled_s):
        return none
    t = trace.t_s
    steady = (trace.speed_mps > 0.0) & (t >= settled_s)
    for m in trace.manoeuvres:
        steady &= ~((t >= m.start_s) & (t < m.end_s + criteria.min_window_after_manoeuvre_s))
    edges = np.flatnonzero(np.diff(np.concatenate(([0], steady.astype(np.int8), [0]))))
    worst = None
    for first, stop in zip(edges[::2], edges[1::2]):
        if t[stop - 1] - t[first] < criteria.min_window_after_manoeuvre_s:
            continue
        mean_deg = math.degrees(float(np.mean(trace.residual_error_rad[first:stop])))
        limit = criteria.residual_under_way_deg / math.cos(float(np.mean(trace.latitude_rad[first:stop])))
        excess = abs(mean_deg) - limit
        if worst is None or excess > worst[0]:
            worst = (excess, mean_deg, limit)
    if worst is None:
        return none
    _, mean_deg, limit = worst
    return ReportRow('residual_error_under_way', mean_deg, 'deg', limit,
                     bool(abs(mean_deg) <= limit + criteria.rounding_tolerance_deg), '|x|<=')


def evaluate(trace: CompassTrace, criteria: Criteria = Criteria()) -> tuple[ReportRow, ...]:
    """All the rows of the report, in a fixed order:

    settling_time (s, IMO A.424 4.1.1 with ISO 22090-1 3.10), settle_point_error and
    settle_point_rms (deg, IMO A.424 4.1.2 with ISO 22090-1 3.11), residual_error_under_way
    (deg, IMO A.424 4.2), error_after_180_course_change and error_after_speed_change (deg,
    IMO A.424 4.2.3).
    """
    t_s, error_rad, latitude_rad = _static_part(trace)
    settled_s = settled_time(t_s, error_rad, criteria) if t_s.size else math.nan
    rows = [_settling_row(t_s, trace.switch_on_s, settled_s, criteria)]
    rows += _settle_point_rows(t_s, error_rad, latitude_rad, settled_s, criteria)
    rows.append(_under_way_row(trace, settled_s, criteria))
    tolerance_rad = math.radians(criteria.course_change_tolerance_deg)
    half_turns = [m for m in trace.manoeuvres if m.kind == COURSE_CHANGE
                  and abs(abs(m.heading_change_rad) - math.pi) <= tolerance_rad]
    speed_changes = [m for m in trace.manoeuvres if m.kind == SPEED_CHANGE]
    rows.append(_error_after_row(trace, 'error_after_180_course_change', half_turns,
                                 criteria.error_after_course_change_deg, criteria))
    rows.append(_error_after_row(trace, 'error_after_speed_change', speed_changes,
                                 criteria.error_after_speed_change_deg, criteria))
    return tuple(rows)


def _number(value: float, unit: str) -> str:
    return f'{value:.0f} {unit}' if unit == 's' else f'{value:.3f} {unit}'


def _limit_text(row: ReportRow) -> str:
    bound = _number(abs(row.limit), row.unit)
    return '\u00b1' + bound if row.relation == '|x|<=' else f'{row.relation} {bound}'


def format_table(rows: Sequence[ReportRow]) -> str:
    """A text table: check, measured value, limit, PASS / FAIL / n/a."""
    lines = [('check', 'measured', 'limit', 'result')]
    for row in rows:
        if math.isnan(row.value):
            measured = 'n/a'
        elif math.isinf(row.value):
            measured = 'not settled'
        else:
            measured = _number(row.value, row.unit)
        result = {True: 'PASS', False: 'FAIL', None: 'n/a'}[row.passed]
        if row.passed and row.basis:
            result = f'PASS, {row.basis}'
        lines.append((row.name, measured, _limit_text(row), result))
    widths = [max(len(line[i]) for line in lines) for i in range(4)]
    return '\n'.join(f'{a:<{widths[0]}}  {b:>{widths[1]}}  {c:>{widths[2]}}  {d}'.rstrip()
                     for a, b, c, d in lines)


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def to_json(rows: Sequence[ReportRow]) -> dict:
    """``{"rows": [{"name", "value", "unit", "limit", "passed", "basis"}]}``; NaN and inf become
    null (a null value with ``passed`` false is a compass that never settled); ``basis`` is
    null or what a pass rests on (IDEAL_MODEL_BASIS)."""
    return {'rows': [{'name': row.name, 'value': _finite_or_none(row.value), 'unit': row.unit,
                      'limit': _finite_or_none(row.limit), 'passed': row.passed, 'basis': row.basis or None}
                     for row in rows]}
