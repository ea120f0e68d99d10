"""What the controller node computes from joint states with a policy (fes_sim.ros.policy)."""

from types import SimpleNamespace

import numpy as np
import pytest

from fes_sim.gym.tasks import task_config
from fes_sim.ros.policy import make_controller, PolicyController
from fes_sim.scenario import load

SCENARIO = load('config/gym_knee_tracking.yaml')
NAMES = ['right_hip_flexion', 'right_knee']


class Recorder:
    """A policy that remembers its observations and answers with their count."""

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        self.seen.append(observation)
        return np.full(3, 1e-5 * len(self.seen))


def controller(stop_after_s: float = 0.0, **overrides) -> tuple[PolicyController, Recorder]:
    policy = Recorder()
    task = task_config('fes_sim/KneeTracking-v0', overrides)
    return PolicyController(SCENARIO, task, policy, stop_after_s, 'recorder'), policy


def test_one_action_per_control_period_on_the_task_observation():
    c, policy = controller()
    answers = [c.command(k * 1_000_000, NAMES, [1.5, 1.0 + k], [0.0, 0.5]) for k in range(41)]
    assert len(policy.seen) == 3                        # at 0, 20 and 40 ms
    assert answers[0] == answers[19] != answers[20] == answers[39] != answers[40]
    np.testing.assert_array_equal(policy.seen[1], [21.0, 0.5, c.spaces.task.target.at(0.02)])
    channels, pw, amp, freq = answers[20]
    assert list(channels) == ['right_vasti', 'right_rectus_femoris', 'right_hamstrings']
    assert pw == [2e-5] * 3 and amp == [0.08] * 3 and freq == [40.0] * 3


def test_a_stamp_back_in_time_starts_the_policy_over():
    c, policy = controller()
    c.command(0, NAMES, [0.0, 1.0], [0.0, 0.0])
    c.command(30_000_000, NAMES, [0.0, 1.0], [0.0, 0.0])
    assert c.is_repeat(30_000_000) and not c.is_repeat(31_000_000)
    assert c.command(0, NAMES, [0.0, 1.0], [0.0, 0.0])[1] == [1e-5 * 3] * 3
    assert policy.resets == 2                           # at construction, and going back


def test_no_command_from_stop_after_on():
    c, _ = controller(stop_after_s=0.05)
    assert c.command(49_000_000, NAMES, [0.0, 1.0], [0.0, 0.0]) is not None
    assert c.command(50_000_000, NAMES, [0.0, 1.0], [0.0, 0.0]) is None


def test_joint_states_without_the_free_joints_or_velocities_are_not_observed():
    c, _ = controller()
    assert c.observes(NAMES, [0.0, 1.0], [0.0, 0.0])
    assert not c.observes(['right_hip_flexion'], [0.0], [0.0])
    assert not c.observes(NAMES, [0.0, 1.0], [])


def test_a_failing_policy_names_the_time():
    c, policy = controller()
    c.policy = lambda obs: [np.nan] * 3
    with pytest.raises(ValueError, match=r'policy recorder failed at t = 0\.020 s: ValueError: '
                                         'action: not finite'):
        c.command(20_000_000, NAMES, [0.0, 1.0], [0.0, 0.0])


def test_a_task_observing_muscle_states_is_refused():
    with pytest.raises(ValueError, match='observes muscle states'):
        controller(observe_muscles=True)


def test_without_a_policy_the_node_runs_its_pid():
    p = SimpleNamespace(policy='', joint='right_knee', target=0.3,
                        flexor_channel='right_hamstrings', extensor_channel='right_vasti',
                        pulse_width_max=4.5e-4, intensity=0.08, frequency=40.0, kp=1e-3,
                        ki=0.0, kd=0.0, stop_after=0.0)
    pid = make_controller(SCENARIO, p)
    assert pid.observes(NAMES, [0.0, 0.5], []) and not pid.observes(['left_knee'], [0.5], [])
    assert pid.command(0, NAMES, [0.0, 0.5], [])[1] == (0.0, pytest.approx(2e-4))
    with pytest.raises(ValueError, match="channel 'right_quadriceps' is not a scenario muscle"):
        make_controller(SCENARIO, SimpleNamespace(**{**vars(p),
                                                     'extensor_channel': 'right_quadriceps'}))
