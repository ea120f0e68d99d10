"""Neural and muscle activation from EMG excitation: the recursion, its gain, delay and limits."""

import math

import numpy as np
import pytest

from fes_sim.muscle.emg.activation import (activation, activation_params, ActivationParams,
                                           muscle_activation, NeuralActivation)

DT = 1e-3


def direct(e, d, gamma1, gamma2):
    """Evaluate the recursion as printed, explicit indices (e, u = 0 before t = 0)."""
    beta1, beta2 = gamma1 + gamma2, gamma1 * gamma2
    alpha = 1.0 + beta1 + beta2
    u = np.zeros(len(e))
    for k in range(len(e)):
        delayed = e[k - d] if k - d >= 0 else 0.0
        u1 = u[k - 1] if k >= 1 else 0.0
        u2 = u[k - 2] if k >= 2 else 0.0
        u[k] = alpha * delayed - beta1 * u1 - beta2 * u2
    return u


def test_first_steps_match_hand_computed_numbers():
    # gamma1 = -0.5, gamma2 = -0.2: beta1 = -0.7, beta2 = 0.1, alpha = 0.4; a unit step.
    p = ActivationParams(emd_s=0.0, gamma1=-0.5, gamma2=-0.2, shape_a=0.0)
    u, a = activation(np.ones(3), DT, p)
    np.testing.assert_allclose(u, [0.4, 0.68, 0.836], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(a, u)            # A = 0: a = u


@pytest.mark.parametrize('gamma1, gamma2, emd_s', [(-0.96, -0.96, 0.04), (-0.5, 0.3, 0.0),
                                                   (0.6, -0.9, 0.0123)])
def test_recursion_equals_a_direct_evaluation_of_the_equations(gamma1, gamma2, emd_s):
    rng = np.random.default_rng(3)
    e = rng.uniform(0.0, 1.0, 500)
    p = ActivationParams(emd_s=emd_s, gamma1=gamma1, gamma2=gamma2, shape_a=-1.2)
    u, a = activation(e, DT, p)
    expected_u = direct(e, int(round(emd_s / DT)), gamma1, gamma2)
    np.testing.assert_allclose(u, expected_u, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(a, np.expm1(-1.2 * expected_u) / math.expm1(-1.2), rtol=1e-12)


def test_impulse_response_is_the_closed_form_of_the_two_roots():
    gamma1, gamma2 = -0.9, -0.7
    p = ActivationParams(emd_s=0.0, gamma1=gamma1, gamma2=gamma2, shape_a=0.0)
    e = np.zeros(60)
    e[0] = 1.0
    u, _ = activation(e, DT, p)
    p1, p2 = -gamma1, -gamma2
    n = np.arange(60)
    closed = p.alpha * (p1 ** (n + 1) - p2 ** (n + 1)) / (p1 - p2)
    np.testing.assert_allclose(u, closed, rtol=1e-11, atol=1e-15)


@pytest.mark.parametrize('level', [0.2, 0.7, 1.0])
def test_steady_state_gain_is_one(level):
    p = ActivationParams()
    u, a = activation(np.full(3000, level), DT, p)
    assert abs(u[-1] - level) < 1e-12
    assert abs(a[-1] - math.expm1(p.shape_a * level) / math.expm1(p.shape_a)) < 1e-12
    assert p.alpha - (1.0 + p.beta1 + p.beta2) == 0.0


@pytest.mark.parametrize('emd_s, steps', [(0.037, 37), (0.0374, 37), (0.0376, 38), (0.0, 0)])
def test_delay_is_emd_s_in_whole_steps(emd_s, steps):
    e = np.zeros(100)
    e[0] = 1.0
    u, a = activation(e, DT, ActivationParams(emd_s=emd_s))
    assert np.all(u[:steps] == 0.0) and np.all(a[:steps] == 0.0)
    assert u[steps] > 0.0


def test_delay_at_a_coarser_exchange_step():
    e = np.ones(50)
    u, _ = activation(e, 0.005, ActivationParams(emd_s=0.04))
    assert np.all(u[:8] == 0.0) and u[8] > 0.0


def test_shape_a_to_zero_tends_to_the_linear_activation():
    u = np.linspace(0.0, 1.0, 11)
    for shape in (-1e-3, -1e-6):
        a = np.array([muscle_activation(x, shape) for x in u])
        np.testing.assert_allclose(a, u, atol=abs(shape))
    for shape in (-2.9, -1.0, 0.0):
        assert muscle_activation(0.0, shape) == 0.0
        assert abs(muscle_activation(1.0, shape) - 1.0) < 1e-15
    # A < 0 lifts small activations above u (Lloyd & Besier 2003's curvature).
    assert muscle_activation(0.2, -2.0) > 0.2


def test_block_wise_steps_equal_the_whole_sequence():
    rng = np.random.default_rng(5)
    e = rng.uniform(0.0, 1.0, (200, 2))
    params = [ActivationParams(), ActivationParams(emd_s=0.011, gamma1=-0.8, gamma2=-0.6)]
    stepper = NeuralActivation(params, DT)
    got = np.array([stepper.step(row) for row in e])
    for m, p in enumerate(params):
        np.testing.assert_array_equal(got[:, m], activation(e[:, m], DT, p)[1])


@pytest.mark.parametrize('values, field', [
    ({'gamma1': 1.0}, 'gamma1'), ({'gamma2': -1.2}, 'gamma2'), ({'shape_a': -3.0}, 'shape_a'),
    ({'shape_a': 0.5}, 'shape_a'), ({'emd_s': -0.01}, 'emd_s'),
    ({'emd_s': float('nan')}, 'emd_s'), ({'gamma1': 'fast'}, 'gamma1'),
    ({'gama1': -0.5}, 'gama1')])
def test_bad_activation_parameters_are_refused_by_name(values, field):
    with pytest.raises(ValueError, match=f'voluntary.*{field}'):
        activation_params(values, 'voluntary')


def test_bad_excitation_is_refused():
    stepper = NeuralActivation([ActivationParams()], DT)
    with pytest.raises(ValueError, match='finite'):
        stepper.step([float('nan')])
    with pytest.raises(ValueError, match='2 excitations for 1 muscles'):
        stepper.step([0.1, 0.2])
