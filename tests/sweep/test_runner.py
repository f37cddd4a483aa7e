"""Sweeps end to end: the same bytes from every engine, resume, failures, Ctrl-C, engine errors."""

import pytest

from gyrocompass_sim.sweep.engines import DaskEngine, LocalEngine
from gyrocompass_sim.sweep.evaluate import evaluate_chunk
from gyrocompass_sim.sweep.runner import run_sweep
from gyrocompass_sim.sweep.spec import load_sweep
from gyrocompass_sim.sweep.store import CSV_NAME, ENGINE_ERROR, read_rows

from .conftest import TURN_BASE

# 2 latitudes x 3 rates (0 is refused for a turn: a failing point) x 2 noise seeds, with the report.
SWEEP = """\
base: base.yaml
compute: {stability: true, report: true}
samples: 2
axes:
  - parameter: start.latitude_deg
    values: [30.0, 70.0]
  - parameter: maneuvers.turn_rates_dps[1]
    values: [0.0, 1.0, 3.0]
  - parameter: seed
    random: {distribution: integers, low: 0, high: 1000000, seed: 8}
"""
POINTS, FAILING = 12, 4


class SerialEngine:
    """Runs the chunks in this process; optionally fails one chunk, or is interrupted after some."""

    name = 'serial'
    workers = 1

    def __init__(self, fail_chunk=None, interrupt_after=None):
        self.fail_chunk = fail_chunk
        self.interrupt_after = interrupt_after
        self.stopped = None

    def start(self):
        pass

    def describe(self):
        return 'serial'

    def run(self, fn, chunks):
        for k, chunk in enumerate(chunks):
            if k == self.interrupt_after:
                raise KeyboardInterrupt
            yield chunk, (ConnectionError('worker lost') if k == self.fail_chunk else fn(chunk))

    def stop(self, cancel=False):
        if self.stopped is None:
            self.stopped = 'cancel' if cancel else 'done'


@pytest.fixture(scope='module')
def sweep_file(tmp_path_factory):
    d = tmp_path_factory.mktemp('sweep')
    (d / 'base.yaml').write_text(TURN_BASE)
    (d / 'sweep.yaml').write_text(SWEEP)
    return d / 'sweep.yaml'


@pytest.fixture(scope='module')
def reference(sweep_file, tmp_path_factory):
    """The table from the local pool with 2 workers, and its summary."""
    out = tmp_path_factory.mktemp('local2')
    summary = run_sweep(load_sweep(sweep_file), out, LocalEngine(2), size=2)
    return out, summary


def test_a_local_sweep_writes_one_row_per_point_and_goes_on_after_failures(reference):
    out, summary = reference
    assert (summary.points, summary.ran, summary.failed, summary.interrupted) == (POINTS, POINTS, FAILING, False)
    rows = read_rows(out / CSV_NAME, [])
    assert [int(r['point']) for r in rows] == list(range(POINTS))
    failed = [r for r in rows if r['status'] != 'ok']
    assert {r['maneuvers.turn_rates_dps[1]'] for r in failed} == {'0.0'}
    assert all(r['status'] == 'parameter maneuvers.turn_rates_dps[1] = 0.0: a turn needs a non-zero rate'
               and r['stability.verdict'] is None for r in failed)
    ok = [r for r in rows if r['status'] == 'ok']
    assert all(r['stability.verdict'] == 'stable' and r['report.result'] == 'pass' for r in ok)
    # Each point's seed differs within a grid point and repeats across them (common random numbers).
    assert len({r['seed'] for r in rows}) == 2


def test_one_worker_writes_the_same_bytes(reference, sweep_file, tmp_path):
    run_sweep(load_sweep(sweep_file), tmp_path, LocalEngine(1), size=5)
    assert (tmp_path / CSV_NAME).read_bytes() == (reference[0] / CSV_NAME).read_bytes()


def test_a_dask_cluster_writes_the_same_bytes(reference, sweep_file, tmp_path):
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, host='127.0.0.1',
                                  protocol='tcp://', dashboard_address=None) as cluster:
        engine = DaskEngine(cluster.scheduler_address)
        summary = run_sweep(load_sweep(sweep_file), tmp_path, engine, size=3)
    assert summary.ran == POINTS and engine.workers == 2
    assert (tmp_path / CSV_NAME).read_bytes() == (reference[0] / CSV_NAME).read_bytes()


def test_a_rerun_runs_only_what_is_missing(reference, sweep_file, tmp_path):
    sweep = load_sweep(sweep_file)
    run_sweep(sweep, tmp_path, SerialEngine())
    path = tmp_path / CSV_NAME
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(''.join(lines[:1] + lines[1::2]))  # every other row lost
    summary = run_sweep(sweep, tmp_path, SerialEngine())
    assert (summary.skipped, summary.ran) == (POINTS // 2, POINTS // 2)
    assert path.read_bytes() == (reference[0] / CSV_NAME).read_bytes()
    assert run_sweep(sweep, tmp_path, SerialEngine()).ran == 0
    # --retry-failed runs the failed points again, and they fail the same way.
    again = run_sweep(sweep, tmp_path, SerialEngine(), retry_failed=True)
    assert (again.ran, again.failed) == (FAILING, FAILING)
    assert path.read_bytes() == (reference[0] / CSV_NAME).read_bytes()


def test_ctrl_c_keeps_the_finished_chunks(sweep_file, tmp_path):
    engine = SerialEngine(interrupt_after=2)
    summary = run_sweep(load_sweep(sweep_file), tmp_path, engine, size=3)
    assert summary.interrupted and engine.stopped == 'cancel'
    assert (summary.ran, summary.remaining) == (6, POINTS - 6)
    assert [int(r['point']) for r in read_rows(tmp_path / CSV_NAME, [])] == list(range(6))
    assert run_sweep(load_sweep(sweep_file), tmp_path, SerialEngine()).ran == POINTS - 6


def test_a_chunk_the_engine_lost_is_recorded_and_run_again(reference, sweep_file, tmp_path):
    summary = run_sweep(load_sweep(sweep_file), tmp_path, SerialEngine(fail_chunk=1), size=4)
    rows = read_rows(tmp_path / CSV_NAME, [])
    lost = [r for r in rows if r['status'].startswith(ENGINE_ERROR)]
    assert len(lost) == 4 and lost[0]['status'] == ENGINE_ERROR + 'ConnectionError: worker lost'
    assert summary.table_failed == 4 + FAILING - sum(r['maneuvers.turn_rates_dps[1]'] == '0.0' for r in lost)
    assert run_sweep(load_sweep(sweep_file), tmp_path, SerialEngine()).ran == 4
    assert (tmp_path / CSV_NAME).read_bytes() == (reference[0] / CSV_NAME).read_bytes()


def test_chunks_evaluate_in_any_grouping_to_the_same_rows(sweep_file):
    from gyrocompass_sim.sweep.points import sweep_points
    from gyrocompass_sim.sweep.runner import make_chunks
    sweep = load_sweep(sweep_file)
    points = sweep_points(sweep)[:4]
    one = [r for c in make_chunks(sweep, points, 1) for r in evaluate_chunk(c)]
    assert one == evaluate_chunk(make_chunks(sweep, points, 4)[0])
