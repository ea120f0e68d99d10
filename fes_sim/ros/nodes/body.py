"""Body node: the Human 36 model, moved by the muscle forces on ``fes/muscle_states``.

Step k needs the muscle states stamped t_k of every muscle of the scenario
(from however many muscle nodes). Publishes ``sensor_msgs/JointState``
stamped t_k+1 on ``joint_states``: all 36 joints, held ones included;
position rad, velocity rad/s, effort = muscle torque (N m) applied over the
step that ends at the stamp. Also publishes the URDF on ``robot_description``
(transient local) and, for 3D viewers, the URDF joint transforms (parent link
-> child link, :mod:`fes_sim.body.kinematics`): those of the free joints (and
``world`` -> ``pelvis`` with a free flyer) on ``/tf`` every ``tf_rate``
simulated seconds, stamped t_k; those of the held joints, which never move,
once on ``/tf_static`` (transient local, stamped 0). A body with no free joint
and no free flyer (every joint held: an isometric experiment) has no ``/tf``.
"""

from typing import Any, Optional

from fes_sim_msgs.msg import MuscleStates
from geometry_msgs.msg import TransformStamped
import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from fes_sim.body.kinematics import JointTransforms, tf_period_steps, WORLD_FRAME
from fes_sim.body.urdf import human36_urdf, JOINT_NAMES
from fes_sim.ros.common import (declare, declare_scenario, exit_process, fixed_layout,
                                JOINT_FIELDS, LATCHED_QOS, LOCKSTEP_QOS, MuscleStatesReader,
                                Participant, run_node, TF_QOS, TOPIC_JOINT_STATES,
                                TOPIC_MUSCLE_STATES, TOPIC_ROBOT_DESCRIPTION, TOPIC_TF,
                                TOPIC_TF_STATIC)
from fes_sim.sim.lockstep.cores import BodyCore
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.cdr import TransformsLayout


class BodyNode(Participant):
    """The skeletal dynamics in the lockstep co-simulation."""

    def __init__(self, node_name: str = 'body', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = declare_scenario(self)
        publish_urdf = declare(self, 'publish_robot_description', True,
                               'Publish the Human 36 URDF on robot_description.')
        tf_rate = declare(self, 'tf_rate', 50.0, 'Rate of /tf in simulated time (Hz): the '
                          'transforms of the free joints, stamped on the step grid (the '
                          'period is rounded to whole steps, at least one); 0 = no /tf and '
                          'no /tf_static.', minimum=0.0)
        self.step_time = StepTime(scenario.step_s)
        self.core = BodyCore(scenario)
        n = len(JOINT_NAMES)
        # The joint state goes out as preallocated CDR bytes (fes_sim.wire.cdr); the
        # typed message is the fallback should the layout check fail.
        self._msg: Optional[JointState] = None      # only without a fixed layout
        self._layout = fixed_layout(JointState, self.get_name(), JOINT_NAMES,
                                    [(field, n) for field in JOINT_FIELDS])
        # Position, velocity and effort, one row each, written by each step's
        # compiled call: a view spanning the arrays of the CDR bytes, or the core's
        # own array, copied into the typed message.
        if self._layout is not None:
            self.core.bind_joint_state(self._layout.block(JOINT_FIELDS))
            # The step's compiled code for views of message bytes loads now, not in the run.
            self.core.warm_up(self._layout.scratch_block(JOINT_FIELDS))
        else:
            self._msg = JointState()
            self._msg.header.frame_id = self.get_name()
            self._msg.name = list(JOINT_NAMES)
        self._muscle_reader = MuscleStatesReader()
        self._pub = self.create_publisher(JointState, TOPIC_JOINT_STATES, LOCKSTEP_QOS)
        if publish_urdf:
            self._urdf_pub = self.create_publisher(String, TOPIC_ROBOT_DESCRIPTION, LATCHED_QOS)
            self._urdf_pub.publish(String(data=human36_urdf(self.core.body.anthropometry)))
        self._tf_period = tf_period_steps(tf_rate, scenario.step_s)
        if self._tf_period and not self._start_tf():
            self._tf_period = 0     # nothing moves: /tf_static holds every transform
        self.create_subscription(MuscleStates, TOPIC_MUSCLE_STATES, self._on_muscle_states,
                                 LOCKSTEP_QOS, raw=True)
        self.get_logger().info(f'free joints {list(self.core.body.free_joint_names)}; '
                               f'{self.core.n_muscles} muscles')
        self.start()

    def _start_tf(self) -> bool:
        """Publish the held joints on /tf_static; prepare the /tf message of the free ones.

        Returns whether there is a /tf message (False: no free joint, no free flyer).
        """
        body = self.core.body
        self._tf = JointTransforms(body.anthropometry)
        self._tf_free = body.free_joint_index
        self._tf_base = body.config.free_flyer
        held = body.held_joint_index
        if len(held):
            static = TFMessage(transforms=self._transforms(held))
            for t, r in zip(static.transforms,
                            self._tf.rotations(body.held_positions_rad, held).tolist()):
                t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, \
                    t.transform.rotation.w = r
            self._tf_static_pub = self.create_publisher(TFMessage, TOPIC_TF_STATIC, LATCHED_QOS)
            self._tf_static_pub.publish(static)
        if not len(self._tf_free) and not self._tf_base:
            return False
        self._tf_msg = TFMessage(transforms=self._transforms(self._tf_free))
        if self._tf_base:
            base = TransformStamped()
            base.header.frame_id, base.child_frame_id = WORLD_FRAME, 'pelvis'
            self._tf_msg.transforms = [base] + list(self._tf_msg.transforms)
        self._tf_pub = self.create_publisher(TFMessage, TOPIC_TF, TF_QOS)
        # Every pose (tx, ty, tz (m), qx, qy, qz, qw) of the message, one row per
        # transform: the translations are constant, each sample writes the rotations
        # of the free joints (in place, from their angles) and the pelvis pose.
        transforms = self._tf_msg.transforms
        self._tf_poses = np.array([
            [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
             0.0, 0.0, 0.0, 1.0] for t in transforms])
        self._tf_free_transforms = self._tf.subset(self._tf_free)
        self._tf_rotations = self._tf_poses[1 if self._tf_base else 0:, 3:]
        self._set_tf_rotations()    # once now: its compiled code loads before the run
        # /tf goes out as preallocated CDR bytes (fes_sim.wire.cdr), checked here against
        # rclpy's serializer; the typed message is the fallback.
        self._tf_layout: Optional[TransformsLayout] = TransformsLayout(
            [(t.header.frame_id, t.child_frame_id) for t in transforms])
        probe = [[float(7 * i + j) + 0.5 for j in range(7)] for i in range(len(transforms))]
        for t, pose in zip(transforms, probe):
            _set_transform(t, 12, 345678, pose)
        if not self._tf_layout.verify(serialize_message(self._tf_msg), 12, 345678, probe):
            self._tf_layout = None
        return True

    def _transforms(self, index: Any) -> 'list[TransformStamped]':
        out = []
        for i in index:
            t = TransformStamped()
            t.header.frame_id, t.child_frame_id = self._tf.parent_links[i], \
                self._tf.child_links[i]
            (t.transform.translation.x, t.transform.translation.y,
             t.transform.translation.z) = self._tf.translations_m[i].tolist()
            t.transform.rotation.w = 1.0
            out.append(t)
        return out

    def _set_tf_rotations(self) -> None:
        """Write the free joints' rotations at t_k into their /tf pose rows."""
        self._tf_free_transforms.rotations(self.core.joint_state[0, self._tf_free],
                                           out=self._tf_rotations)

    def _publish_tf(self) -> None:
        sec, nanosec = self.step_time.stamp(self.core.k)
        self._set_tf_rotations()
        if self._tf_base:
            self._tf_poses[0] = self.core.q[:7]     # pelvis position (m), quaternion
        if self._tf_layout is not None:
            self._tf_pub.publish(self._tf_layout.pack(sec, nanosec, self._tf_poses))
            return
        for t, pose in zip(self._tf_msg.transforms, self._tf_poses.tolist()):
            _set_transform(t, sec, nanosec, pose)
        self._tf_pub.publish(self._tf_msg)

    def publish_output(self) -> None:
        if self._msg is not None:
            for field, row in zip(JOINT_FIELDS, self.core.joint_state):
                setattr(self._msg, field, row.tolist())
        self.publish_stamped(self._pub, self._layout, self._msg)
        if self._tf_period and self.core.k % self._tf_period == 0:
            self._publish_tf()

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


def _set_transform(t: TransformStamped, sec: int, nanosec: int, pose: Any) -> None:
    """Stamp ``t`` and set its pose (tx, ty, tz (m), qx, qy, qz, qw)."""
    t.header.stamp.sec, t.header.stamp.nanosec = sec, nanosec
    (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
     t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
     t.transform.rotation.w) = pose


def main(args: 'list[str] | None' = None) -> int:
    return run_node(BodyNode, 'body', args)


if __name__ == '__main__':
    exit_process(main())
