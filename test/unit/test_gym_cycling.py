"""The cycling task fes_sim/Cycling-v0: check_env, seeded determinism, the pattern's cadence."""

import math

import gymnasium
from gymnasium.utils.env_checker import check_env
import numpy as np
import pytest

from fes_sim.gym import evaluate_policy, register_envs
from fes_sim.gym.env import FesEnv
from fes_sim.gym.policy import CrankPatternPolicy
from fes_sim.gym.tasks import TASKS
from fes_sim.stimulation.guard import limits_of

ENV_ID = 'fes_sim/Cycling-v0'
register_envs()


def rollout(env, seed, actions, options=None):
    obs, info = env.reset(seed=seed, options=options)
    out, rewards = [obs], []
    for a in actions:
        obs, reward, _, _, info = env.step(a)
        out.append(obs)
        rewards.append(reward)
    return np.array(out), np.array(rewards)


def random_actions(env, n, seed=7):
    env.action_space.seed(seed)
    return [env.action_space.sample() for _ in range(n)]


def test_check_env_passes_with_muscle_states_and_random_subjects():
    check_env(gymnasium.make(ENV_ID, observe_muscles=True, randomise=True).unwrapped)


def test_the_layout_is_documented():
    env = gymnasium.make(ENV_ID)
    task = env.unwrapped.task
    assert env.unwrapped.spaces.observation_names == ('crank.cos', 'crank.sin', 'cadence',
                                                      'target_cadence')
    assert env.unwrapped.spaces.episode_periods == 1000 and task.control_period_s == 0.02
    scenario = env.unwrapped.spaces.scenario
    limits = limits_of(scenario.muscle_names, scenario.muscle_params)
    assert env.action_space.shape == (8,)
    assert env.action_space.high.tolist() == [limits[c].i_max_a for c in task.channels]
    obs, info = env.reset(seed=0, options={'target_cadence_rpm': 45.0})
    assert obs.tolist() == pytest.approx([1.0, 0.0, 50.0, 45.0])     # 0 deg, 50 rpm at start
    assert info['error_rpm'] == pytest.approx(5.0)


def test_two_envs_with_the_same_seed_give_identical_trajectories():
    env_a = FesEnv(ENV_ID, observe_muscles=True, randomise=True)
    env_b = FesEnv(ENV_ID, observe_muscles=True, randomise=True)
    steps = random_actions(env_a, 100)
    first, rewards = rollout(env_a, 3, steps)
    again, rewards_b = rollout(env_b, 3, steps)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(rewards, rewards_b)
    rollout(env_a, 4, steps[::-1])                       # something else in between
    np.testing.assert_array_equal(first, rollout(env_a, 3, steps)[0])
    assert not np.array_equal(first, rollout(env_a, 4, steps)[0])
    assert np.ptp(np.arctan2(first[:, 1], first[:, 0])) > 1.0    # the crank turned


def test_the_target_cadence_is_drawn_from_the_seed_in_the_documented_range():
    env = FesEnv(ENV_ID)
    low, high = TASKS[ENV_ID].target.low_rpm, TASKS[ENV_ID].target.high_rpm
    assert (low, high) == (40.0, 60.0)
    drawn = [env.reset(seed=s)[0][3] for s in range(20)]
    assert all(low <= c <= high for c in drawn) and len(set(drawn)) == 20
    assert env.reset(seed=5)[0][3] == drawn[5]


def test_the_default_pattern_holds_the_cadence_and_no_stimulation_does_not():
    env = FesEnv(ENV_ID)
    policy = CrankPatternPolicy(env.spaces)
    for scale, band in ((1.0, (47.0, 53.0)), (0.0, (0.0, 35.0))):
        obs, _ = env.reset(seed=0, options={'target_cadence_rpm': 50.0})
        cadence, done = [], False
        while not done:
            obs, reward, terminated, truncated, info = env.step(scale * policy(obs))
            cadence.append(obs[2])
            done = terminated or truncated
        last = np.array(cadence[-500:])                  # the last 10 s
        assert band[0] < last.mean() < band[1], (scale, last.mean())
        if scale:
            assert band[0] < last.min() and last.max() < band[1]
            assert info['time_s'] == pytest.approx(20.0) and len(cadence) == 1000


def test_the_pattern_policy_is_the_scenario_pattern_at_its_intensity():
    env = FesEnv(ENV_ID)
    pattern = env.spaces.scenario.crank_pattern
    policy = CrankPatternPolicy(env.spaces)
    theta, omega = 4.5, 50.0 * 2.0 * math.pi / 60.0
    obs = np.array([math.cos(theta), math.sin(theta), 50.0, 50.0])
    expected = [0.0437 * (pattern.factor(c, theta, omega) if c in pattern.channels else 0.0)
                for c in env.task.channels]
    assert policy(obs).tolist() == pytest.approx(expected, abs=1e-12)
    assert max(expected) == pytest.approx(0.0437)
    with pytest.raises(ValueError, match='needs a cycling task'):
        CrankPatternPolicy(FesEnv().spaces)


def test_the_reward_is_the_documented_formula():
    env = FesEnv(ENV_ID, stimulation_cost=0.5, cadence_error_scale_rpm=4.0)
    env.reset(seed=0, options={'target_cadence_rpm': 55.0})
    action = np.array([0.05, 0.0, 0.02, 0.0, 0.0, 0.01, 0.0, 0.1])
    obs, reward, terminated, truncated, info = env.step(action)
    error = obs[2] - 55.0
    expected = -((error / 4.0) ** 2 + 0.5 * float(np.sum((action / 0.1) ** 2)))
    assert reward == pytest.approx(expected, rel=1e-12)
    assert info['error_rpm'] == pytest.approx(error) and info['time_s'] == pytest.approx(0.02)
    assert info['target_cadence_rpm'] == 55.0 and not terminated and not truncated


def test_outside_actions_are_clamped_to_the_guard_limits():
    env = FesEnv(ENV_ID)
    env.reset(seed=0)
    too_much = [1.0, -1.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.5]
    env.step(too_much)
    muscles = env._stepper.muscles
    assert muscles.intensity.tolist() == [0.1, 0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.1]
    assert muscles.pulse_width.tolist() == [5e-4, 0.0, 5e-4, 0.0, 0.0, 0.0, 0.0, 5e-4]
    assert muscles.frequency.tolist() == [30.0, 0.0, 30.0, 0.0, 0.0, 0.0, 0.0, 30.0]
    again = FesEnv(ENV_ID)
    again.reset(seed=0)
    clamped = again.step(np.clip(too_much, 0.0, 0.1))[0]
    env.reset(seed=0)
    np.testing.assert_array_equal(env.step(too_much)[0], clamped)


@pytest.mark.parametrize('action, message', [([np.nan] + [0.0] * 7, 'action: not finite'),
                                             ([0.0] * 3, r'action: must have shape \(8,\)')])
def test_a_bad_action_is_refused_by_name(action, message):
    env = FesEnv(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


@pytest.mark.parametrize('overrides, message', [
    ({'target': {'low_rpm': 60.0, 'high_rpm': 40.0}}, 'task.target.low_rpm'),
    ({'target': {'low_rpm': -1.0, 'high_rpm': 40.0}}, 'task.target.low_rpm'),
    ({'target': {'mean_rad': 1.0}}, 'task.target'),
    ({'joint': 'right_knee'}, 'task.joint'),
    ({'cadence_error_scale_rpm': 0.0}, 'task.cadence_error_scale_rpm'),
    ({'channels': ['right_vasti', 'right_soleus']}, 'task.channels'),
    ({'control_period_s': 0.0125}, 'task.control_period_s'),
])
def test_a_bad_task_field_is_refused_by_name(overrides, message):
    with pytest.raises(ValueError, match=message):
        FesEnv(ENV_ID, **overrides)


@pytest.mark.parametrize('options, message', [({'target_cadence_rpm': math.nan},
                                               'target_cadence_rpm'),
                                              ({'cadence': 50.0}, "unknown key 'cadence'")])
def test_bad_reset_options_are_refused_by_name(options, message):
    with pytest.raises(ValueError, match=message):
        FesEnv(ENV_ID).reset(seed=0, options=options)


def test_evaluate_policy_refuses_the_cycling_task_by_name():
    with pytest.raises(ValueError, match='env_id: fes_sim/Cycling-v0 is a cycling task'):
        evaluate_policy(ENV_ID, lambda obs: np.zeros(8))
