"""The example controller node driven by hand in lockstep (no other node, no DDS peer).

One answer per joint state, repeats of a step answered with the same message
(and not counted), a reset permit restarts the PID, stop_after sends empty
commands, and DONE reports the count once.
"""
from pathlib import Path
from types import SimpleNamespace

from builtin_interfaces.msg import Time
from fes_sim_msgs.msg import StepPermit
import pytest
from sensor_msgs.msg import JointState

from fes_sim.ros.nodes.controller import ControllerNode
from fes_sim.sim.lockstep.coordinator import PermitCommand
from ros_helpers import node_on_private_context

REPO = Path(__file__).resolve().parents[2]
EXTERNAL = REPO / 'config' / 'external_control.yaml'


def joint_state(step_ms: int, knee: float) -> JointState:
    msg = JointState(name=['right_hip', 'right_knee'], position=[0.0, knee])
    msg.header.stamp = Time(sec=0, nanosec=step_ms * 1_000_000)
    return msg


@pytest.fixture
def controller():
    with node_on_private_context(ControllerNode, 'controller', scenario=str(EXTERNAL),
                                 lockstep=True, stop_after=0.003) as node:
        yield node


def command(node: ControllerNode) -> tuple:
    msg = node._msg
    return (list(msg.channel), list(msg.pulse_width), msg.header.stamp.nanosec)


def test_one_answer_per_step_repeats_uncounted_and_a_reset_starts_over(controller):
    controller._on_joint_state(joint_state(0, 0.0))
    first = command(controller)
    assert first[0] == ['right_hamstrings', 'right_quadriceps'] and first[1][0] > 0.0
    controller._on_joint_state(joint_state(0, 0.0))          # a start-up repeat
    assert controller._pub.count == 2 and controller.core.repeats == 1
    controller._on_joint_state(joint_state(1, 0.01))
    assert command(controller)[2] == 1_000_000 and command(controller)[1] != first[1]
    controller._on_permit(SimpleNamespace(epoch=1, step=0, command=StepPermit.RESET,
                                          header=SimpleNamespace(stamp=Time())))
    controller._on_joint_state(joint_state(0, 0.0))
    assert command(controller) == first                      # the PID started over
    controller._on_joint_state(joint_state(3, 0.0))          # past stop_after: no change
    assert command(controller)[:2] == ([], []) and controller._pub.count == 5
    controller._on_permit(SimpleNamespace(epoch=1, step=3, command=StepPermit.DONE,
                                          header=SimpleNamespace(stamp=Time(nanosec=3_000_000))))
    assert controller.core.reported and controller.finished
    controller._on_joint_state(joint_state(4, 0.0))          # after the report: nothing
    assert controller._pub.count == 5


def test_a_joint_state_without_the_controlled_joint_is_ignored(controller):
    controller._on_joint_state(JointState(name=['left_knee'], position=[0.1]))
    controller._on_joint_state(JointState(name=['right_knee'], position=[]))
    assert controller._pub.count == 0


def test_the_pure_permit_commands_are_the_message_constants():
    assert {command.name: command.value for command in PermitCommand} == {
        name: getattr(StepPermit, name) for name in ('ADVANCE', 'RESET', 'DONE')}
