"""Benchmark ``sweep_scaling``: points per second of a sweep with 1 and with 2 local workers, in one run.

The workload: a part of the shipped turn stability map (config/sweeps/turn_stability_map.yaml):
latitude 0-80 deg in 10 deg steps x rate of turn 0.5-5 deg/s in 0.5 deg/s steps x 10 and
30 kn, 180 points, each building its scenario (the route of a full circle) and the
stability report of both segments (the Floquet analysis of the turn). At ~10-20 ms a
point it is the cheapest kind of point a sweep has, so the one where the sweep's own
overhead (chunks sent to the workers, rows back, the CSV appended and flushed) shows most.

Each engine runs the whole sweep into a fresh DIR, pool start-up included (the forkserver
is started once, before the timed runs, as a first sweep in a session would). The ratio
is the speed-up, points/s with 2 workers over points/s with 1; the goal is >= 1.7 on 2
cores. Also reported: the same points evaluated in this process without any engine, and
from it the per-point overhead of the 1-worker pool. Each figure is the best of REPEATS
runs (the cores are shared; load only ever slows a run).
"""

from __future__ import annotations

from pathlib import Path
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
REPEATS = 3
GOAL = 1.7

SWEEP = """\
base: {base}
set:
  duration_s: 2040.0
  maneuvers.durations_s: [600.0, 1440.0]
axes:
  - parameter: start.latitude_deg
    range: {{start: 0.0, stop: 80.0, step: 10.0}}
  - parameter: maneuvers.turn_rates_dps[1]
    range: {{start: 0.5, stop: 5.0, step: 0.5}}
  - parameters: [start.speed_kn, 'maneuvers.speeds_kn[*]']
    values: [10.0, 30.0]
"""


def _sweep_once(sweep, workers: int, root: Path, k: int) -> float:
    from gyrocompass_sim.sweep.engines import LocalEngine
    from gyrocompass_sim.sweep.runner import run_sweep

    t0 = time.perf_counter()
    summary = run_sweep(sweep, root / f'w{workers}_{k}', LocalEngine(workers))
    wall = time.perf_counter() - t0
    if summary.ran != summary.distinct or summary.table_failed:
        raise RuntimeError(f'the benchmark sweep did not run cleanly: {summary}')
    return wall


def run() -> dict:
    from gyrocompass_sim.sweep.evaluate import evaluate_chunk
    from gyrocompass_sim.sweep.points import sweep_points
    from gyrocompass_sim.sweep.runner import make_chunks
    from gyrocompass_sim.sweep.spec import load_sweep

    with tempfile.TemporaryDirectory(prefix='bench_sweep_') as tmp:
        root = Path(tmp)
        path = root / 'sweep.yaml'
        path.write_text(SWEEP.format(base=REPO / 'config' / 'port_circulation_1dps.yaml'))
        sweep = load_sweep(path)
        points = sweep_points(sweep)
        n = len(points)

        # Start the forkserver (it imports the evaluation code once) before timing anything.
        warm = root / 'warm.yaml'
        warm.write_text(SWEEP.format(base=REPO / 'config' / 'port_circulation_1dps.yaml')
                        .replace('values: [10.0, 30.0]', 'values: [20.0]')
                        .replace('stop: 80.0, step: 10.0', 'stop: 0.0, step: 10.0'))
        _sweep_once(load_sweep(warm), 2, root, -1)

        inline_s = serial_s = parallel_s = float('inf')
        for k in range(REPEATS):
            t0 = time.perf_counter()
            for chunk in make_chunks(sweep, points, n):
                evaluate_chunk(chunk)
            inline_s = min(inline_s, time.perf_counter() - t0)
            serial_s = min(serial_s, _sweep_once(sweep, 1, root, k))
            parallel_s = min(parallel_s, _sweep_once(sweep, 2, root, k))

    one, two, inline = n / serial_s, n / parallel_s, n / inline_s
    return {'sweep_scaling': {
        'value': round(two, 2), 'unit': 'points/s',
        'ratio': round(two / one, 3),
        'ratio_meaning': f'speed-up of 2 local workers over 1 on the same sweep (goal >= {GOAL} on 2 cores)',
        'baseline': round(one, 2),
        'baseline_meaning': 'points/s with 1 local worker',
        'goal_met': two / one >= GOAL,
        'points': n,
        'points_per_s_in_process_no_engine': round(inline, 2),
        'work_per_point_ms': round(1e3 / inline, 2),
        'overhead_per_point_ms_1_worker': round(1e3 * (1.0 / one - 1.0 / inline), 2),
    }}


if __name__ == '__main__':
    import json
    print(json.dumps(run(), indent=1))
