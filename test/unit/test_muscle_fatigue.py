"""Fatigue of every family (Bickel 2004's protocol), mixed families, published states."""

import numpy as np
import pytest
import yaml

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.muscle import kernel, layout, MuscleSet
from fes_sim.muscle.calibration import bickel_decline, bickel_peaks
from fes_sim.muscle.models import FAMILY_NAMES, model_params, SIGNAL_MEANING
from fes_sim.sim import engine

# Bickel 2004: peak torque of the last of 180 trains 44 % (able-bodied) to
# 67 % (chronic SCI) below the first.
BICKEL_BAND = (0.44, 0.67)


@pytest.mark.parametrize('family, variant', [(f, None) for f in FAMILY_NAMES]
                         + [('demar', 'original')])
def test_bickel_decline_with_fatigue_is_in_the_published_band(family, variant):
    decline = bickel_decline(model_params(family, fatigue=True, variant=variant))
    assert BICKEL_BAND[0] <= decline <= BICKEL_BAND[1], decline


@pytest.mark.parametrize('family', FAMILY_NAMES)
def test_bickel_decline_without_fatigue_is_below_two_percent(family):
    peaks = bickel_peaks(model_params(family, fatigue=False))
    assert abs(1.0 - peaks[-1] / peaks[0]) < 0.02
    assert peaks[0] > 10.0


def test_fatigue_scenario_through_the_engine_equals_the_protocol_loop():
    s = scenario.load(config_dir() / 'fatigue.yaml')
    result = engine.run(s)
    force = result.signal('right_quadriceps', 'force')
    peaks = force[1:].reshape(180, 1000).max(axis=1)
    expected = bickel_peaks(s.muscle_params[0])
    np.testing.assert_allclose(peaks, expected, rtol=1e-12)
    fatigue = result.signal('right_quadriceps', 'fatigue')
    assert fatigue[0] == 1.0 and fatigue[-1] < 0.8
    a, unit = result.model_state('right_quadriceps', 'a')
    assert unit == 'N/s' and a[-1] < 0.5 * a[0]


@pytest.mark.parametrize('family', FAMILY_NAMES)
def test_without_fatigue_the_fatigue_states_stay_exactly_rested(family):
    p = model_params(family, fatigue=False)
    muscles = MuscleSet(['m'], [p])
    rested = muscles.state.copy()
    muscles.set_stimulation(['m'], [300e-6], [0.08], [40.0])
    for k in range(300):
        muscles.step(k * 1e-3, 1e-3, [0.0], [0.0])
        assert muscles.fatigue[0] == 1.0
    columns = [layout.PHI] if family == 'demar' else [layout.A, layout.KM, layout.TAU1]
    np.testing.assert_array_equal(muscles.state[0, columns], rested[0, columns])
    assert muscles.force[0] > 10.0


def test_ding_fatigue_output_is_the_tetanic_force_ratio():
    # A (tau1 + tau2) over its rested value: Ding 2003's coefficients raise tau1
    # before A has fallen much, so it first exceeds 1, then falls below.
    p = model_params('ding2003', fatigue=True)
    on = MuscleSet(['m'], [p])
    off = MuscleSet(['m'], [model_params('ding2003', fatigue=False)])
    for m in (on, off):
        m.set_stimulation(['m'], [300e-6], [0.08], [40.0])
    seen = []
    for k in range(60000):
        for m in (on, off):
            m.step(k * 1e-3, 1e-3, [0.0], [0.0])
        if k % 1000 == 999:
            seen.append(on.fatigue[0])
    a, tau1 = on.state[0, layout.A], on.state[0, layout.TAU1]
    rested = p.a_rest * (p.tau1_rest + p.tau2)
    assert on.fatigue[0] == pytest.approx(a * (tau1 + p.tau2) / rested)
    assert max(seen) > 1.0 > seen[-1]
    assert on.force[0] < 0.8 * off.force[0]


def mixed_set():
    names = ['demar', 'ding2003', 'ding2007', 'hmed2018']
    params = [model_params(n, fatigue=True) for n in names]
    return names, params


def test_mixed_families_in_one_set_equal_each_alone_bit_for_bit():
    names, params = mixed_set()
    together = MuscleSet(names, params)
    alone = [MuscleSet([n], [p]) for n, p in zip(names, params)]
    for m in [together] + alone:
        m.set_stimulation(m.names, [300e-6] * len(m), [0.08] * len(m), [33.0] * len(m))
    for k in range(500):
        together.step(k * 1e-3, 1e-3, np.zeros(4), np.zeros(4))
        for m in alone:
            m.step(k * 1e-3, 1e-3, [0.0], [0.0])
    for i, m in enumerate(alone):
        np.testing.assert_array_equal(together.state[i], m.state[0])
        np.testing.assert_array_equal(together.out[i], m.out[0])
    # Reset starts each family as it starts.
    together.reset()
    np.testing.assert_array_equal(together.state, MuscleSet(names, params).state)


def test_signals_fatigue_and_model_states_per_family():
    names, params = mixed_set()
    muscles = MuscleSet(names, params)
    muscles.set_stimulation(names, [300e-6] * 4, [0.08] * 4, [33.0] * 4)
    for k in range(200):
        muscles.step(k * 1e-3, 1e-3, np.zeros(4), np.zeros(4))
    dst = np.full((len(kernel.SIGNALS), 4), np.nan)
    muscles.signals_into(dst)
    signal = dict(zip(kernel.SIGNALS, dst))
    np.testing.assert_array_equal(signal['force'], muscles.force)
    # The Ding families: f_c is F (the total force), no command, no k_c or eps_c.
    for column in (1, 2, 3):
        assert signal['f_c'][column] == signal['force'][column] > 0.0
        assert signal['u'][column] == signal['k_c'][column] == signal['eps_c'][column] == 0.0
    assert signal['alpha'][1] == 0.0 and 0.0 < signal['alpha'][2] < 1.0
    assert 0.0 < signal['alpha'][3] < 1.0
    assert signal['k_c'][0] > 0.0 and signal['u'][0] != 0.0
    assert set(SIGNAL_MEANING) == set(FAMILY_NAMES)
    for meaning in SIGNAL_MEANING.values():
        assert set(meaning) == set(kernel.SIGNALS)
    fatigue = np.full(4, np.nan)
    muscles.fatigue_into(fatigue)
    np.testing.assert_array_equal(fatigue, muscles.fatigue)
    assert np.all((fatigue > 0.5) & (fatigue < 1.1))
    # Own states: labels and values in one flat order.
    labels = muscles.model_state_labels
    assert labels[:4] == (('demar', 'k_c', 'N/m'), ('demar', 'f_c', 'N'),
                          ('demar', 'eps_c', '1'), ('demar', 'phi', '1'))
    assert labels[4:10] == tuple(('ding2003', n, u) for n, u in (
        ('c_n', '1'), ('s', '1'), ('f', 'N'), ('a', 'N/s'), ('km', '1'), ('tau1', 's')))
    assert len(labels) == 4 + 3 * 6
    values = np.full(len(labels), np.nan)
    assert kernel.model_states_into(muscles.state, muscles.table, values) == len(labels)
    np.testing.assert_array_equal(values, muscles.model_states)
    assert values[labels.index(('ding2003', 'f', 'N'))] == muscles.force[1]
    assert values[labels.index(('demar', 'phi', '1'))] == muscles.fatigue[0]
    assert kernel.model_states('ding2007') == kernel.model_states(layout.Family.DING2003)
    with pytest.raises(ValueError, match='ding2004'):
        kernel.model_states('ding2004')


def test_mixed_family_scenario_runs_in_the_engine():
    data = yaml.safe_load((config_dir() / 'isometric.yaml').read_text())
    data['muscles'] = {
        'right_quadriceps': {'type': 'quadriceps', 'model': 'ding2003', 'fatigue': True},
        'right_hamstrings': {'type': 'hamstrings', 'model': 'ding2007', 'fatigue': True},
        'left_quadriceps': {'type': 'quadriceps', 'model': 'hmed2018', 'fatigue': True},
        'left_hamstrings': {'type': 'hamstrings', 'variant': 'original', 'fatigue': True}}
    data['duration'] = 2.0
    s = scenario.from_mapping(data, config_dir())
    fast = engine.run(s)
    slow = engine.run(s, fused=False)
    for key in fast.muscle:
        np.testing.assert_array_equal(fast.muscle[key], slow.muscle[key])
    np.testing.assert_array_equal(fast.model_states, slow.model_states)
    assert set(fast.muscle) == set(kernel.SIGNALS) | {'fatigue', 'activation'}
    assert fast.muscle['force'][:, :3].max() > 10.0
    assert len(fast.model_state_labels) == fast.model_states.shape[1] == 3 * 6 + 4
