"""The controller node with a policy of a Gymnasium task, in lockstep.

By hand (no other node): a new action every control period, the same command
answered in between, a reset when time goes back, a failing policy held. And
against the co-simulation (``fes-sim run --controller``, every node in this
process): in lockstep the PID policy drives the knee through the same angles
as in the environment; free-running (the shipped scenario) its commands drive
the run.
"""
from pathlib import Path

from builtin_interfaces.msg import Time
import gymnasium
import numpy as np
import pytest
from sensor_msgs.msg import JointState

from fes_sim.gym import register_envs
from fes_sim.gym.policy import PidPolicy
from fes_sim.recording import Recording
from fes_sim.ros.nodes.controller import ControllerNode
from fes_sim.wire.messages import header_of_cdr
from process_helpers import in_process  # noqa: I100
from ros_helpers import node_on_private_context

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / 'config' / 'gym_knee_tracking.yaml'
PID = 'fes_sim.gym.policy:PidPolicy'
CHANNELS = ['right_vasti', 'right_rectus_femoris', 'right_hamstrings']


def joint_state(step_ms: int, knee: float, velocity: float = 0.0) -> JointState:
    msg = JointState(name=['right_hip_flexion', 'right_knee'], position=[1.57, knee],
                     velocity=[0.0, velocity])
    msg.header.stamp = Time(sec=0, nanosec=step_ms * 1_000_000)
    return msg


class NanPolicy:
    """A policy whose action is not finite (the node must hold, not crash)."""

    def __init__(self, spaces) -> None:
        self.n = len(spaces.task.channels)

    def __call__(self, observation):
        return np.full(self.n, np.nan)


def controller_with(policy: str):
    """Return the controller node on ``policy`` in lockstep, as a context manager."""
    return node_on_private_context(ControllerNode, 'controller', scenario=str(SCENARIO),
                                   lockstep=True, policy=policy)


@pytest.fixture
def controller():
    with controller_with(PID) as node:
        yield node


def answer(node: ControllerNode) -> tuple:
    msg = node._msg
    return list(msg.channel), list(msg.pulse_width), list(msg.intensity), list(msg.frequency)


def test_a_new_action_every_control_period_and_the_same_command_in_between(controller):
    controller._on_joint_state(joint_state(0, 1.4))
    first = answer(controller)
    assert first[0] == CHANNELS and first[1][2] > 0.0 and first[2] == [0.0, 0.0, 0.08]
    for step in range(1, 20):
        controller._on_joint_state(joint_state(step, 1.0 + 0.01 * step))
        assert answer(controller) == first and controller._msg.header.stamp.nanosec == \
            step * 1_000_000
    controller._on_joint_state(joint_state(20, 1.2))        # the next period: a new action
    assert answer(controller) != first and answer(controller)[1][2] > 0.0
    controller._on_joint_state(joint_state(20, 1.2))        # a start-up repeat
    assert controller.core.repeats == 1 and controller._pub.count == 22
    controller._on_joint_state(joint_state(0, 1.4))         # back in time: starts over
    assert answer(controller) == first


def test_a_joint_state_without_velocities_is_ignored(controller):
    controller._on_joint_state(JointState(name=['right_knee'], position=[1.0]))
    assert controller._pub.count == 0


def test_a_failing_policy_is_logged_once_and_the_setting_held():
    with controller_with(f'{__name__}:NanPolicy') as node:
        for step in (0, 20, 40):
            node._on_joint_state(joint_state(step, 1.0))
            assert answer(node) == ([], [], [], [])         # empty: no change
        assert node.core.failed and node._pub.count == 3


@pytest.mark.parametrize('policy, message', [('fes_sim.gym.policy', 'package.module:Factory'),
                                             ('fes_sim.gym.policy:Nothing', 'no callable')])
def test_a_bad_policy_parameter_is_refused_by_name(policy, message):
    with pytest.raises(ValueError, match=message):
        with controller_with(policy):
            pass


def run_with_policy(capfd, scenario: Path, out: Path, duration_s: float):
    """Run ``scenario`` with the controller node on the PID policy, in this process.

    Returns the recording's joint states and the senders of its stimulation.
    """
    code, err = in_process(capfd, 'run', scenario, '--controller', '--quiet', '--duration',
                           duration_s, '--output', out, '--set', f'controller.policy={PID}',
                           '--single-process')
    assert code == 0, err
    with Recording.open(out) as rec:
        assert rec.complete
        senders = {header_of_cdr(bytes(p))[2]
                   for p in rec.raw_messages('/fes/stimulation').payloads}
        return rec.joint_states(), senders


@pytest.mark.slow
def test_the_pid_policy_drives_the_lockstep_cosimulation_as_it_drives_the_env(tmp_path, capfd):
    lockstep = tmp_path / 'gym_knee_tracking_lockstep.yaml'
    text = SCENARIO.read_text()
    assert 'mode: free_running' in text
    lockstep.write_text(text.replace('mode: free_running', 'mode: lockstep'))
    joints, senders = run_with_policy(capfd, lockstep, tmp_path / 'run.mcap', 0.5)
    assert senders == {'controller'}
    knee = joints.position[:, list(joints.names).index('right_knee')]
    register_envs()
    env = gymnasium.make('fes_sim/KneeTracking-v0')
    policy = PidPolicy(env.unwrapped.spaces)
    obs, _ = env.reset(seed=0)
    angles = [obs[0]]
    for _ in range(25):
        obs, *_ = env.step(policy(obs))
        angles.append(obs[0])
    steps = [int(round(t / 0.001)) for t in joints.t]
    recorded = [knee[steps.index(20 * j)] for j in range(26)]
    assert recorded == angles                 # the same numbers, period by period
    assert abs(angles[-1] - angles[0]) > 0.02  # and the knee moved


@pytest.mark.slow
@pytest.mark.realtime
def test_the_pid_policy_drives_the_free_running_cosimulation(tmp_path, capfd):
    joints, senders = run_with_policy(capfd, SCENARIO, tmp_path / 'run.mcap', 1.0)
    assert senders == {'controller'}
    knee = joints.position[:, list(joints.names).index('right_knee')]
    # The target falls from 1.5 rad to 1.1 rad over the first second; unstimulated the
    # shank swings between 1.57 and 1.69 rad. Free-running, the commands land a step or
    # more after their joint state: the knee follows, later than in lockstep.
    assert knee.min() < 1.45 and joints.t[-1] == pytest.approx(1.0)
