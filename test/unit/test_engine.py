"""The in-process engine on the shipped scenarios."""

from functools import lru_cache

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.body.passive import PassiveConfig
from fes_sim.files import config_dir
from fes_sim.sim import engine
from fes_sim.wire.fields import MUSCLE_SIGNALS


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


@pytest.mark.parametrize('dynamics', ['hinge', 'tree', 'python'])
def test_exchange_sides_on_the_joint_state_equal_the_engine_step(dynamics):
    """The exchange sides give the engine's numbers exactly, for each body dynamics.

    muscle_exchange_joints and body_exchange_joints are what the nodes call,
    with the 36-joint state in and out.
    """
    from dataclasses import replace
    s = shipped('swing_up')
    if dynamics == 'tree':
        s = replace(s, body=replace(s.body, hinge_fast_path=False))
    elif dynamics == 'python':
        s = replace(s, body=replace(s.body, compiled=False))
    compiled = dynamics != 'python'
    reference = engine.Engine(s)
    coupling = engine.couple(s)
    assert coupling.fused is compiled and reference.coupling.fused is compiled
    muscles = coupling.new_muscles()
    rows = np.arange(len(s.muscle_names))
    body = coupling.body
    q, v = body.initial_state()
    tau_free, tau_held = coupling.geometry.torques(muscles.force)
    joints = np.zeros((3, 36))
    body.joint_state_into(q, v, tau_free, tau_held, joints)
    signals = np.zeros((len(MUSCLE_SIGNALS), len(rows)))
    schedule = engine.Schedule(s.stimulation)
    for k in range(300):
        t0 = k * s.step_s
        due = schedule.due(t0)
        if due:
            engine.apply_settings(muscles, due)
        forces = muscles.force.copy()
        engine.muscle_exchange_joints(muscles, coupling, rows, t0, s.step_s, joints[:2].copy(),
                                      signals)
        engine.body_exchange_joints(coupling, q, v, forces, tau_free, tau_held, joints)
        reference.step()
        expected = np.zeros_like(signals)
        reference.muscles.signals_into(expected)
        np.testing.assert_array_equal(signals, expected)
        np.testing.assert_array_equal(q, reference.q)
        np.testing.assert_array_equal(v, reference.v)
        np.testing.assert_array_equal(joints[0], body.joint_positions(reference.q))
        np.testing.assert_array_equal(joints[1], body.joint_velocities(reference.v))
        np.testing.assert_array_equal(joints[2, body.free_joint_index], reference.tau_free)
        np.testing.assert_array_equal(joints[2, body.held_joint_index], reference.tau_held)
    # The knee has moved: the comparison covered stimulated, moving steps.
    assert abs(reference.q[-1] - body.initial_state()[0][-1]) > 1e-3
    assert reference.muscles.force.max() > 1.0


def test_body_exchange_on_the_joint_state_changes_nothing_when_it_fails():
    s = shipped('swing_up')
    coupling = engine.couple(s)
    q, v = coupling.body.initial_state()
    tau_free, tau_held = coupling.geometry.torques(np.zeros(len(s.muscle_names)))
    joints = np.full((3, 36), 7.0)
    before = [a.copy() for a in (q, v, tau_free, tau_held, joints)]
    forces = np.full(len(s.muscle_names), np.nan)
    with pytest.raises(ValueError, match='not finite'):
        engine.body_exchange_joints(coupling, q, v, forces, tau_free, tau_held, joints)
    for a, b in zip(before, (q, v, tau_free, tau_held, joints)):
        np.testing.assert_array_equal(a, b)


def test_polynomial_moment_arms_with_only_a_constant_term_give_the_constant_arm_run():
    """Polynomial moment arms run (step by step); c0 alone is the constant arm, to rounding."""
    import yaml
    data = scenario.read_yaml(config_dir() / 'swing_up.yaml')
    geometry = yaml.safe_load((config_dir() / 'muscles.yaml').read_text(encoding='utf-8'))
    for muscle in geometry['muscles'].values():
        for joint in muscle['joints'].values():
            joint['moment_arm_m'] = [joint['moment_arm_m'], 0.0]
    data['geometry'] = geometry
    polynomial = scenario.from_mapping(data, config_dir())
    assert not engine.can_fuse(engine.Engine(polynomial))
    got = engine.run(polynomial, duration_s=0.3)
    expected = engine.run(shipped('swing_up'), duration_s=0.3)
    np.testing.assert_allclose(got.position, expected.position, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got.effort, expected.effort, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got.muscle['force'], expected.muscle['force'], rtol=1e-9,
                               atol=1e-9)
    knee = expected.joint('right_knee')
    assert np.ptp(knee) > 1e-3 and expected.muscle['force'].max() > 1.0   # it moved


# The seed scenarios' numbers, bit for bit: sha256 (first 32 hex digits) of the
# engine's position, velocity, effort, force, f_c and eps_c arrays, as the
# engine gave them before the path geometry (lower_limb.yaml) was added.
SEED_NUMBERS = {'swing_up': '4ea4886d0b7efe32d1ece967bb1eef7d',
                'isometric': 'cb12a5f9e586b86d72060518122c678e',
                'pendulum': 'fcd87f616b8121a705bb8f56fcc220fa'}


@pytest.mark.parametrize('name', sorted(SEED_NUMBERS))
def test_the_seed_scenarios_give_todays_numbers_bit_for_bit(name):
    import hashlib
    r = result(name)
    digest = hashlib.sha256()
    for a in (r.position, r.velocity, r.effort, r.muscle['force'], r.muscle['f_c'],
              r.muscle['eps_c']):
        digest.update(np.ascontiguousarray(a).tobytes())
    assert digest.hexdigest()[:32] == SEED_NUMBERS[name]
