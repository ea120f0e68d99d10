"""Identification (fes_sim.identify): its model, its recovery, its words and its refusals.

The model it fits is the engine's; it recovers known parameters from noise-free
data, states what it cannot identify, and refuses bad input.
"""

import copy
import math

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.identify import check_request, identify, parse_signal
from fes_sim.identify import fit as fit_module
from fes_sim.identify.parameters import build_spec, parse_bounds, parse_starts
from fes_sim.identify.simulate import MuscleAlone, simulator, WholeScenario, with_values
from fes_sim.sim import engine

MUSCLE = 'right_quadriceps'


def protocol(model: str = 'demar', fatigue: bool = False, duration: float = 10.0,
             **muscle) -> scenario.Scenario:
    """config/identification.yaml with the muscle of family ``model``."""
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'identification.yaml'))
    entry = {'type': 'quadriceps', 'model': model, 'fatigue': fatigue, **muscle}
    if model == 'demar':
        entry.setdefault('variant', 'new')
    data['muscles'] = {MUSCLE: entry}
    data['duration'] = duration
    return scenario.from_mapping(data, config_dir())


def synthetic(sc: scenario.Scenario, values: dict, signal: str = 'force') -> tuple:
    """(t, y): the model's signal with ``values`` at every step of the scenario."""
    sim = simulator(sc, MUSCLE, parse_signal(signal), sc.duration_s)
    base = sc.muscle_params[sc.muscle_names.index(MUSCLE)]
    return sim.t, sim.trace(with_values(base, values))


def test_the_muscle_alone_gives_the_engines_force_exactly():
    sc = protocol()
    sim = simulator(sc, MUSCLE, parse_signal('force'), sc.duration_s)
    assert isinstance(sim, MuscleAlone)
    result = engine.run(sc)
    force = sim.trace(sc.muscle_params[0])
    assert force.max() > 100.0
    np.testing.assert_array_equal(force, result.signal(MUSCLE, 'force'))


def test_a_torque_is_the_engines_joint_torque():
    sc = protocol(duration=1.0)
    sim = simulator(sc, MUSCLE, parse_signal('torque:right_knee'), 1.0)
    assert isinstance(sim, WholeScenario)
    torque = sim.trace(sc.muscle_params[0])
    np.testing.assert_array_equal(torque, engine.run(sc).torque('right_knee'))
    assert torque.min() < -1.0          # the quadriceps extends the knee


# Noise-free recovery per family: true values off the defaults by 10-30 %, fitted from
# the defaults (the scenario's values), within 0.5 %.
RECOVERY_CASES = {
    'demar': ({}, {'f_m': 620.0, 'k_s': 1.3e4, 'u_p': 15.0, 'u_m': -5.5, 't_c': 4.5e-3}),
    'ding2003': ({}, {'a_rest': 2500.0, 'km_rest': 0.12, 'tau1_rest': 0.06, 'tau2': 0.07}),
    'ding2007': ({}, {'a_scale': 4000.0, 'pd0': 110e-6, 'pdt': 220e-6, 'tau1_rest': 0.05}),
    'hmed2018': ({}, {'a_rest': 3500.0, 'i_s': 0.055, 'b_s': 30.0, 'tau1_rest': 0.045}),
}


@pytest.mark.parametrize('model', sorted(RECOVERY_CASES))
def test_noise_free_data_give_back_the_true_parameters(model):
    muscle, true = RECOVERY_CASES[model]
    sc = protocol(model, **muscle)
    t, y = synthetic(sc, true)
    # Off the exchange-step grid: the model is interpolated onto the data times.
    t_data = np.linspace(0.0, sc.duration_s - 1e-3, 7001) + 3.3e-4
    y_data = np.interp(t_data, t, y)
    fit = identify(sc, MUSCLE, t_data, y_data, list(true))
    assert fit.converged, fit.message
    for name, value in true.items():
        assert fit.params[name] == pytest.approx(value, rel=5e-3), name
    assert fit.r2 > 0.999
    assert fit.n_samples == t_data.size
    assert len(fit.correlation) == len(true)


def test_fatigue_parameters_are_recovered_from_a_fatiguing_protocol():
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'fatigue.yaml'))
    data['duration'] = 30.0
    sc = scenario.from_mapping(data, config_dir())
    muscle = sc.muscle_names[0]
    base = sc.muscle_params[0]
    assert base.fatigue
    name = 'alpha_a' if base.family != 'demar' else 'alpha_phi'
    true = {name: 1.5 * getattr(base, name)}
    sim = simulator(sc, muscle, parse_signal('force'), sc.duration_s)
    y = sim.trace(with_values(base, true))
    fit = identify(sc, muscle, sim.t, y, [name])
    assert fit.params[name] == pytest.approx(true[name], rel=5e-3)


def test_noise_gives_standard_errors_that_cover_the_error():
    sc = protocol()
    true = {'f_m': 560.0, 'u_p': 16.0}
    t, y = synthetic(sc, true)
    rng = np.random.default_rng(1)
    noisy = y + rng.normal(0.0, 0.02 * y.max(), y.size)
    fit = identify(sc, MUSCLE, t, noisy, list(true))
    assert fit.converged
    for name, value in true.items():
        assert abs(fit.params[name] - value) < 4.0 * fit.stderr[name], name
        assert fit.stderr[name] > 0.0
    assert fit.rmse == pytest.approx(0.02 * y.max(), rel=0.05)


def test_a_parameter_the_data_cannot_see_is_named():
    # k_p scales the parallel spring, which carries no force at rest length (eps = 0).
    sc = protocol(duration=2.0)
    t, y = synthetic(sc, {'f_m': 520.0})
    fit = identify(sc, MUSCLE, t, y, ['f_m', 'k_p'], bounds={'k_p': (0.0, 50.0)},
                   start={'k_p': 10.0})
    words = ' '.join(fit.identifiability)
    assert 'k_p is not determined' in words
    assert fit.to_json()['stderr']['k_p'] is None


def test_strongly_correlated_parameters_are_said_to_be_inseparable():
    se = np.array([1.0, 1.0])
    corr = np.array([[1.0, 0.99], [0.99, 1.0]])
    words = fit_module.identifiability_words(['a', 'b'], np.array([10.0, 10.0]), se, corr, 2)
    assert any('a and b are not separated' in w for w in words)


def test_statistics_match_the_linear_least_squares_formulas():
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(50, 2))
    r = rng.normal(size=50)
    se, corr, rank = fit_module.statistics(jac, r, np.array([2.0, 1.0]))
    j = jac / np.array([2.0, 1.0])
    cov = (r @ r) / 48 * np.linalg.inv(j.T @ j)
    np.testing.assert_allclose(se, np.sqrt(np.diag(cov)), rtol=1e-12)
    assert corr[0, 1] == pytest.approx(cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1]))
    assert rank == 2


def test_a_fit_stopped_early_says_it_did_not_converge(monkeypatch):
    monkeypatch.setattr(fit_module, 'MAX_EVALUATIONS_PER_PARAMETER', 1)
    sc = protocol(duration=2.0)
    t, y = synthetic(sc, {'f_m': 700.0, 'u_p': 12.0})
    fit = identify(sc, MUSCLE, t, y, ['f_m', 'u_p'])
    assert not fit.converged
    assert fit.message.startswith('not converged')
    assert fit.to_json()['converged'] is False


def test_several_starts_keep_the_best():
    sc = protocol(duration=2.0)
    t, y = synthetic(sc, {'u_p': 14.0})
    fit = identify(sc, MUSCLE, t, y, ['u_p'], starts=3, seed=2)
    assert fit.starts == 3
    assert fit.params['u_p'] == pytest.approx(14.0, rel=1e-4)


@pytest.mark.parametrize('names, message', [
    (['f_mm'], "demar has no parameter 'f_mm' (did you mean 'f_m'?)"),
    (['a_rest'], "demar has no parameter 'a_rest'"),
    (['variant'], 'is a choice, not a fitted parameter'),
    (['l0'], 'is a limit of the simulation'),
    (['tau_fat'], 'acts only with fatigue'),
    (['f_m', 'f_m'], 'named twice'),
    ([''], 'give at least one parameter'),
])
def test_bad_parameter_names_are_refused(names, message):
    with pytest.raises(ValueError, match=message.replace('(', r'\(').replace(')', r'\)')
                       .replace('?', r'\?')):
        check_request(protocol(duration=1.0), MUSCLE, names)


def test_a_muscle_not_in_the_scenario_is_refused_with_a_suggestion():
    with pytest.raises(ValueError, match=r"--muscle 'right_quadricep': not a muscle of the "
                       r"scenario \(did you mean 'right_quadriceps'\?\)"):
        check_request(protocol(duration=1.0), 'right_quadricep', ['f_m'])


def test_bounds_and_starts_are_checked():
    p = protocol(duration=1.0).muscle_params[0]
    spec = build_spec(p, ['f_m', 'u_m'])
    assert spec.bounds == ((50.0, 5000.0), (p.u_m * 10.0, p.u_m / 10.0))
    with pytest.raises(ValueError, match='--bounds: u_m .* must be < 0'):
        build_spec(p, ['u_m'], bounds={'u_m': (-10.0, 1.0)})
    with pytest.raises(ValueError, match='--start: f_m = 9000 N lies outside'):
        build_spec(p, ['f_m'], start={'f_m': 9000.0}, bounds={'f_m': (100.0, 1000.0)})
    with pytest.raises(ValueError, match='--bounds: k_p starts at 0'):
        build_spec(p, ['k_p'])
    with pytest.raises(ValueError, match="--start: 'u_p' is not fitted"):
        build_spec(p, ['f_m'], start={'u_p': 10.0})
    assert parse_bounds(['f_m=100:900', 'u_p=1:50']) == {'f_m': (100.0, 900.0),
                                                         'u_p': (1.0, 50.0)}
    assert parse_starts(['f_m=400,u_p=12']) == {'f_m': 400.0, 'u_p': 12.0}
    with pytest.raises(ValueError, match="--bounds f_m='100': expected f_m=LO:HI"):
        parse_bounds(['f_m=100'])
    with pytest.raises(ValueError, match="--start: f_m='x' is not a number"):
        parse_starts(['f_m=x'])


@pytest.mark.parametrize('text, message', [
    ('forse', 'unknown signal'), ('torque', 'needs a joint'),
    ('angle:right_knea', "joint 'right_knea' unknown \\(did you mean 'right_knee'\\?\\)"),
    ('force:right_knee', 'force takes no joint')])
def test_bad_signals_are_refused(text, message):
    with pytest.raises(ValueError, match=message):
        parse_signal(text)


def test_an_angle_needs_a_free_joint():
    with pytest.raises(ValueError, match='right_knee is not a free joint'):
        simulator(protocol(duration=1.0), MUSCLE, parse_signal('angle:right_knee'), 1.0)


def test_data_are_checked():
    sc = protocol(duration=1.0)
    with pytest.raises(ValueError, match='3 times but 2 values'):
        identify(sc, MUSCLE, [0.0, 0.1, 0.2], [1.0, 2.0], ['f_m'])
    with pytest.raises(ValueError, match='times must not decrease'):
        identify(sc, MUSCLE, [0.0, 0.2, 0.1], [1.0, 2.0, 3.0], ['f_m'])
    with pytest.raises(ValueError, match='1 finite samples'):
        identify(sc, MUSCLE, [0.0, math.nan], [1.0, 2.0], ['f_m'])


def test_the_package_is_callable_as_the_fit():
    import fes_sim
    sc = protocol(duration=2.0)
    t, y = synthetic(sc, {'f_m': 450.0})
    fit = fes_sim.identify(sc, MUSCLE, t, y, ['f_m'])
    assert fit.params['f_m'] == pytest.approx(450.0, rel=1e-6)


def test_a_free_knee_angle_identifies_the_muscle_that_moves_it():
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'pendulum.yaml'))
    data['duration'] = 1.5
    data['stimulation'] = [{'type': 'train', 'channels': [MUSCLE], 'start': 0.2,
                            'duration': 0.5, 'pulse_width': 4e-4, 'intensity': 0.08,
                            'frequency': 40.0}]
    data['body']['joint_angles_rad'] = {'right_knee': 1.2}
    sc = scenario.from_mapping(data, config_dir())
    t, y = synthetic(sc, {'f_m': 600.0}, 'angle:right_knee')
    assert np.ptp(y) > 0.2            # the quadriceps swings the shank up
    fit = identify(sc, MUSCLE, t, y, ['f_m'], signal='angle:right_knee')
    assert fit.converged
    assert fit.params['f_m'] == pytest.approx(600.0, rel=1e-4)
    assert fit.unit == 'rad'
