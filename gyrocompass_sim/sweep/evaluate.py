"""One point of a sweep to one row of its table: a pure function of the point.

Nothing here depends on where it runs (which process, which Dask worker, in what
order), so every engine writes the same numbers, bit for bit. No rclpy unless a bag
is asked for (then :mod:`gyrocompass_sim.bag.batch` writes it, as ``gyrocompass run`` does).

The row of a point, by column (SI units; the degrees of the report at its boundary):

``stability.*``, over the segments of the scenario (gyrocompass_sim.stability.report,
each segment's report at its first instant, Koshlyakov (1962), eqs. (2.2)-(2.4)):

- ``verdict``, ``frozen_verdict``: the worst over the segments (unstable > neutral >
  stable); ``verdict`` is the periodic one on a turn, the frozen-time one elsewhere;
- ``periodic_verdict``: the worst periodic (Floquet) verdict over the turns, '' if none;
- ``max_omega_ratio``: max |Omega| / nu; ``margin_ratio``: min (nu - max|Omega|) / nu;
- ``floquet_multiplier_max``, ``floquet_exponent_max_real_per_s``,
  ``averaged_exponent_max_real_per_s`` (averaging (4.4)-(4.6)), ``averaging_error``:
  the largest over the turns (NaN without a turn);
- ``decay_rate_min_per_s``: the slowest predicted decay rate over the segments;
- ``worst_segment``: the segment with the worst verdict (then the largest |Omega| / nu).

``report.*``, from a batch run (gyrocompass_sim.analysis.imo_iso, IMO A.424 4.1-4.2 / ISO 22090-1 3.10-3.11):
``settling_time_s`` (inf: never settled though the run covers the 6 h allowed; NaN:
the run is too short to say), ``settle_point_error_deg``, ``settle_point_rms_deg``,
``error_after_180_course_change_deg``, ``error_after_speed_change_deg``,
``max_error_after_manoeuvres_deg`` (max |residual error| from the end of each
manoeuvre to the start of the next one or the end of the run), ``failed_checks``
(space-separated names) and ``result`` ('pass' unless a check failed).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from pathlib import Path
import shutil

import numpy as np

from gyrocompass_sim.errors import one_line

FLOAT, INT, STR = 'float', 'int', 'str'

STABILITY_COLUMNS = (
    ('stability.verdict', STR), ('stability.frozen_verdict', STR), ('stability.periodic_verdict', STR),
    ('stability.max_omega_ratio', FLOAT), ('stability.margin_ratio', FLOAT),
    ('stability.floquet_multiplier_max', FLOAT), ('stability.floquet_exponent_max_real_per_s', FLOAT),
    ('stability.averaged_exponent_max_real_per_s', FLOAT), ('stability.averaging_error', FLOAT),
    ('stability.decay_rate_min_per_s', FLOAT), ('stability.worst_segment', INT),
)
REPORT_ROWS = (('settling_time', 'report.settling_time_s'), ('settle_point_error', 'report.settle_point_error_deg'),
               ('settle_point_rms', 'report.settle_point_rms_deg'),
               ('error_after_180_course_change', 'report.error_after_180_course_change_deg'),
               ('error_after_speed_change', 'report.error_after_speed_change_deg'))
REPORT_COLUMNS = tuple((column, FLOAT) for _, column in REPORT_ROWS) + (
    ('report.max_error_after_manoeuvres_deg', FLOAT), ('report.failed_checks', STR), ('report.result', STR))
BAG_COLUMNS = (('bag', STR),)

_VERDICT_RANK = {'stable': 0, 'neutral': 1, 'unstable': 2}


@dataclass(frozen=True)
class Chunk:
    """A batch of points sent to a worker in one message (the base and the options once).

    base: the sweep's base parameters as (name, value) pairs.
    targets: every Target of the sweep's axes, by column, as (column, Target) pairs.
    compute: a spec.Compute.
    points: (index, config_hash, assignments) per point.
    bag_root: where bags go (DIR/bags), or None.
    """

    base: tuple
    targets: tuple
    compute: object
    points: tuple
    bag_root: str | None = None


def metric_columns(compute) -> tuple:
    """(column, kind) of the metrics a sweep with these options writes, in table order."""
    out = STABILITY_COLUMNS if compute.stability else ()
    if compute.report:
        out += REPORT_COLUMNS
    if compute.bag:
        out += BAG_COLUMNS
    return out


def failure_status(err: BaseException) -> str:
    """The status cell of a point that failed: the error on one line, prefixed by its type
    name unless it is the package's own ConfigError or SimulationDiverged."""
    from gyrocompass_sim.sim.params import ConfigError
    from gyrocompass_sim.sim.simulator import SimulationDiverged
    return one_line(err, with_type=not isinstance(err, (ConfigError, SimulationDiverged)))


def evaluate_chunk(chunk: Chunk) -> list:
    """The rows of a chunk's points, in its order."""
    targets = dict(chunk.targets)
    rows = []
    for index, config_hash, assignments in chunk.points:
        values = dict(chunk.base)
        for column, value in assignments:
            targets[column].apply(values, value)
        row = {'point': index, **dict(assignments), 'config_hash': config_hash}
        row.update(evaluate_point(values, config_hash, chunk.compute, chunk.bag_root))
        rows.append(row)
    return rows


def evaluate_point(values: dict, config_hash: str, compute, bag_root: str | None = None) -> dict:
    """The status and metrics of one configuration (whatever was computed before a failure is kept)."""
    from gyrocompass_sim.sim.scenario import scenario_from_parameters

    out = {'status': 'ok'}
    try:
        scenario = scenario_from_parameters(values)
        if scenario.config_hash() != config_hash:
            raise RuntimeError('configuration hash differs between the sweep and the scenario')
        if compute.stability:
            out.update(stability_metrics(scenario))
        if compute.simulates and not math.isfinite(scenario.end_time_s):
            raise ValueError('the scenario runs until stopped: set duration_s')
        if compute.report:
            out.update(report_metrics(scenario, compute.heading))
        if compute.bag:
            out['bag'] = write_bag(scenario, Path(bag_root), config_hash)
    except Exception as err:  # noqa: BLE001 - a failing point is a result; the sweep goes on
        out['status'] = failure_status(err)
    return out


def stability_metrics(scenario) -> dict:
    """The ``stability.*`` columns (module docstring) from scenario_reports: Koshlyakov (1962),
    eqs. (2.2)-(2.4) at frozen time, the Floquet multipliers of (1.7) on the turns."""
    from gyrocompass_sim.stability.report import scenario_reports

    reports = scenario_reports(scenario)
    nu = scenario.earth.schuler_frequency_rad_s
    turns = [r for r in reports if r.periodic]
    worst = max(reports, key=lambda r: (_VERDICT_RANK[r.verdict], r.max_omega_ratio))

    def turn_max(values):
        return max(values) if turns else math.nan

    return {
        'stability.verdict': _worst(r.verdict for r in reports),
        'stability.frozen_verdict': _worst(r.frozen_verdict for r in reports),
        'stability.periodic_verdict': _worst(r.verdict for r in turns) if turns else '',
        'stability.max_omega_ratio': max(r.max_omega_ratio for r in reports),
        'stability.margin_ratio': min(r.margin for r in reports) / nu,
        'stability.floquet_multiplier_max': turn_max(max(r.floquet_multipliers_abs) for r in turns),
        'stability.floquet_exponent_max_real_per_s': turn_max(max(r.floquet_exponents_real) for r in turns),
        'stability.averaged_exponent_max_real_per_s': turn_max(max(r.averaged_exponents_real) for r in turns),
        'stability.averaging_error': turn_max(r.averaging_error for r in turns),
        'stability.decay_rate_min_per_s': min(r.predicted_decay_rate for r in reports),
        'stability.worst_segment': worst.segment_index,
    }


def _worst(verdicts) -> str:
    return max(verdicts, key=_VERDICT_RANK.__getitem__)


def compass_trace(scenario, heading: str = 'published'):
    """Run the Simulator and gather the report's CompassTrace (no bag).

    heading: 'published' judges the published heading - true heading (noise included);
    'model' the noise-free corrected - true, GyroState.residual_error.
    """
    from gyrocompass_sim.analysis import imo_iso
    from gyrocompass_sim.physics.angles import wrap_pi
    from gyrocompass_sim.sim.simulator import Simulator

    names = ('t_s', 'residual_error_rad', 'published_heading_rad', 'true_heading_rad', 'latitude_rad', 'speed_mps')
    parts = {name: [] for name in names}
    index, kinds = [], []
    for block in Simulator(scenario):
        for name in names:
            parts[name].append(getattr(block, name))
        index.append(np.full(len(block), block.segment_index))
        kinds += [block.segment_kind] * len(block)
    a = {name: np.concatenate(parts[name]) for name in names}
    error = a['residual_error_rad'] if heading == 'model' else wrap_pi(a['published_heading_rad']
                                                                      - a['true_heading_rad'])
    manoeuvres = imo_iso.find_manoeuvres(a['t_s'], np.concatenate(index), kinds, a['true_heading_rad'],
                                        a['speed_mps'])
    return imo_iso.CompassTrace(a['t_s'], error, a['latitude_rad'], manoeuvres, speed_mps=a['speed_mps'])


def max_error_after_manoeuvres_deg(trace) -> float:
    """max |residual error| from the end of each manoeuvre to the next one's start (or the end), deg; NaN if none.

    The quantity IMO A.424 4.2.3 limits after a course or speed change, taken over every manoeuvre.
    """
    if not trace.manoeuvres:
        return math.nan
    after = np.zeros(trace.t_s.shape, dtype=bool)
    starts = [m.start_s for m in trace.manoeuvres] + [math.inf]
    for m, next_start in zip(trace.manoeuvres, starts[1:]):
        after |= (trace.t_s >= m.end_s) & (trace.t_s < next_start)
    if not after.any():
        return math.nan
    return math.degrees(float(np.max(np.abs(trace.residual_error_rad[after]))))


def report_metrics(scenario, heading: str = 'published') -> dict:
    """The ``report.*`` columns (module docstring) of a batch run of ``scenario``: the checks of
    IMO A.424 4.1-4.2 and ISO 22090-1 3.10-3.11 (:func:`gyrocompass_sim.analysis.imo_iso.evaluate`)."""
    from gyrocompass_sim.analysis import imo_iso

    trace = compass_trace(scenario, heading)
    rows = {row.name: row for row in imo_iso.evaluate(trace)}
    out = {column: float(rows[name].value) for name, column in REPORT_ROWS}
    out['report.max_error_after_manoeuvres_deg'] = max_error_after_manoeuvres_deg(trace)
    failed = [name for name, row in rows.items() if row.passed is False]
    out['report.failed_checks'] = ' '.join(failed)
    out['report.result'] = 'fail' if failed else 'pass'
    return out


def write_bag(scenario, bag_root: Path, config_hash: str) -> str:
    """The run's bag at ``bag_root/<hash>``, written beside it first so a half-written bag never has that name."""
    from gyrocompass_sim.bag.batch import run_to_bag
    from gyrocompass_sim.sim.stamps import resolve_epoch_ns

    bag_root.mkdir(parents=True, exist_ok=True)
    final = bag_root / config_hash
    partial = bag_root / f'.{config_hash}.partial'
    for stale in (partial, final):  # left by a sweep stopped before this point's row was written
        if stale.exists():
            shutil.rmtree(stale)
    run_to_bag(scenario, partial, resolve_epoch_ns(scenario.epoch_s))
    os.replace(partial, final)
    return f'{bag_root.name}/{config_hash}'
