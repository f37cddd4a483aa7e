"""The results table: exact floats, appends that survive a stop, resume by hash, compaction, Parquet."""

import builtins
import json
import math

import pytest

from gyrocompass_sim.sweep.store import (
    CSV_NAME, ENGINE_ERROR, MANIFEST_NAME, PARQUET_NAME, Column, ResultTable, StoreError, format_cell, parse_cell,
    read_rows)

COLUMNS = (Column('point', 'int'), Column('x', 'float'), Column('config_hash', 'str'), Column('status', 'str'),
           Column('m', 'float'), Column('verdict', 'str'))


def h(k: int) -> str:
    return f'{k:064x}'


def row(k, status='ok', m=None):
    return {'point': k, 'x': k / 10, 'config_hash': h(k), 'status': status, 'm': k * 0.1 if m is None else m,
            'verdict': 'stable'}


@pytest.mark.parametrize('value', [0.1 + 0.2, 1e-300, 5e-324, -2.5e17, 1 / 3, math.pi, math.inf, -math.inf, 0.0, -0.0])
def test_floats_read_back_to_the_same_double(value):
    text = format_cell(value, 'float')
    assert parse_cell(text, 'float') == value
    assert math.copysign(1.0, parse_cell(text, 'float')) == math.copysign(1.0, value)


def test_nan_and_missing_are_distinct_cells():
    assert format_cell(math.nan, 'float') == 'nan' and math.isnan(parse_cell('nan', 'float'))
    assert format_cell(None, 'float') == '' and parse_cell('', 'float') is None
    assert parse_cell(format_cell([0.0, 1.5], 'json'), 'json') == [0.0, 1.5]
    assert parse_cell(format_cell(True, 'bool'), 'bool') is True


def table(tmp_path, columns=COLUMNS, compute=None):
    return ResultTable(tmp_path / 'out', columns, {'compute': compute or {'stability': True}})


def test_rows_are_on_disk_as_soon_as_they_are_appended(tmp_path):
    t = table(tmp_path)
    assert t.open() == set()
    t.append([row(2), row(0)])
    # Not closed: what a killed sweep leaves behind is readable.
    assert [r['point'] for r in read_rows(tmp_path / 'out' / CSV_NAME, COLUMNS)] == [2, 0]
    t.finish()


def test_finish_sorts_by_point_and_keeps_the_last_row_of_a_hash(tmp_path):
    t = table(tmp_path)
    t.open()
    t.append([row(3), row(1, status=ENGINE_ERROR + 'KilledWorker: lost'), row(0)])
    t.append([row(1, m=7.0)])
    rows = t.finish()
    assert [r['point'] for r in rows] == [0, 1, 3]
    assert rows[1]['status'] == 'ok' and rows[1]['m'] == 7.0
    lines = (tmp_path / 'out' / CSV_NAME).read_text().splitlines()
    assert lines[0] == 'point,x,config_hash,status,m,verdict'
    assert lines[2] == f'1,0.1,{h(1)},ok,7.0,stable'


def test_a_rerun_skips_what_is_done_and_retries_engine_errors(tmp_path):
    t = table(tmp_path)
    t.open()
    t.append([row(0), row(1, status='route refused: too close to the pole'),
              row(2, status=ENGINE_ERROR + 'CommClosedError: lost')])
    t.finish()
    assert table(tmp_path).open() == {h(0), h(1)}
    again = table(tmp_path)
    assert again.open(retry_failed=True) == {h(0)}
    again.finish()


def test_a_torn_last_line_is_dropped_and_appending_goes_on(tmp_path):
    t = table(tmp_path)
    t.open()
    t.append([row(0), row(1)])
    t.finish()
    path = tmp_path / 'out' / CSV_NAME
    path.write_text(path.read_text() + f'2,0.2,{h(2)},o')  # a sweep killed in the middle of a write
    t = table(tmp_path)
    assert t.open() == {h(0), h(1)}
    t.append([row(2)])
    assert [r['point'] for r in t.finish()] == [0, 1, 2]


def test_a_dir_of_another_sweep_is_refused(tmp_path):
    table(tmp_path).open()
    other = (*COLUMNS, Column('report.settling_time_s', 'float'))
    with pytest.raises(StoreError, match='holds a sweep with other columns'):
        table(tmp_path, other).open()
    with pytest.raises(StoreError, match='other columns or compute options'):
        table(tmp_path, compute={'stability': True, 'heading': 'model'}).open()
    (tmp_path / 'bare').mkdir()
    (tmp_path / 'bare' / CSV_NAME).write_text('a,b\n')
    with pytest.raises(StoreError, match=f'{MANIFEST_NAME} does not'):
        ResultTable(tmp_path / 'bare', COLUMNS, {}).open()


def test_the_manifest_names_the_columns(tmp_path):
    t = table(tmp_path)
    t.open()
    t.finish()
    manifest = json.loads((tmp_path / 'out' / MANIFEST_NAME).read_text())
    assert manifest['columns'][1] == ['x', 'float'] and manifest['compute'] == {'stability': True}


def test_parquet_holds_the_same_typed_table(tmp_path):
    pq = pytest.importorskip('pyarrow.parquet')
    t = table(tmp_path)
    t.open()
    t.append([row(1), row(0, m=math.nan)])
    t.finish()
    data = pq.read_table(tmp_path / 'out' / PARQUET_NAME).to_pylist()
    assert [d['point'] for d in data] == [0, 1]
    assert math.isnan(data[0]['m']) and data[1]['m'] == 0.1 and data[1]['config_hash'] == h(1)


def test_without_pyarrow_there_is_only_the_csv(tmp_path, monkeypatch):
    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kwargs):
        if name.split('.')[0] == 'pyarrow':
            raise ImportError('no pyarrow here')
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, '__import__', no_pyarrow)
    t = table(tmp_path)
    t.open()
    t.append([row(0)])
    t.finish()
    assert (tmp_path / 'out' / CSV_NAME).exists() and not (tmp_path / 'out' / PARQUET_NAME).exists()
