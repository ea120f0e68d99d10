"""Identification from EMG: the activation parameters of a voluntary drive, with the force's."""

import copy

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.identify import identify, parse_signal
from fes_sim.identify.fit import _Coordinates, _delay_search
from fes_sim.identify.simulate import MuscleAlone, simulator
from fes_sim.muscle.emg.activation import (activation_sequence, ActivationParams,
                                           NeuralActivation)
from fes_sim.sim import engine

MUSCLE = 'right_quadriceps'
# The drive of the synthetic subject: none of them the defaults (emd_s 40 ms, gammas
# -0.96, shape_a -1.5), the gammas apart.
TRUE_ACTIVATION = {'emd_s': 0.055, 'gamma1': -0.93, 'gamma2': -0.97, 'shape_a': -1.0}
F_M_FACTOR = 1.1


def voluntary_quadriceps(activation=None, f_m=None) -> scenario.Scenario:
    """config/voluntary.yaml with its right quadriceps (DEMAR) alone, as given."""
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'voluntary.yaml'))
    entry = copy.deepcopy(data['muscles'][MUSCLE])
    entry['voluntary'].update(activation or {})
    if f_m is not None:
        entry['params'] = {'f_m': f_m}
    data['muscles'] = {MUSCLE: entry}
    return scenario.from_mapping(data, config_dir())


@pytest.mark.parametrize('params', [ActivationParams(), ActivationParams(emd_s=0.0),
                                    ActivationParams(0.0505, -0.93, -0.5, 0.0),
                                    ActivationParams(0.02, 0.3, -0.9, -2.9)])
def test_the_activation_sequence_is_the_recursion_bit_for_bit(params):
    e = np.random.default_rng(3).random(700)
    recursion = NeuralActivation([params], 1e-3)
    expected = [np.clip(recursion.step(e[k:k + 1]), 0.0, 1.0)[0] for k in range(e.size)]
    assert np.array_equal(activation_sequence(e, 1e-3, params), expected)
    with pytest.raises(ValueError, match='finite'):
        activation_sequence([0.1, np.nan], 1e-3, params)


@pytest.mark.parametrize('name', ['voluntary', 'hybrid'])
def test_the_muscle_alone_with_a_drive_gives_the_engines_force_exactly(name):
    """Both families, will alone and will with a stimulation train."""
    sc = scenario.load(config_dir() / f'{name}.yaml')
    reference = engine.run(sc, duration_s=1.5)
    other = ActivationParams(0.03, -0.9, -0.95, -0.5)
    changed = engine.run(voluntary_quadriceps(
        {'emd_s': 0.03, 'gamma1': -0.9, 'gamma2': -0.95, 'shape_a': -0.5}), duration_s=1.5)
    for m, muscle in enumerate(sc.muscle_names):
        sim = simulator(sc, muscle, parse_signal('force'), 1.5)
        assert isinstance(sim, MuscleAlone)
        assert np.array_equal(sim.trace(sc.muscle_params[m]), reference.signal(muscle, 'force'))
        if name == 'voluntary' and muscle == MUSCLE:
            # Other activation parameters: the engine run with them in the scenario.
            assert np.array_equal(sim.trace(sc.muscle_params[m], other),
                                  changed.signal(MUSCLE, 'force'))
            assert not np.array_equal(changed.signal(MUSCLE, 'force'),
                                      reference.signal(MUSCLE, 'force'))


def test_the_gamma_coordinates_go_there_and_back_without_a_fold():
    names = ('f_m', 'gamma1', 'gamma2')
    scale = np.array([500.0, 0.96, 0.96])
    lower = np.array([50.0, -0.999, -0.999]) / scale
    upper = np.array([5000.0, 0.0, 0.0]) / scale
    coords = _Coordinates(names, scale, lower, upper)
    x = np.array([1.1, -0.93, -0.97]) / np.array([1.0, 0.96, 0.96])
    z = coords.to_z(x)
    assert z[1] == pytest.approx(-1.9) and z[2] == pytest.approx(0.04 ** 2 / 0.01)
    np.testing.assert_allclose(coords.to_x(z), x, rtol=1e-12)
    # Equal gammas sit on q = 0, a bound, not a fold: the chain rule gives equal columns.
    equal = coords.to_z(np.array([1.0, -1.0, -1.0]))
    assert equal[2] == 0.0
    jac = coords.jac_x(np.array([[1.0, 2.0, 3.0]]), np.array([1.0, -1.0, -1.0]))
    assert jac[0, 1] == jac[0, 2]


def test_the_delay_search_finds_the_least_cost_step():
    for target in (0, 7, 55, 100):
        calls = []

        def cost(g, target=target):
            calls.append(g)
            return (g - target) ** 2 + 0.1 * abs(g - target)
        assert _delay_search(cost, 40, 0, 100) == target
        assert len(calls) < 40       # not every step of the range


@pytest.mark.slow
def test_emg_and_force_give_back_the_activation_and_force_parameters():
    """A synthetic subject: its force from the shipped EMG, 1 % noise; fitted from defaults."""
    sc = voluntary_quadriceps()
    f_m = F_M_FACTOR * sc.muscle_params[0].f_m
    truth = engine.run(voluntary_quadriceps(TRUE_ACTIVATION, f_m))
    force = truth.signal(MUSCLE, 'force')
    noisy = force + np.random.default_rng(0).normal(0.0, 0.01 * force.max(), force.size)
    names = ['f_m', 'emd_s', 'gamma1', 'gamma2', 'shape_a']
    fit = identify(sc, MUSCLE, truth.t, noisy, names)
    assert fit.converged, fit.message
    true = {'f_m': f_m, **TRUE_ACTIVATION}
    tolerance = {'f_m': 0.01 * f_m, 'emd_s': 0.003, 'gamma1': 0.03, 'gamma2': 0.01,
                 'shape_a': 0.05}
    for name in names:
        assert abs(fit.params[name] - true[name]) <= tolerance[name], (name, fit.params)
        # Standard errors from the Jacobian, finite, and covering the error (3 sigma, or a
        # step for the delay, which moves in whole steps).
        assert 0.0 < fit.stderr[name] < np.inf, name
        assert abs(fit.params[name] - true[name]) <= 3 * fit.stderr[name] + (
            0.0011 if name == 'emd_s' else 0.0), (name, fit.params[name], fit.stderr[name])
    assert fit.params['emd_s'] == pytest.approx(round(fit.params['emd_s'] / 1e-3) * 1e-3,
                                                abs=1e-15)
    assert fit.fitted_activation.gamma1 == fit.params['gamma1']
    assert fit.fitted_params.f_m == fit.params['f_m']
    assert fit.r2 > 0.99


def test_a_noise_free_delay_alone_comes_back_to_the_step():
    sc = voluntary_quadriceps()
    truth = engine.run(voluntary_quadriceps({'emd_s': 0.062}), duration_s=3.0)
    fit = identify(sc, MUSCLE, truth.t, truth.signal(MUSCLE, 'force'), ['emd_s'])
    assert fit.params['emd_s'] == pytest.approx(0.062, abs=1e-12)
    assert fit.rmse == 0.0 and 'electromechanical delay 62 steps' in fit.message


def test_activation_parameters_need_a_voluntary_drive_and_admissible_bounds():
    sc = scenario.load(config_dir() / 'identification.yaml')
    with pytest.raises(ValueError, match="'emd_s' is an activation parameter of a voluntary "
                                         'drive'):
        identify(sc, MUSCLE, [0.0, 0.1, 0.2], [0.0, 1.0, 2.0], ['emd_s'])
    will = voluntary_quadriceps()
    for bounds, message in ((('gamma1', (-1.5, 0.0)), 'gamma1 .voluntary activation. must '
                                                      'lie within -0.999:0.999'),
                            (('shape_a', (-2.0, 1.0)), 'shape_a .* within -2.999:0'),
                            (('emd_s', (0.0101, 0.0109)), 'holds no whole exchange step')):
        with pytest.raises(ValueError, match=message):
            identify(will, MUSCLE, [0.0, 0.1, 0.2, 0.3, 0.4], [0.0, 1.0, 2.0, 3.0, 4.0],
                     [bounds[0]], bounds=dict([bounds]), start={'emd_s': 0.0105}
                     if bounds[0] == 'emd_s' else None)
    with pytest.raises(ValueError, match='no parameter .gamma3.'):
        identify(will, MUSCLE, [0.0, 0.1, 0.2], [0.0, 1.0, 2.0], ['gamma3'])
