"""The results table: its columns, its atomic Parquet file, and what --resume keeps."""

import math

import pandas as pd
import pytest

from fes_sim import sweep
from fes_sim.files import config_dir

SAMPLE = config_dir() / 'sweep_knee_extension.yaml'


def rows_of(spec, cases, error=''):
    return [{'case': i, 'peak_torque': -float(i), 'peak_force': 100.0 * i,
             'final_fatigue': 1.0, 'seconds': 0.01, 'error': error} for i in cases]


def test_the_table_has_one_row_per_case_in_order_with_the_swept_values():
    spec = sweep.load(SAMPLE)
    table = sweep.frame(spec, rows_of(spec, [3, 0, 1]))
    assert list(table.columns) == spec.columns
    assert table['case'].tolist() == [0, 1, 3]
    assert table['muscles.right_vasti.params.f_m'].tolist() == [3000.0, 5000.0, 5000.0]
    assert table['body.joint_angles_rad.right_knee'].tolist() == [0.0, 0.0, 0.5]
    assert str(table['peak_force'].dtype) == 'float64'


def test_the_file_is_replaced_whole_and_no_temporary_is_left(tmp_path):
    spec = sweep.load(SAMPLE)
    out = tmp_path / 'results.parquet'
    sweep.write(sweep.frame(spec, rows_of(spec, [0])), out)
    sweep.write(sweep.frame(spec, rows_of(spec, range(8))), out)
    assert len(pd.read_parquet(out)) == 8
    assert [p.name for p in tmp_path.iterdir()] == ['results.parquet']
    with pytest.raises(OSError, match='no such directory'):
        sweep.write(sweep.frame(spec, rows_of(spec, [0])), tmp_path / 'missing' / 'r.parquet')


def test_resume_keeps_the_rows_that_ran_or_failed_and_reruns_lost_ones(tmp_path):
    spec = sweep.load(SAMPLE)
    out = tmp_path / 'results.parquet'
    rows = rows_of(spec, [0, 1]) + rows_of(spec, [2], error='f_m: must be > 0') + \
        rows_of(spec, [3], error='sweep: the case was lost: KilledWorker')
    sweep.write(sweep.frame(spec, rows), out)
    kept = sweep.completed(spec, out)
    assert [r['case'] for r in kept] == [0, 1, 2]
    assert kept[1]['peak_force'] == 100.0 and kept[2]['error'] == 'f_m: must be > 0'
    assert sweep.completed(spec, tmp_path / 'none.parquet') == []


def test_resume_refuses_the_results_of_another_sweep(tmp_path):
    spec = sweep.load(SAMPLE)
    out = tmp_path / 'results.parquet'
    table = sweep.frame(spec, rows_of(spec, [0, 1]))
    sweep.write(table.drop(columns=['final_fatigue']), out)
    with pytest.raises(ValueError, match='is not a results table of this sweep: its columns'):
        sweep.completed(spec, out)
    table.loc[1, 'muscles.right_vasti.params.f_m'] = 4000.0
    sweep.write(table, out)
    with pytest.raises(ValueError, match='case 1 has muscles.right_vasti.params.f_m = 4000.0'):
        sweep.completed(spec, out)
    out.write_text('not parquet')
    with pytest.raises(ValueError, match='cannot read'):
        sweep.completed(spec, out)


def test_a_lost_case_row_has_nan_metrics():
    spec = sweep.load(SAMPLE)
    table = sweep.frame(spec, [{'case': 0, 'error': 'sweep: the case was lost'}])
    assert math.isnan(table.loc[0, 'peak_torque']) and math.isnan(table.loc[0, 'seconds'])
