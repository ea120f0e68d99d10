"""The in-process engine on the shipped scenarios."""

from functools import lru_cache

import numpy as np
import pytest

from fes_sim import engine, scenario
from fes_sim.body.passive import PassiveConfig
from fes_sim.paths import config_dir


@lru_cache(maxsize=None)
def shipped(name: str) -> scenario.Scenario:
    return scenario.load(config_dir() / f'{name}.yaml')


@lru_cache(maxsize=None)
def result(name: str) -> engine.Result:
    return engine.run(shipped(name))


@pytest.mark.parametrize('name', ['swing_up', 'pendulum', 'isometric'])
def test_every_shipped_scenario_runs_and_stays_finite(name):
    r = result(name)
    assert r.t[-1] == pytest.approx(shipped(name).duration_s)
    assert r.position.shape == (shipped(name).n_steps + 1, 36)
    for signal in r.muscle.values():
        assert np.all(np.isfinite(signal))
    assert np.all(np.isfinite(r.position)) and np.all(np.isfinite(r.effort))


def test_swing_up_right_knee_flexes_and_extends_left_knee_held():
    r = result('swing_up')
    right = r.joint('right_knee')
    left = r.joint('left_knee')
    assert right.max() > 0.05          # hamstrings flex it (flexion positive)
    assert right.min() < -0.05         # quadriceps extend it (past straight: ligament region)
    # It goes back and forth repeatedly under the alternation, not once.
    crossings = np.count_nonzero(np.diff(np.sign(right[r.t > 0.2])) != 0)
    assert crossings >= 3
    assert np.ptp(left) == 0.0
    # The held left knee's muscles still pull, and their torque is reported.
    assert r.signal('left_quadriceps', 'force').max() > 50.0
    assert r.signal('left_hamstrings', 'force').max() > 50.0
    assert np.abs(r.torque('left_knee')).max() > 1.0


def test_held_knees_keep_their_angle_while_torque_is_reported():
    r = result('isometric')
    for knee in ('right_knee', 'left_knee'):
        assert np.abs(r.joint(knee) - r.joint(knee)[0]).max() <= 1e-9
        torque = r.torque(knee)
        assert torque.max() > 5.0 and torque.min() < -5.0   # hamstrings flex, quadriceps extend


def test_isometric_twitch_unfused_and_fused_tetanus():
    r = result('isometric')
    force = r.signal('right_quadriceps', 'f_c')
    t = r.t
    twitch = force[(t > 0.2) & (t < 0.7)].max()
    unfused = force[(t > 1.3) & (t < 1.8)]
    fused = force[(t > 2.8) & (t < 3.3)]
    assert 0.0 < twitch < unfused.max() < fused.max()
    assert (unfused.max() - unfused.min()) / unfused.max() > 0.3
    assert (fused.max() - fused.min()) / fused.max() < 0.1


def test_pendulum_swings_and_settles_hanging():
    r = result('pendulum')
    knee = r.joint('right_knee')
    assert knee[0] == 0.0                      # released from the horizontal
    assert knee.max() > 2.0                    # first swing well past vertical (pi/2)
    assert abs(knee[-1] - np.pi / 2) < 0.15    # settles near the hanging shank


def test_fused_loop_equals_step_by_step_path_exactly():
    s = shipped('swing_up')
    fast = engine.run(s, duration_s=0.4)
    slow = engine.run(s, duration_s=0.4, fused=False)
    for key in fast.muscle:
        np.testing.assert_array_equal(fast.muscle[key], slow.muscle[key])
    np.testing.assert_array_equal(fast.position, slow.position)
    np.testing.assert_array_equal(fast.velocity, slow.velocity)
    np.testing.assert_array_equal(fast.effort, slow.effort)


def test_engine_matches_pendulum_period_without_passive_moments():
    # The compound-pendulum check of the body, through the whole engine.
    s = shipped('pendulum')
    body = s.body.__class__(**{**s.body.__dict__, 'passive': PassiveConfig.off(),
                               'joint_angles_rad': {'right_knee': 1.4}})
    r = engine.run(scenario.Scenario(s.name, s.description, 6.0, s.step_s, body,
                                     s.muscle_names, s.muscle_params, s.geometry, (), s.data))
    knee = r.joint('right_knee')
    v = r.velocity[:, r.joint_names.index('right_knee')]
    turns = r.t[1:][np.diff(np.sign(v)) != 0]
    period = 2.0 * np.mean(np.diff(turns))
    expected = engine.Engine(shipped('pendulum')).body.pendulum_parameters('right_knee')
    amplitude = abs(1.4 - expected.equilibrium_rad)
    assert period == pytest.approx(expected.period_s(amplitude), rel=0.01)
    assert np.all(np.isfinite(knee))
