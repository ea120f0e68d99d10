"""Sweep files: the cases a grid or a list gives, and the keys and metrics refused before a run."""

import copy

import pytest

from fes_sim import sweep
from fes_sim.files import config_dir
from fes_sim.scenario import read_yaml

SAMPLE = config_dir() / 'sweep_knee_extension.yaml'
KNEE = read_yaml(config_dir() / 'knee_extension.yaml')
METRICS = {'peak_torque': {'signal': 'torque', 'joint': 'right_knee', 'reduce': 'min'}}


def spec_of(**changes) -> sweep.SweepSpec:
    """Return a sweep over config/knee_extension.yaml with ``changes`` to its keys."""
    data = {'scenario': 'knee_extension.yaml',
            'grid': {'body.joint_angles_rad.right_knee': [0.0, 0.5]}, 'metrics': METRICS,
            **changes}
    return sweep.from_mapping({k: v for k, v in data.items() if v is not None}, config_dir())


def test_the_sample_sweep_is_a_full_factorial_with_the_last_key_fastest():
    spec = sweep.load(SAMPLE)
    assert spec.keys == ('body.joint_angles_rad.right_knee', 'muscles.right_vasti.params.f_m')
    assert len(spec.cases) == 8
    assert [tuple(c.values()) for c in spec.cases[:3]] == [(0.0, 3000.0), (0.0, 5000.0),
                                                           (0.5, 3000.0)]
    assert spec.columns == ['case', *spec.keys, 'peak_torque', 'peak_force', 'final_fatigue',
                            'seconds', 'error']
    assert spec.base.duration_s == 1.0


def test_a_case_scenario_has_its_values_set_and_leaves_the_base_alone():
    spec = sweep.load(SAMPLE)
    before = copy.deepcopy(dict(spec.base.scenario))
    data = spec.case_scenario(3)
    assert data['body']['joint_angles_rad']['right_knee'] == 0.5
    assert data['muscles']['right_vasti']['params'] == {'f_m': 5000.0}
    assert data['muscles']['right_vasti']['variant'] == 'new'
    assert data['duration'] == 1.0
    assert dict(spec.base.scenario) == before


def test_cases_list_keys_in_order_and_a_missing_key_keeps_the_scenario_value():
    spec = spec_of(grid=None, cases=[{'body.joint_angles_rad.right_knee': 0.2},
                                     {'muscles.right_vasti.params.f_m': 4000.0,
                                      'body.joint_angles_rad.right_knee': 0.3}])
    assert spec.keys == ('body.joint_angles_rad.right_knee', 'muscles.right_vasti.params.f_m')
    assert 'params' not in spec.case_scenario(0)['muscles']['right_vasti']
    assert spec.case_scenario(1)['muscles']['right_vasti']['params'] == {'f_m': 4000.0}


def test_a_list_element_is_named_by_its_index():
    spec = spec_of(grid={'stimulation.0.frequency': [20.0, 40.0]})
    assert spec.case_scenario(1)['stimulation'][0]['frequency'] == 40.0
    assert KNEE['stimulation'][0]['frequency'] == 50.0


@pytest.mark.parametrize('key, message', [
    ('body.joint_angle_rad.right_knee', "has no key 'joint_angle_rad' "
     "(did you mean 'joint_angles_rad'?)"),
    ('body.joint_angles_rad.right_kne', "(did you mean 'right_knee'?)"),
    ('muscles.right_vasi.params.f_m', "muscles has no key 'right_vasi' "
     "(did you mean 'right_vasti'?)"),
    ('muscles.right_vasti.parms.f_m', "(did you mean 'params'?)"),
    ('muscles.right_vasti.params.fm', "(did you mean 'f_m'?)"),
    ('duraton', "(did you mean 'duration'?)"),
    ('stimulation.0.frequncy', "(did you mean 'frequency'?)"),
    ('stimulation.2.frequency', 'stimulation is a list of 1; name an element by its index 0..0'),
    ('body.posture.seated', "body.posture is a value ('seated'), not a mapping"),
    ('body..posture', 'is not a dotted key'),
])
def test_a_misspelt_key_is_refused_naming_it_with_a_suggestion(key, message):
    with pytest.raises(ValueError) as err:
        spec_of(grid={key: [1.0]})
    assert str(err.value).startswith(f'sweep.grid: {key!r}') and message in str(err.value), \
        str(err.value)


def test_a_key_in_a_cases_entry_is_checked_like_a_grid_key():
    with pytest.raises(ValueError, match=r"sweep.cases: 'body.mass_gk'.*did you mean 'mass_kg'"):
        spec_of(grid=None, cases=[{'body.mass_kg': 70.0}, {'body.mass_gk': 80.0}])


def test_params_of_a_family_the_sweep_switches_to_are_admitted():
    spec = spec_of(grid=None, cases=[{'muscles.right_vasti.model': 'ding2003',
                                      'muscles.right_vasti.params.a_rest': 3000.0}])
    assert spec.cases[0]['muscles.right_vasti.params.a_rest'] == 3000.0


@pytest.mark.parametrize('changes, message', [
    ({'metric': METRICS}, "sweep: unknown key 'metric' (did you mean 'metrics'?)"),
    ({'metrics': None}, "sweep: missing key 'metrics'"),
    ({'cases': [{'duration': 1.0}]}, "give either 'grid'"),
    ({'grid': None}, "missing key 'grid' (a full factorial) or 'cases'"),
    ({'grid': {'duration': []}}, "sweep.grid: 'duration': must be a non-empty list"),
    ({'duration': -1.0}, 'sweep.duration: must be a positive number (s)'),
    ({'duration': 1.0, 'grid': {'duration': [1.0]}}, "'duration' is swept and also set"),
    ({'scenario': 'knee_extensoin.yaml'}, 'did you mean'),
    ({'scenario': {'name': 'x'}}, "sweep.scenario: scenario: missing key 'duration'"),
    ({'grid': {'body.joint_angles_rad.right_knee': 0.5}}, 'must be a non-empty list of values'),
])
def test_a_malformed_sweep_is_refused_naming_the_key(changes, message):
    with pytest.raises(ValueError) as err:
        spec_of(**changes)
    assert message in str(err.value), str(err.value)


@pytest.mark.parametrize('metric, message', [
    ({'signal': 'torque', 'joint': 'right_knee', 'reduce': 'peak'}, "reduce: 'peak' unknown"),
    ({'signal': 'torque', 'joint': 'right_kne', 'reduce': 'min'}, "did you mean 'right_knee'"),
    ({'signal': 'torque', 'muscle': 'right_vasti', 'reduce': 'min'}, 'give joint, not muscle'),
    ({'signal': 'force', 'joint': 'right_knee', 'reduce': 'max'}, 'give muscle, not joint'),
    ({'signal': 'force', 'muscle': 'right_vasi', 'reduce': 'max'}, "did you mean 'right_vasti'"),
    ({'signal': 'forse', 'muscle': 'right_vasti', 'reduce': 'max'}, "did you mean 'force'"),
    ({'signal': 'c_n', 'muscle': 'right_vasti', 'reduce': 'max'}, "has no signal 'c_n'"),
    ({'signal': 'force', 'muscle': 'right_vasti', 'reduse': 'max'}, "did you mean 'reduce'"),
])
def test_a_bad_metric_is_refused_naming_it(metric, message):
    with pytest.raises(ValueError) as err:
        spec_of(metrics={'m': metric})
    assert str(err.value).startswith('sweep.metrics.m') and message in str(err.value), \
        str(err.value)


def test_a_metric_cannot_take_the_name_of_a_column():
    with pytest.raises(ValueError, match="sweep.metrics: 'seconds' cannot name a column"):
        spec_of(metrics={'seconds': METRICS['peak_torque']})


def test_model_states_of_the_muscle_family_are_signals():
    spec = spec_of(metrics={'phi': {'signal': 'phi', 'muscle': 'right_vasti', 'reduce': 'max'},
                            'pw': {'signal': 'pulse_width', 'muscle': 'right_vasti',
                                   'reduce': 'max'}})
    assert [m.signal for m in spec.metrics] == ['phi', 'pulse_width']
