"""Example external controller: a PID on a joint angle that modulates pulse width, or a policy.

Subscribes ``joint_states``, publishes ``fes_sim_msgs/Stimulation`` on
``fes/stimulation`` with its node name as frame_id. What it computes
(:mod:`fes_sim.ros.policy`): the PID of its parameters
(:mod:`fes_sim.stimulation.pid`), or with ``policy:=package.module:Factory`` a
policy of the Gymnasium task ``task`` (docs/gym.md), a new action every control
period of the task and the same command answered in between.

- lockstep (``lockstep: true``; the scenario's ``external.mode: lockstep``
  with ``external.source`` = this node's name): one command per joint state,
  stamped with the joint state's stamp. This is the whole protocol a lockstep
  controller needs: answer every JointState stamped t_k (repeats included)
  with one Stimulation stamped t_k.
- free-running: a wall-clock timer at ``rate`` Hz sends the command computed
  from the latest joint state; the muscles hold it from their next step
  boundary and switch a channel off if it goes stale.

It exits (``exit_on_done``) when the coordinator ends the run: on its DONE
permit, or when ``fes/run_state`` says finished or failed (which a node that
missed the permit still gets: it is transient local).

``stop_after`` (s, simulated; 0 = never) stops sending commands once the
joint state passes that time, to see the stale-command timeout at work.
"""

from typing import Any, Optional

from fes_sim_msgs.msg import RunState, StepAck, StepPermit, Stimulation
from sensor_msgs.msg import JointState

from fes_sim.ros.node_parameters import CONTROLLER_PARAMETERS
from fes_sim.ros.params import declare_all
from fes_sim.ros.participant import CountingPublisher, done_ack
from fes_sim.ros.policy import make_controller
from fes_sim.ros.process import exit_process, run_node, RunNode
from fes_sim.ros.qos import CONTROL_QOS, LOCKSTEP_QOS, RUN_STATE_QOS
from fes_sim.ros.topics import (TOPIC_ACK, TOPIC_JOINT_STATES, TOPIC_PERMIT, TOPIC_RUN_STATE,
                                TOPIC_STIMULATION)
from fes_sim.scenario.external import ControlMode
from fes_sim.sim.lockstep.controller import ControllerCore, JointSample, Reply, ReplyKind
from fes_sim.sim.lockstep.coordinator import PermitCommand
from fes_sim.sim.lockstep.step_time import NS_PER_S


class ControllerNode(RunNode):
    """PID knee-angle controller, or a policy (module docstring).

    What to answer and when is its :class:`fes_sim.sim.lockstep.controller.ControllerCore`.
    """

    def __init__(self, node_name: str = 'controller', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = self.scenario
        p = declare_all(self, CONTROLLER_PARAMETERS, lockstep=(
            scenario.external.mode == ControlMode.LOCKSTEP
            and scenario.external.source == self.get_name()))
        self._exit_on_done = p.exit_on_done
        self.core = ControllerCore(make_controller(scenario, p), p.lockstep, scenario.step_s,
                                   self.get_logger().error)
        self._msg = Stimulation()
        self._msg.header.frame_id = self.get_name()
        # Free-running, the publisher comes once this node hears the run (_connect):
        # `fes-sim run --controller` waits for it, and so for both directions.
        self._pub: Optional[CountingPublisher] = None
        if p.lockstep:
            self._create_publisher()
        self._ack_pub = self.create_publisher(StepAck, TOPIC_ACK, CONTROL_QOS)
        self.create_subscription(JointState, TOPIC_JOINT_STATES, self._on_joint_state,
                                 LOCKSTEP_QOS)
        self._permit_sub = self.create_subscription(StepPermit, TOPIC_PERMIT, self._on_permit,
                                                    CONTROL_QOS)
        self.create_subscription(RunState, TOPIC_RUN_STATE, self._on_run_state, RUN_STATE_QOS)
        if not p.lockstep:
            self.create_timer(1.0 / p.rate, self._on_timer)
        self.get_logger().info(
            f'{self.core.controller.describe()}; '
            + ('lockstep' if p.lockstep else f'free-running at {p.rate:g} Hz'))

    def _create_publisher(self) -> None:
        self._pub = self.create_publisher(Stimulation, TOPIC_STIMULATION, LOCKSTEP_QOS,
                                          publisher_class=CountingPublisher)

    def _connect(self) -> None:
        """Free-running: publish once a joint state came in and the permits are matched.

        A controller discovered late in one direction only (seen under load:
        0.7 s) would otherwise be waited for by the muscles and still send
        nothing until its own subscriptions matched.
        """
        if self._pub is None and self.core.latest is not None and \
                self._permit_sub.get_publisher_count() > 0:
            self._create_publisher()

    def _on_joint_state(self, msg: JointState) -> None:
        stamp = msg.header.stamp
        reply = self.core.on_joint_state(JointSample(
            stamp.sec * NS_PER_S + stamp.nanosec, msg.name, msg.position, msg.velocity))
        if not self.core.lockstep:
            self._connect()
        elif reply is not None:
            self._publish(reply)

    def _on_timer(self) -> None:
        if self._pub is None:
            self._connect()
            return
        reply = self.core.on_timer()
        if reply is not None:
            self._publish(reply)

    def _publish(self, reply: Reply) -> None:
        msg = self._msg
        if reply.kind is ReplyKind.COMMAND:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(reply.stamp_ns, NS_PER_S)
            channels, pw, amp, freq = reply.command if reply.command is not None else \
                ([], [], [], [])
            msg.channel = list(channels)
            msg.pulse_width, msg.intensity, msg.frequency = pw, amp, freq
        self._pub.publish(msg)

    def _report(self, step: int, stamp: Any) -> None:
        """Report what this node published, for the recorder's check of its file."""
        counts = {self._pub.topic_name: self._pub.count - self.core.repeats} \
            if self._pub is not None else {}
        self._ack_pub.publish(done_ack(self.get_name(), self.core.epoch, step, stamp.sec,
                                       stamp.nanosec, counts))

    def _on_run_state(self, msg: RunState) -> None:
        if msg.state in (RunState.FINISHED, RunState.FAILED):
            stamp = msg.header.stamp
            step = self.core.on_run_over(stamp.sec * NS_PER_S + stamp.nanosec)
            if step is not None:
                self._report(step, stamp)
            if self._exit_on_done:
                self.finished = True

    def _on_permit(self, msg: StepPermit) -> None:
        try:
            command = PermitCommand(msg.command)
        except ValueError:
            return              # not a command of this protocol's version
        if self.core.on_permit(msg.epoch, command):
            self._report(msg.step, msg.header.stamp)
        if command is PermitCommand.DONE and self._exit_on_done:
            self.finished = True


# The node this module runs, for a run in one process (fes_sim.ros.single_process).
NODE_CLASS = ControllerNode


def main(args: 'list[str] | None' = None) -> int:
    return run_node(ControllerNode, 'controller', args)


if __name__ == '__main__':
    exit_process(main())
