"""The body's transforms for 3D viewers: held joints on ``/tf_static``, free ones on ``/tf``.

The URDF joint transforms (parent link -> child link,
:mod:`fes_sim.body.kinematics`): those of the held joints, which never move,
go out once on ``/tf_static`` (transient local, stamped 0); those of the free
joints (and ``world`` -> ``pelvis`` with a free flyer) on ``/tf`` at the
samples the body node chooses, as preallocated CDR bytes
(:meth:`fes_sim.ros.fast_io.FastIO.transforms`). A ride adds its crank
(``pelvis`` -> ``crank`` on ``/tf``, turning with the right crank arm) and
its pedals (``crank`` -> ``right_pedal``, ``left_pedal``, rigid on the arms:
``/tf_static``), :class:`fes_sim.sim.lockstep.ride.RideFrames`.
"""

from typing import Any, Callable, Optional

from geometry_msgs.msg import TransformStamped
import numpy as np
from tf2_msgs.msg import TFMessage

from fes_sim.body.kinematics import JointTransforms, WORLD_FRAME
from fes_sim.ros.fast_io import FastIO
from fes_sim.ros.qos import LATCHED_QOS, TF_QOS
from fes_sim.ros.topics import TOPIC_TF, TOPIC_TF_STATIC
from fes_sim.sim.lockstep.ride import CRANK_FRAME


class TfOutput:
    """The transforms of a body model, on /tf_static and /tf.

    body has ``anthropometry``, ``free_joint_index``, ``held_joint_index``,
    ``held_positions_rad``, ``config.free_flyer`` and ``config.pelvis_vertical``
    (both: ``world`` -> ``pelvis`` moves).

    create_publisher(msg_type, topic, qos) makes the (counted) publishers.
    ``moving`` is False for a body with no free joint and no free flyer (every
    joint held: an isometric experiment): it has no ``/tf``.
    """

    def __init__(self, body: Any, create_publisher: Callable[..., Any],
                 ride: Optional[Any] = None) -> None:
        # ride: a ride's RideFrames (its crank and pedals), or None.
        self._ride = ride
        self._tf = JointTransforms(body.anthropometry)
        self._free = body.free_joint_index
        self._base = body.config.free_flyer or body.config.pelvis_vertical
        # The pelvis slides vertically: its pose is (0, 0, q[0]), not rotated.
        self._vertical = body.config.pelvis_vertical
        held = body.held_joint_index
        if len(held) or ride is not None:
            static = TFMessage(transforms=self._transforms(held))
            for t, r in zip(static.transforms,
                            self._tf.rotations(body.held_positions_rad, held).tolist()):
                t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, \
                    t.transform.rotation.w = r
            if ride is not None:
                static.transforms = list(static.transforms) + [
                    _transform(CRANK_FRAME, child, translation)
                    for child, translation in ride.pedals]
            self._static_pub = create_publisher(TFMessage, TOPIC_TF_STATIC, LATCHED_QOS)
            self._static_pub.publish(static)
        self.moving = bool(len(self._free)) or self._base or ride is not None
        if not self.moving:
            return
        msg = TFMessage(transforms=self._transforms(self._free))
        if self._base:
            base = TransformStamped()
            base.header.frame_id, base.child_frame_id = WORLD_FRAME, 'pelvis'
            msg.transforms = [base] + list(msg.transforms)
        if ride is not None:
            msg.transforms = list(msg.transforms) + [
                _transform('pelvis', CRANK_FRAME, ride.crank_translation)]
        self._pub = create_publisher(TFMessage, TOPIC_TF, TF_QOS)
        # Every pose (tx, ty, tz (m), qx, qy, qz, qw) of the message, one row per
        # transform: the translations are constant, each sample writes the rotations
        # of the free joints (in place, from their angles) and the pelvis pose.
        self._poses = np.array([
            [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
             0.0, 0.0, 0.0, 1.0] for t in msg.transforms])
        self._free_transforms = self._tf.subset(self._free)
        first = 1 if self._base else 0
        self._rotations = self._poses[first:first + len(self._free), 3:]
        self._layout = FastIO.transforms(msg, [[float(7 * i + j) + 0.5 for j in range(7)]
                                               for i in range(len(msg.transforms))])

    def warm_up(self, joint_positions: np.ndarray) -> None:
        """Compute the rotations once: their compiled code loads before the run."""
        self._free_transforms.rotations(joint_positions[self._free], out=self._rotations)

    def publish(self, sec: int, nanosec: int, joint_positions: np.ndarray,
                q: np.ndarray, crank_angle: float = 0.0) -> None:
        """Publish /tf stamped (sec, nanosec).

        joint_positions: rad; ``q``: generalized coordinates (a free flyer's
        first 7: pelvis position (m), quaternion; a vertical pelvis' first:
        its height (m)); crank_angle (rad): a ride's crank.
        """
        self._free_transforms.rotations(joint_positions[self._free], out=self._rotations)
        if self._ride is not None:
            self._poses[-1, 3:] = self._ride.crank_rotation(crank_angle)
        if self._vertical:
            self._poses[0, 2] = q[0]
        elif self._base:
            self._poses[0] = q[:7]
        self._pub.publish(self._layout.pack(sec, nanosec, self._poses))

    def _transforms(self, index: Any) -> 'list[TransformStamped]':
        """Return a transform per joint of ``index`` (parent link -> child link, unrotated)."""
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


def _transform(parent: str, child: str, translation: Any) -> TransformStamped:
    """Return the transform parent -> child at ``translation`` (m), unrotated."""
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    (t.transform.translation.x, t.transform.translation.y,
     t.transform.translation.z) = (float(v) for v in translation)
    t.transform.rotation.w = 1.0
    return t
