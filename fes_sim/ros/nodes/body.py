"""Body node: the Human 36 model, moved by the muscle forces on ``fes/muscle_states``.

Step k needs the muscle states stamped t_k of every muscle of the scenario
(from however many muscle nodes). Publishes ``sensor_msgs/JointState``
stamped t_k+1 on ``joint_states``: all 36 joints, held ones included;
position rad, velocity rad/s, effort = muscle torque (N m) applied over the
step that ends at the stamp. Also publishes the URDF on ``robot_description``
(transient local) and, for 3D viewers, the URDF joint transforms (parent link
-> child link, :mod:`fes_sim.body.kinematics`): those of the free joints (and
``world`` -> ``pelvis`` with a free flyer) on ``/tf`` every ``tf_rate``
simulated seconds, stamped t_k (with a vertical pelvis ``world`` -> ``pelvis``
too); those of the held joints, which never move,
once on ``/tf_static`` (transient local, stamped 0). A body with no free joint
and no free flyer (every joint held: an isometric experiment) has no ``/tf``.
A body on a floor publishes, stamped t_k, the floor's wrench on each foot as
``geometry_msgs/WrenchStamped`` on ``fes/contact/{right,left}_foot``: frame_id
``{side}_foot``, force (N) and torque (N m) in that frame's axes about its
origin (the ankle centre), as a force/torque sensor in the foot would report.

A ride (docs/cycling.md) steps the crank instead
(:class:`fes_sim.sim.lockstep.ride.RideBodyCore`): ``joint_states`` has the
36 joints then ``crank`` (position rad, unwrapped; velocity rad/s; effort:
the muscles' torque about the crank, N m), and every step, stamped t_k,
``fes/cycling`` (``fes_sim_msgs/Cycling``: cadence, the muscles' and the
load's crank torques, power, distance, each muscle's crank torque) and
``fes/pedal_imu`` (``sensor_msgs/Imu`` in frame ``right_pedal``: what an IMU
on the right pedal reads, :meth:`fes_sim.sim.lockstep.ride.RideFrames.pedal_imu`;
covariances 0, unknown); ``/tf`` also moves ``pelvis`` -> ``crank``, and
``/tf_static`` holds ``crank`` -> ``right_pedal``, ``left_pedal``.
"""

from typing import Any

from fes_sim_msgs.msg import Cycling, MuscleStates
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String

from fes_sim.body.contact import foot_link
from fes_sim.body.kinematics import tf_period_steps
from fes_sim.body.urdf import human36_urdf, JOINT_NAMES
from fes_sim.ros.fast_io import FastIO, MuscleStatesReader
from fes_sim.ros.node_parameters import BODY_PARAMETERS
from fes_sim.ros.params import declare_all
from fes_sim.ros.participant import Participant
from fes_sim.ros.process import exit_process, run_node
from fes_sim.ros.qos import LATCHED_QOS, LOCKSTEP_QOS
from fes_sim.ros.tf_output import TfOutput
from fes_sim.ros.topics import (JOINT_FIELDS, TOPIC_CONTACT_FEET, TOPIC_CYCLING,
                                TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES, TOPIC_PEDAL_IMU,
                                TOPIC_ROBOT_DESCRIPTION)
from fes_sim.sim.lockstep.cores import BodyCore
from fes_sim.sim.lockstep.ride import IMU_FRAME, RIDE_JOINT_NAMES, RideBodyCore
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.fields import CYCLING_MUSCLE_SIGNAL, CYCLING_SCALARS


class BodyNode(Participant):
    """The skeletal dynamics in the lockstep co-simulation."""

    def __init__(self, node_name: str = 'body', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = self.scenario
        p = declare_all(self, BODY_PARAMETERS)
        self.step_time = StepTime(scenario.step_s)
        # A ride: the crank's step, and the crank after the 36 joints (docs/cycling.md).
        self.ride = scenario.cycling is not None
        self.core = RideBodyCore(scenario) if self.ride else BodyCore(scenario)
        # The joint state goes out as preallocated CDR bytes (fes_sim.ros.fast_io):
        # position, velocity and effort, one row each, are a view spanning the arrays
        # of those bytes, written by each step's compiled call.
        self._out = FastIO(JointState, self.get_name(),
                           RIDE_JOINT_NAMES if self.ride else JOINT_NAMES, JOINT_FIELDS).layout()
        self.core.bind_joint_state(self._out.block(JOINT_FIELDS))
        # The step's compiled code for views of message bytes loads now, not in the run.
        self.core.warm_up(self._out.scratch_block(JOINT_FIELDS))
        self._muscle_reader = MuscleStatesReader()
        self._pub = self.create_counted_publisher(JointState, TOPIC_JOINT_STATES, LOCKSTEP_QOS)
        if p.publish_robot_description:
            self._urdf_pub = self.create_counted_publisher(String, TOPIC_ROBOT_DESCRIPTION,
                                                           LATCHED_QOS)
            self._urdf_pub.publish(String(data=human36_urdf(self.core.body.anthropometry)))
        self._tf_period = tf_period_steps(p.tf_rate, scenario.step_s)
        self._tf = TfOutput(self.core.body, self.create_counted_publisher,
                            self.core.frames if self.ride else None) \
            if self._tf_period else None
        if self._tf is not None and self._tf.moving:
            self._tf.warm_up(self.core.joint_state[0])
        else:
            self._tf_period = 0     # nothing moves: /tf_static holds every transform
        # The feet's contact wrenches, each foot its publisher and preallocated bytes.
        self._contact = [
            (self.create_counted_publisher(WrenchStamped, TOPIC_CONTACT_FEET[side], LOCKSTEP_QOS),
             FastIO.wrench(foot_link(side)))
            for side in ('right', 'left')] if self.core.body.has_floor else []
        if self.ride:
            # The ride's state as preallocated bytes: each muscle's crank torque is a view.
            self._cycling_pub = self.create_counted_publisher(Cycling, TOPIC_CYCLING,
                                                              LOCKSTEP_QOS)
            self._cycling = FastIO.cycling(self.get_name(), scenario.muscle_names)
            self._muscle_crank = self._cycling.view(CYCLING_MUSCLE_SIGNAL)
            self._imu_pub = self.create_counted_publisher(Imu, TOPIC_PEDAL_IMU, LOCKSTEP_QOS)
            self._imu = FastIO.imu(IMU_FRAME)
        self.create_subscription(MuscleStates, TOPIC_MUSCLE_STATES, self._on_muscle_states,
                                 LOCKSTEP_QOS, raw=True)
        self.get_logger().info(f'free joints {list(self.core.body.free_joint_names)}; '
                               f'{self.core.n_muscles} muscles')
        self.start()

    def publish_output(self) -> None:
        self.publish_stamped(self._pub, self._out)
        if self.ride:
            sec, nanosec = self.step_time.stamp(self.core.k)
            self._muscle_crank[:] = self.core.muscle_crank
            signals = self.core.ride_signals()
            self._cycling_pub.publish(self._cycling.pack(
                (sec, nanosec, *(signals[name] for name in CYCLING_SCALARS))))
            self._imu_pub.publish(self._imu.pack((sec, nanosec, *self.core.pedal_imu())))
        if self._contact:
            stamp = self.step_time.stamp(self.core.k)
            for (publisher, layout), wrench in zip(self._contact, self.core.contact_wrenches()):
                publisher.publish(layout.pack((*stamp, *wrench.tolist())))
        if self._tf_period and self.core.k % self._tf_period == 0:
            self._tf.publish(*self.step_time.stamp(self.core.k), self.core.joint_state[0],
                             self.core.q, float(self.core.joint_state[0, -1]) if self.ride
                             else 0.0)

    def _on_muscle_states(self, data: bytes) -> None:
        try:
            source, sec, nanosec, names, force = self._muscle_reader.read(data)
        except ValueError as err:
            self.fail(str(err))
            return
        k = self.step_time.step_of(sec, nanosec)
        if k is None:
            self.fail(f'muscle states from {source!r}: stamp is not on a step boundary')
            return
        try:
            self.core.put_muscle_states(source, k, names, force)
        except ValueError as err:
            self.fail(str(err))
            return
        self.inputs_changed()


# The node this module runs, for a run in one process (fes_sim.ros.single_process).
NODE_CLASS = BodyNode


def main(args: 'list[str] | None' = None) -> int:
    return run_node(BodyNode, 'body', args)


if __name__ == '__main__':
    exit_process(main())
