"""Voluntary drive in the engine: activation per muscle, each family's steady force, FES + will."""

import math

import numpy as np
import pytest

from fes_sim.muscle.emg.activation import activation, ActivationParams
from fes_sim.scenario import from_mapping
from fes_sim.sim import engine

DT = 1e-3


def run(tmp_path, level=0.5, stimulation=(), duration=2.5, emg_from=0.0, **voluntary):
    """Run isometric: envelope `level` from `emg_from` s on both quadriceps, none on hamstrings."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    t = np.arange(0.0, 3.0, 0.01)
    e = np.where(t >= emg_from - 1e-12, level, 0.0)
    (tmp_path / 'emg.csv').write_text(
        'time,right_quadriceps,left_quadriceps\n'
        + ''.join(f'{a:.2f},{float(b)!r},{float(b)!r}\n' for a, b in zip(t, e)))
    block = {'file': 'emg.csv', 'signal': 'envelope', **voluntary}
    sc = from_mapping({
        'name': 'v', 'duration': duration, 'step': DT,
        'body': {'posture': 'standing', 'free_joints': []},
        'muscles': {'right_quadriceps': {'type': 'quadriceps', 'voluntary': block},
                    'right_hamstrings': {'type': 'hamstrings'},
                    'left_quadriceps': {'type': 'quadriceps', 'model': 'ding2003',
                                        'voluntary': block}},
        'stimulation': list(stimulation)}, tmp_path)
    return sc, engine.run(sc)


def test_activation_is_the_recursion_of_the_excitation_and_zero_without_a_drive(tmp_path):
    sc, r = run(tmp_path, level=0.4, emg_from=0.3, duration=1.0)
    drive = sc.voluntary[0]
    e = drive.excitation_at(np.arange(sc.n_steps) * DT)
    _, a = activation(e, DT, drive.activation)
    # Row k + 1 holds the activation applied over step k (t_k to t_k+1).
    np.testing.assert_array_equal(r.signal('right_quadriceps', 'activation')[1:], a)
    assert r.signal('right_quadriceps', 'activation')[0] == 0.0
    assert np.all(r.signal('right_hamstrings', 'activation') == 0.0)
    # Nothing before the EMG onset plus the electromechanical delay (0.04 s).
    act = r.signal('right_quadriceps', 'activation')
    onset = int(round((0.3 + drive.activation.emd_s) / DT))
    assert np.all(act[:onset + 1] == 0.0) and act[onset + 1] > 0.0
    force = r.signal('right_quadriceps', 'force')
    assert np.all(force[:onset + 1] == 0.0) and force[-1] > 10.0


def test_demar_settles_at_the_tetanic_force_of_recruitment_a(tmp_path):
    sc, r = run(tmp_path, level=0.5)
    p = sc.muscle_params[0]
    a = r.signal('right_quadriceps', 'activation')[-1]
    assert a == pytest.approx(math.expm1(-1.5 * 0.5) / math.expm1(-1.5), rel=1e-12)
    f_c = r.signal('right_quadriceps', 'f_c')[-1]
    eps_c = r.signal('right_quadriceps', 'eps_c')[-1]
    eps = r.signal('right_quadriceps', 'eps')[-1]
    # Isometric steady state: F_c = a F_m exp(-(eps_c/0.4)^2), and the series spring holds it.
    assert f_c == pytest.approx(a * p.f_m * math.exp(-(eps_c / p.fl_width) ** 2), rel=1e-6)
    assert f_c == pytest.approx(p.k_s * (p.l0 * eps - p.l_c0 * eps_c), rel=1e-9)


def test_ding_settles_at_a_times_its_tetanic_force(tmp_path):
    sc, r = run(tmp_path, level=0.5)
    p = sc.muscle_params[2]
    a = r.signal('left_quadriceps', 'activation')[-1]
    expected = p.a_rest * a * (p.tau1_rest + p.tau2 * a)
    assert r.signal('left_quadriceps', 'force')[-1] == pytest.approx(expected, rel=1e-9)


def train(channel, intensity, start=0.0, duration=2.5):
    return {'type': 'train', 'channels': [channel], 'start': start, 'duration': duration,
            'pulse_width': 5e-4, 'intensity': intensity, 'frequency': 50.0}


def last_second_mean(r, muscle):
    return float(np.mean(r.signal(muscle, 'force')[-1000:]))


def test_will_adds_to_partial_stimulation_and_saturates_with_full_recruitment(tmp_path):
    stim_only = run(tmp_path / 'a', level=0.0, stimulation=[train('right_quadriceps', 0.04)])[1]
    will_only = run(tmp_path / 'b', level=0.5)[1]
    both = run(tmp_path / 'c', level=0.5, stimulation=[train('right_quadriceps', 0.04)])[1]
    assert 0.0 < stim_only.signal('right_quadriceps', 'alpha')[-1] < 0.9
    m = 'right_quadriceps'
    assert last_second_mean(both, m) > max(last_second_mean(stim_only, m),
                                           last_second_mean(will_only, m))
    # Full recruitment by FES leaves will nothing to add (a (1 - alpha) = 0).
    full = run(tmp_path / 'd', level=0.0, stimulation=[train(m, 0.1)])[1]
    full_and_will = run(tmp_path / 'e', level=0.7, stimulation=[train(m, 0.1)])[1]
    assert full.signal(m, 'alpha')[-1] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(full_and_will.signal(m, 'force'), full.signal(m, 'force'),
                               rtol=1e-9, atol=1e-9)


def test_ding_activation_saturates_at_one_with_or_without_stimulation(tmp_path):
    sc, r = run(tmp_path, level=1.0, stimulation=[train('left_quadriceps', 0.1)],
                shape_a=0.0, gamma1=-0.5, gamma2=-0.5)
    p = sc.muscle_params[2]
    assert r.signal('left_quadriceps', 'activation')[-1] == pytest.approx(1.0, abs=1e-12)
    force = r.signal('left_quadriceps', 'force')
    # No pulse ripple (x + 1 (1 - x) = 1): only the rise, time constant tau1 + tau2 = 0.11 s.
    assert np.ptp(force[-500:]) < 1e-4
    assert force[-1] == pytest.approx(p.a_rest * (p.tau1_rest + p.tau2), rel=1e-9)


def test_a_voluntary_scenario_runs_step_by_step_and_refuses_the_fused_loop(tmp_path):
    sc, _ = run(tmp_path, duration=0.01)
    assert not engine.can_fuse(engine.Engine(sc))
    with pytest.raises(ValueError, match='voluntary drive'):
        engine.run(sc, fused=True)


def test_a_topic_drive_is_refused_by_the_engine(tmp_path):
    sc = from_mapping({
        'name': 'v', 'duration': 0.01, 'body': {'posture': 'standing', 'free_joints': []},
        'muscles': {'right_quadriceps': {
            'type': 'quadriceps', 'voluntary': {'topic': 'fes/emg', 'signal': 'envelope'}}}},
        tmp_path)
    with pytest.raises(ValueError, match=r'voluntary\.topic: EMG from a topic'):
        engine.run(sc)


def test_default_activation_parameters_are_the_documented_ones():
    p = ActivationParams()
    assert (p.emd_s, p.gamma1, p.gamma2, p.shape_a) == (0.04, -0.96, -0.96, -1.5)
