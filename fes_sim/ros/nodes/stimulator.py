"""Stimulator node: the scenario's stimulation protocol on ``fes/stimulation``.

It publishes one ``fes_sim_msgs/Stimulation`` stamped t_k with the settings
due at each step boundary t_k where some are, and one at the last step
the coordinator permits (empty arrays: no change), running ahead of the
other participants; the muscle nodes wait for it at every step.

In a ride (docs/cycling.md) step k's stimulation depends on the crank at
t_k: the node reads the ``crank`` joint of the body's ``joint_states``
stamped t_k (position rad, velocity rad/s) and publishes every muscle's
setting stamped t_k, the timed ones and the crank-angle windows
(:class:`fes_sim.sim.lockstep.ride.RideStimulatorCore`), at every step.
"""

from typing import Any

from fes_sim_msgs.msg import Stimulation
from sensor_msgs.msg import JointState

from fes_sim.ros.fast_io import FastIO, sender_of
from fes_sim.ros.node_parameters import STIMULATOR_PARAMETERS
from fes_sim.ros.params import declare_all
from fes_sim.ros.participant import Participant, PROGRESS_EVERY
from fes_sim.ros.process import exit_process, run_node
from fes_sim.ros.qos import LOCKSTEP_QOS
from fes_sim.ros.topics import JOINT_FIELDS, STIMULATION_FIELDS, TOPIC_JOINT_STATES, \
    TOPIC_STIMULATION
from fes_sim.sim.lockstep.cores import StimulatorCore
from fes_sim.sim.lockstep.ride import CRANK_COLUMN, RIDE_JOINT_NAMES, RideStimulatorCore
from fes_sim.sim.lockstep.step_time import StepTime


class StimulatorNode(Participant):
    """Publishes the protocol's settings, one message per exchange step."""

    def __init__(self, node_name: str = 'stimulator', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = self.scenario
        p = declare_all(self, STIMULATOR_PARAMETERS)
        self.enabled = p.enabled
        self.step_time = StepTime(scenario.step_s)
        self.ride = scenario.cycling is not None
        self.core = RideStimulatorCore(scenario) if self.ride else StimulatorCore(scenario)
        self._pub = self.create_counted_publisher(Stimulation, TOPIC_STIMULATION, LOCKSTEP_QOS)
        # The messages go out as CDR bytes (fes_sim.ros.fast_io), one layout per set of
        # channels (a protocol has few); the encoding is verified with every channel.
        self._io = FastIO(Stimulation, self.get_name(), scenario.muscle_names,
                          STIMULATION_FIELDS, 'channel')
        if not self.enabled:
            self.get_logger().info('disabled: publishing nothing')
            self.finished = True
            return
        if self.ride:
            self._body_node = p.body_node
            self._joints_in = FastIO(JointState, p.body_node, RIDE_JOINT_NAMES,
                                     JOINT_FIELDS).layout()
            self.create_subscription(JointState, TOPIC_JOINT_STATES, self._on_joint_state,
                                     LOCKSTEP_QOS, raw=True)
        self.start()

    def _on_joint_state(self, data: bytes) -> None:
        read = self._joints_in.read_stamped(data, JOINT_FIELDS[:2])
        if read is None:
            if sender_of(data) == self._body_node:
                self.fail(f'joint state from {self._body_node!r}: not the 36 joints of '
                          'fes_sim.body.urdf.JOINT_NAMES then the crank')
            return
        sec, nanosec, joints = read
        k = self.step_time.step_of(sec, nanosec)
        if k is None:
            self.fail(f'joint state stamp {sec}.{nanosec:09d} s is not on a step boundary')
            return
        if self.core.put_crank(k, float(joints[0, CRANK_COLUMN]),
                               float(joints[1, CRANK_COLUMN])):
            self.publish_output()     # the output of t_0, now that the crank of t_0 is in
        self.inputs_changed()

    def advance_core(self) -> None:
        if self.ride:
            self.core.advance()
            return
        # Straight to the next step that publishes (a change, a multiple of
        # PROGRESS_EVERY or the permit): the steps between publish nothing.
        k = self.core.k
        self.core.advance(until=min(self.permit, (k // PROGRESS_EVERY + 1) * PROGRESS_EVERY))

    def output_due(self) -> bool:
        # Also every PROGRESS_EVERY steps, the quantum of the default permits:
        # the same messages whether permits came one by one or several at once.
        k = self.core.k
        return self.ride or bool(self.core.output.channels) or k >= self.permit or \
            k % PROGRESS_EVERY == 0

    def publish_output(self) -> None:
        out = self.core.output
        if out is None:
            return     # a ride's, before the crank of t_0 is in
        layout = self._io.layout(out.channels)
        if out.channels:
            layout.block(STIMULATION_FIELDS)[:] = (out.pulse_width, out.intensity, out.frequency)
        self.publish_stamped(self._pub, layout)


# The node this module runs, for a run in one process (fes_sim.ros.single_process).
NODE_CLASS = StimulatorNode


def main(args: 'list[str] | None' = None) -> int:
    return run_node(StimulatorNode, 'stimulator', args)


if __name__ == '__main__':
    exit_process(main())
