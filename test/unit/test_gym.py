"""The Gymnasium environments: registration, check_env, determinism, vectorisation, reward."""

import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig

import gymnasium
from gymnasium.utils.env_checker import check_env
import numpy as np
import pytest

from fes_sim.gym import ENV_IDS, evaluate_policy, register_envs
from fes_sim.gym.env import FesEnv
from fes_sim.gym.policy import load_policy, PidPolicy
from fes_sim.gym.subject import FATIGUE_FIELDS, STRENGTH_FIELDS
from fes_sim.gym.tasks import Target, task_config, TASKS
from fes_sim.stimulation.guard import limits_of
from fes_sim.stimulation.pid import PidStimulation, PidStimulationConfig

REPO = Path(__file__).resolve().parents[2]
register_envs()


def actions(env: gymnasium.Env, n: int, seed: int = 7) -> list[np.ndarray]:
    space = env.action_space
    space.seed(seed)
    return [space.sample() for _ in range(n)]


def rollout(env: gymnasium.Env, seed: int, steps: list[np.ndarray]) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in steps:
        out.append(env.step(a)[0])
    return np.array(out)


@pytest.mark.parametrize('env_id', ENV_IDS)
def test_check_env_passes(env_id):
    check_env(gymnasium.make(env_id).unwrapped)


def test_check_env_passes_with_muscle_states_and_random_subjects():
    check_env(gymnasium.make(ENV_IDS[0], observe_muscles=True, randomise=True).unwrapped)


def test_the_ids_resolve_in_a_fresh_process_that_never_imports_fes_sim():
    code = ('import gymnasium\n'
            "env = gymnasium.make('fes_sim/KneeTracking-v0')\n"
            'obs, _ = env.reset(seed=0)\n'
            'print(env.spec.id, env.unwrapped.spaces.episode_periods, obs.shape)\n')
    done = subprocess.run([sys.executable, '-c', code], cwd='/', capture_output=True, text=True,
                          timeout=300, env={k: v for k, v in os.environ.items()
                                            if k != 'PYTHONPATH'})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ['fes_sim/KneeTracking-v0', '400', '(3,)']


def test_the_pth_file_imports_nothing_of_fes_sim_and_registers_with_gymnasium(tmp_path):
    # The repository's .pth in a site directory of its own, the installed one left out
    # (-S): at start it loads only the hook; Gymnasium's import registers the ids.
    shutil.copy(REPO / 'fes_sim-gymnasium.pth', tmp_path)
    code = ('import site, sys\n'
            f'sys.path.append({sysconfig.get_path("purelib")!r})\n'
            f'site.addsitedir({str(tmp_path)!r})\n'
            "print(sorted(m for m in sys.modules if m.startswith('fes_sim')))\n"
            'import gymnasium\n'
            "print(sorted(i for i in gymnasium.registry if i.startswith('fes_sim/')))\n"
            "print('fes_sim' in sys.modules)\n")
    done = subprocess.run([sys.executable, '-S', '-c', code], cwd='/', capture_output=True,
                          text=True, timeout=300, env={**os.environ, 'PYTHONPATH': str(REPO)})
    assert done.returncode == 0 and not done.stderr, done.stderr
    assert done.stdout.splitlines() == ["['fes_sim_gymnasium']", str(sorted(ENV_IDS)), 'False']


def test_the_same_seed_and_actions_give_identical_observations():
    env_a, env_b = FesEnv(observe_muscles=True), FesEnv(observe_muscles=True)
    steps = actions(env_a, 60)
    first = rollout(env_a, 3, steps)
    np.testing.assert_array_equal(first, rollout(env_b, 3, steps))
    rollout(env_a, 4, steps[::-1])                      # something else in between
    np.testing.assert_array_equal(first, rollout(env_a, 3, steps))
    assert np.ptp(first[:, 0]) > 0.1                    # the knee moved


def test_random_subjects_are_drawn_from_the_seed_within_the_ranges():
    env = FesEnv(randomise=True)
    base = FesEnv().subject
    env.reset(seed=11)
    drawn = env.subject
    env.reset(seed=12)
    other = env.subject
    env.reset(seed=11)
    assert env.subject == drawn and other != drawn
    ranges = env.task.subject
    for p, b in zip(drawn, base):
        strength = next(f for f in STRENGTH_FIELDS if hasattr(p, f))
        fatigue = next(f for f in FATIGUE_FIELDS if hasattr(p, f))
        low, high = ranges.force_scale
        assert low <= getattr(p, strength) / getattr(b, strength) <= high
        low, high = ranges.fatigue_scale
        assert low <= getattr(p, fatigue) / getattr(b, fatigue) <= high
    steps = actions(env, 30)
    assert not np.array_equal(rollout(env, 11, steps), rollout(env, 12, steps))
    np.testing.assert_array_equal(rollout(env, 11, steps), rollout(env, 11, steps))


def test_the_action_bounds_are_the_guard_limits_and_outside_values_are_clamped():
    env = FesEnv()
    scenario = env.spaces.scenario
    limits = limits_of(scenario.muscle_names, scenario.muscle_params)
    assert env.action_space.high.tolist() == [limits[c].pw_max_s for c in env.task.channels]
    assert env.action_space.low.tolist() == [0.0] * 3
    hold = FesEnv('fes_sim/KneeHold-v0')
    assert hold.action_space.high.tolist() == [limits[c].i_max_a for c in hold.task.channels]
    env.reset(seed=0)
    too_much = [1.0, -1.0, 2e-4]
    channels, pw, amp, freq = env.spaces.command(too_much)
    assert channels == env.task.channels
    assert pw == [limits['right_vasti'].pw_max_s, 0.0, 2e-4]
    assert amp == [0.08, 0.0, 0.08] and freq == [40.0, 0.0, 40.0]
    env.step(too_much)
    muscles = env._stepper.muscles
    assert muscles.pulse_width.tolist() == pw and muscles.frequency.tolist() == freq


@pytest.mark.parametrize('action, message', [([np.nan, 0.0, 0.0], 'action: not finite'),
                                             ([0.0, 0.0], r'action: must have shape \(3,\)')])
def test_a_bad_action_is_refused_by_name(action, message):
    env = FesEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


@pytest.mark.parametrize('overrides, message', [
    ({'control_period_s': 0.0125}, 'task.control_period_s'),
    ({'duration_s': 1.01}, 'task.duration_s'),
    ({'channels': ['right_vasti', 'left_vasti']}, 'task.channels'),
    ({'joint': 'right_hip_flexion'}, 'task.joint'),
    ({'action': 'frequency'}, 'task.action'),
    ({'intensity_a': 0.5}, 'task.intensity_a'),
    ({'subject': {'force_scale': (1.2, 0.8)}}, 'task.subject.force_scale'),
    ({'horizon': 3}, "task: unknown field 'horizon'"),
])
def test_a_bad_task_field_is_refused_by_name(overrides, message):
    with pytest.raises(ValueError, match=message):
        FesEnv(**overrides)


def test_the_reward_is_the_documented_formula():
    env = FesEnv(stimulation_cost=0.5, error_scale_rad=0.2)
    env.reset(seed=0)
    action = np.array([2.5e-4, 0.0, 1e-4])
    obs, reward, terminated, truncated, info = env.step(action)
    high = env.action_space.high
    error = obs[0] - env.task.target.at(0.02)
    expected = -((error / 0.2) ** 2 + 0.5 * float(np.sum((action / high) ** 2)))
    assert reward == pytest.approx(expected, rel=1e-12)
    assert info['error_rad'] == pytest.approx(error) and info['time_s'] == pytest.approx(0.02)
    assert obs[2] == pytest.approx(env.task.target.at(0.02)) and not terminated


@pytest.mark.parametrize('duration_s, steps', [(0.1, 5), (10.0, 500)])
def test_an_episode_is_truncated_at_the_task_duration(duration_s, steps):
    env = gymnasium.make(ENV_IDS[0], duration_s=duration_s)
    env.reset(seed=0)
    flags = [env.step(np.zeros(3))[3] for _ in range(steps)]
    assert flags == [False] * (steps - 1) + [True]


def test_the_target_is_a_raised_cosine():
    target = Target(mean_rad=1.0, amplitude_rad=0.5, period_s=4.0)
    assert target.at(0.0) == 1.5 and target.at(2.0) == pytest.approx(0.5)
    assert Target(0.3).at(17.0) == 0.3


def test_async_vector_envs_match_the_single_env():
    envs = gymnasium.make_vec(ENV_IDS[0], num_envs=2, vectorization_mode='async')
    try:
        obs, _ = envs.reset(seed=5)
        steps = [np.stack([a, a[::-1]]) for a in actions(gymnasium.make(ENV_IDS[0]), 10)]
        for a in steps:
            obs, reward, terminated, truncated, _ = envs.step(a)
    finally:
        envs.close()
    single = gymnasium.make(ENV_IDS[0])
    for i in range(2):
        expected = rollout(single, 5 + i, [a[i] for a in steps])[-1]
        np.testing.assert_array_equal(obs[i], expected)
    assert reward.shape == (2,) and not truncated.any()


def test_the_pid_tracks_the_target_far_better_than_no_stimulation():
    pid = evaluate_policy(ENV_IDS[0], 'fes_sim.gym.policy:PidPolicy', seed=0, episodes=1)
    idle = evaluate_policy(ENV_IDS[0], lambda obs: np.zeros(3), seed=0, episodes=1)
    assert pid.steps == 400 and len(pid.returns) == 1
    assert pid.rms_error_rad < 0.06 < 0.5 < idle.rms_error_rad
    assert pid.mean_return > 0.05 * idle.mean_return
    again = evaluate_policy(ENV_IDS[0], 'fes_sim.gym.policy:PidPolicy', seed=0, episodes=1)
    assert again == pid


def test_pid_policy_gains_as_scalars_and_its_channels_by_name():
    env = FesEnv()
    gains = {'kp': 1e-3, 'ki': 0.0, 'kd': 0.0}
    policy = load_policy('fes_sim.gym.policy:PidPolicy', env.spaces, gains)
    obs, _ = env.reset(seed=0)                  # 1.571 rad, target 1.5: extend
    action = policy(obs)
    assert action[2] == 0.0 and action[0] == action[1] == pytest.approx(1e-3 * (obs[0] - 1.5))
    with pytest.raises(ValueError, match="PID flexors: 'left_hamstrings' is not a channel"):
        PidPolicy(env.spaces, flexors=('left_hamstrings',))


@pytest.mark.parametrize('spec, message', [('fes_sim.gym.policy', 'package.module:Factory'),
                                           ('fes_sim.no_such:Policy', 'cannot import'),
                                           ('fes_sim.gym.policy:Nothing', 'no callable')])
def test_a_bad_policy_spec_is_refused_by_name(spec, message):
    with pytest.raises(ValueError, match=message):
        load_policy(spec, FesEnv().spaces)


def test_the_pid_takes_a_moving_target():
    pid = PidStimulation(PidStimulationConfig())
    pid.command(0.2, 0.0, target_rad=0.5)
    assert pid.output == pytest.approx(PidStimulationConfig().gains.kp * 0.3)


def test_task_overrides_keep_the_other_fields():
    task = task_config('fes_sim/KneeHold-v0', {'duration_s': 10.0})
    assert task.duration_s == 10.0 and task.action == 'intensity'
    assert math.isclose(task.target.mean_rad, TASKS['fes_sim/KneeHold-v0'].target.mean_rad)
