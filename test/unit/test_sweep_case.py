"""One sweep case: equal to the engine on the case's scenario file, a failure is its row."""

import math

import numpy as np
import pytest
import yaml

from fes_sim import scenario, sweep
from fes_sim.cli.sweep import format_duration, progress_line
from fes_sim.files import config_dir
from fes_sim.sim import engine
from fes_sim.sweep.metrics import Metric, REDUCTIONS

SAMPLE = config_dir() / 'sweep_knee_extension.yaml'


@pytest.mark.parametrize('reduce, expected', [
    ('min', -2.0), ('max', 4.0), ('mean', 1.0), ('last', 1.0),
    ('rms', math.sqrt((1.0 + 4.0 + 16.0 + 1.0) / 4.0)), ('peak_to_peak', 6.0)])
def test_each_reduction_of_a_known_series(reduce, expected):
    series = np.array([1.0, -2.0, 4.0, 1.0])
    assert REDUCTIONS[reduce](series) == pytest.approx(expected, rel=1e-15)


def test_a_case_equals_the_engine_on_its_scenario_file_bit_for_bit(tmp_path):
    spec = sweep.load(SAMPLE)
    index = 5                                    # knee 1.0 rad, vasti f_m 5000 N
    path = tmp_path / 'case.yaml'
    path.write_text(yaml.safe_dump(spec.case_scenario(index)), encoding='utf-8')
    row = sweep.run_case(spec.base, index, spec.cases[index])
    result = engine.run(scenario.load(path))     # what `fes-sim simulate case.yaml` runs
    assert row['error'] == '' and row['case'] == index and row['seconds'] > 0.0
    assert row['peak_torque'] == float(np.min(result.torque('right_knee')))
    assert row['peak_force'] == float(np.max(result.signal('right_vasti', 'force')))
    assert row['final_fatigue'] == float(result.muscle['fatigue'][-1, 0])
    assert result.t[-1] == pytest.approx(1.0)
    assert row['peak_torque'] < -50.0            # the knee extends, tens of N m


@pytest.mark.parametrize('values, message', [
    ({'muscles.right_vasti.params.f_m': -1.0}, 'f_m'),
    ({'stimulation.0.intensity': 1.0}, 'intensity 1 A for right_vasti exceeds its limit'),
])
def test_a_refused_case_is_a_row_with_its_error_and_nan_metrics(values, message):
    spec = sweep.load(SAMPLE)
    row = sweep.run_case(spec.base, 0, values)
    assert message in row['error'], row['error']
    assert all(math.isnan(row[m.name]) for m in spec.metrics)


def test_a_model_state_metric_reads_the_family_state():
    spec = sweep.load(SAMPLE)
    phi = Metric('phi', 'phi', 'max', muscle='right_vasti')
    base = sweep.SweepBase(spec.base.scenario, spec.base.base_dir, (phi,), 0.3, 'phi')
    row = sweep.run_case(base, 0, {})
    result = engine.run(scenario.from_mapping({**spec.base.scenario, 'duration': 0.3},
                                              spec.base.base_dir))
    assert row['phi'] == float(np.max(result.model_state('right_vasti', 'phi')[0]))


def test_the_progress_line_gives_done_rate_and_time_left():
    assert progress_line(50, 200, 10.0) == (f'[{"#" * 7}{"." * 23}] 50/200 cases, '
                                            '5 cases/s, 30 s left')
    assert progress_line(150, 200, 10.0, started=100).endswith('5 cases/s, 10 s left')
    assert progress_line(0, 200, 0.0).endswith('0 cases/s, ? left')
    assert format_duration(185.0) == '3 min 05 s'
    assert format_duration(7800.0) == '2 h 10 min'


def test_tasks_last_about_the_target_and_every_thread_gets_several():
    from fes_sim.sweep.cluster import cases_per_task_for, MIN_TASKS_PER_THREAD, TASK_TARGET_S
    # 6 ms cases, plenty of them: a task of about TASK_TARGET_S.
    assert cases_per_task_for(0.006, 10_000, 2) == int(TASK_TARGET_S / 0.006)
    # Few cases: spread so that each of 2 threads gets MIN_TASKS_PER_THREAD tasks.
    assert cases_per_task_for(0.006, 200, 2) == 200 // (MIN_TASKS_PER_THREAD * 2)
    # Cases longer than the target, too few to spread, or no usable time: one per task.
    assert cases_per_task_for(2.0, 10_000, 2) == 1
    assert cases_per_task_for(0.006, 5, 2) == 1
    for bad in (0.0, -1.0, float('nan')):
        assert cases_per_task_for(bad, 10_000, 2) == 1
