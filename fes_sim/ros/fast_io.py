"""The nodes' fast path: messages as preallocated CDR bytes, written and read in place.

Every layout a node publishes is checked once, at start-up, against rclpy's
own serializer (:class:`FastIO`); a node whose layout cannot be verified
stops there with :class:`LayoutMismatch` naming the message type.
"""

from typing import Any, Mapping, Optional, Sequence

from fes_sim_msgs.msg import Cycling, MuscleStates
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from fes_sim.ros.topics import MUSCLE_FIELDS
from fes_sim.wire.fields import CYCLING_MUSCLE_SIGNAL, CYCLING_SCALARS
from fes_sim.wire.layout import MessageLayout
from fes_sim.wire.messages import (clock_layout, cycling_layout, header_of_cdr, imu_layout,
                                   model_state_constants,
                                   MODEL_STATE_FIELDS, NamedArraysLayout, TransformsLayout,
                                   wrench_layout)
from fes_sim.wire.primitives import Fields, FLOATS, STRINGS


def fixed_layout(msg_type: Any, frame_id: str, names: Sequence[str],
                 fields: Sequence[tuple[str, int]], names_field: str = 'name',
                 tail: Fields = (), tail_constants: Optional[Mapping[str, object]] = None
                 ) -> Optional[NamedArraysLayout]:
    """Return a verified :class:`fes_sim.wire.messages.NamedArraysLayout` of ``msg_type``.

    msg_type has ``header``, the string[] ``names_field``, the float64[]
    ``fields`` and then the ``tail`` fields (string[] and float64[], constant
    parts ``tail_constants``); the layout is checked against rclpy's own
    serializer with distinct values: None if they differ.
    """
    tail_constants = dict(tail_constants or {})
    layout = NamedArraysLayout(frame_id, names, fields, tail, tail_constants)
    msg = msg_type()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345678
    setattr(msg, names_field, list(names))
    arrays = list(fields) + [(f, int(tail_constants.get(f, 0))) for f, kind in tail
                             if kind == FLOATS]
    for field, kind in tail:
        if kind == STRINGS:
            setattr(msg, field, list(tail_constants.get(field, ())))
    values = {}
    for i, (field, n) in enumerate(arrays):
        values[field] = [float(i * 1000 + j) + 0.5 for j in range(n)]
        setattr(msg, field, values[field])
    if layout.verify(serialize_message(msg), values, (12, 345678)) is not None:
        return None
    return layout


def type_name(msg_type: Any) -> str:
    """``package/msg/Name`` of a message class."""
    return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'


class LayoutMismatch(RuntimeError):
    """The preallocated bytes of a message type are not what rclpy's serializer writes."""


class FastIO:
    """One message type and sender as preallocated CDR bytes, verified at start-up.

    Messages ``Header header, string[] <names_field>, float64[] <fields>...``,
    then the ``tail`` fields with their constant parts ``tail_constants``
    (:class:`fes_sim.wire.messages.NamedArraysLayout`): written or read in place, one entry
    per name in every field of ``fields``.

    The layout of ``names`` is verified on construction against rclpy's own
    serializer (:func:`fixed_layout`); LayoutMismatch, naming the type, if it
    cannot be. :meth:`layout` gives the layouts of other names of the same
    type (a stimulator's channel sets), built by the same, verified encoder.
    """

    def __init__(self, msg_type: Any, frame_id: str, names: Sequence[str],
                 fields: Sequence[str], names_field: str = 'name', tail: Fields = (),
                 tail_constants: Optional[Mapping[str, object]] = None) -> None:
        self.frame_id = frame_id
        self._fields = tuple(fields)
        self._tail, self._tail_constants = tuple(tail), dict(tail_constants or {})
        names = tuple(names)
        layout = fixed_layout(msg_type, frame_id, names, [(f, len(names)) for f in fields],
                              names_field, self._tail, self._tail_constants)
        if layout is None:
            raise LayoutMismatch(
                f'{type_name(msg_type)}: the preallocated CDR bytes of {len(names)} '
                f'{names_field} entries differ from what rclpy serializes (fes_sim.wire '
                'does not match the installed message definition)')
        self._layouts = {names: layout}
        self.names = names

    def layout(self, names: Optional[Sequence[str]] = None) -> NamedArraysLayout:
        """Return the layout of ``names`` (default: those verified on construction)."""
        names = self.names if names is None else tuple(names)
        layout = self._layouts.get(names)
        if layout is None:
            layout = self._layouts[names] = NamedArraysLayout(
                self.frame_id, names, [(f, len(names)) for f in self._fields], self._tail,
                self._tail_constants)
        return layout

    @staticmethod
    def transforms(msg: Any, probe: Sequence[Sequence[float]]) -> TransformsLayout:
        """Return the verified layout of tf2_msgs/TFMessage ``msg`` (its frames as they are).

        probe: one pose (tx, ty, tz (m), qx, qy, qz, qw) per transform, written
        into ``msg`` (stamped 12 s 345678 ns) for the check.
        """
        transforms = msg.transforms
        layout = TransformsLayout([(t.header.frame_id, t.child_frame_id) for t in transforms])
        for t, pose in zip(transforms, probe):
            t.header.stamp.sec, t.header.stamp.nanosec = 12, 345678
            (t.transform.translation.x, t.transform.translation.y,
             t.transform.translation.z, t.transform.rotation.x, t.transform.rotation.y,
             t.transform.rotation.z, t.transform.rotation.w) = pose
        if not layout.verify(serialize_message(msg), 12, 345678, probe):
            raise LayoutMismatch(f'tf2_msgs/msg/TFMessage: the preallocated CDR bytes of '
                                 f'{len(transforms)} transforms differ from what rclpy '
                                 'serializes')
        return layout

    @staticmethod
    def wrench(frame_id: str) -> MessageLayout:
        """Return the verified layout of geometry_msgs/WrenchStamped in ``frame_id``.

        Its ``pack((sec, nanosec, fx, fy, fz, tx, ty, tz))`` gives the
        message's bytes (:func:`fes_sim.wire.messages.wrench_layout`).
        """
        layout = wrench_layout(frame_id)
        probe = WrenchStamped()
        probe.header.frame_id = frame_id
        probe.header.stamp.sec, probe.header.stamp.nanosec = 12, 345678
        values = (1.5, -2.25, 700.125, 0.5, -3.0, 0.0625)
        (probe.wrench.force.x, probe.wrench.force.y, probe.wrench.force.z,
         probe.wrench.torque.x, probe.wrench.torque.y, probe.wrench.torque.z) = values
        if not layout.same_content(layout.pack((12, 345678, *values)),
                                   serialize_message(probe)):
            raise LayoutMismatch('geometry_msgs/msg/WrenchStamped: the preallocated CDR '
                                 'bytes differ from what rclpy serializes')
        return layout

    @staticmethod
    def cycling(frame_id: str, names: Sequence[str]) -> MessageLayout:
        """Return the verified layout of fes_sim_msgs/Cycling from ``frame_id``, muscles ``names``.

        :func:`fes_sim.wire.messages.cycling_layout`; LayoutMismatch if rclpy's
        serializer writes other bytes.
        """
        layout = cycling_layout(frame_id, names)
        probe = Cycling()
        probe.header.frame_id = frame_id
        probe.header.stamp.sec, probe.header.stamp.nanosec = 12, 345678
        scalars = [float(i) + 0.25 for i in range(len(CYCLING_SCALARS))]
        for name, value in zip(CYCLING_SCALARS, scalars):
            setattr(probe, name, value)
        probe.name = list(names)
        torques = [float(j) + 0.5 for j in range(len(names))]
        setattr(probe, CYCLING_MUSCLE_SIGNAL, torques)
        layout.view(CYCLING_MUSCLE_SIGNAL)[:] = torques
        ours = layout.pack((12, 345678, *scalars))
        theirs = serialize_message(probe)
        if not layout.size <= len(theirs) < layout.size + 16 or \
                not layout.same_content(ours, theirs[:layout.size]):
            raise LayoutMismatch('fes_sim_msgs/msg/Cycling: the preallocated CDR bytes differ '
                                 'from what rclpy serializes (fes_sim.wire does not match the '
                                 'installed message definition)')
        layout.view(CYCLING_MUSCLE_SIGNAL)[:] = 0.0
        return layout

    @staticmethod
    def imu(frame_id: str) -> MessageLayout:
        """Return the verified layout of sensor_msgs/Imu in ``frame_id`` (covariances 0).

        Its ``pack((sec, nanosec, qx, qy, qz, qw, wx, wy, wz, ax, ay, az))``
        gives the message's bytes (:func:`fes_sim.wire.messages.imu_layout`).
        """
        layout = imu_layout(frame_id)
        probe = Imu()
        probe.header.frame_id = frame_id
        probe.header.stamp.sec, probe.header.stamp.nanosec = 12, 345678
        values = tuple(float(i) + 0.25 for i in range(10))
        (probe.orientation.x, probe.orientation.y, probe.orientation.z, probe.orientation.w,
         probe.angular_velocity.x, probe.angular_velocity.y, probe.angular_velocity.z,
         probe.linear_acceleration.x, probe.linear_acceleration.y,
         probe.linear_acceleration.z) = values
        theirs = serialize_message(probe)
        if len(theirs) < layout.size or \
                not layout.same_content(layout.pack((12, 345678, *values)), theirs):
            raise LayoutMismatch('sensor_msgs/msg/Imu: the preallocated CDR bytes differ from '
                                 'what rclpy serializes')
        return layout

    @staticmethod
    def verify_clock() -> None:
        """Check :func:`fes_sim.wire.messages.clock_layout` against rclpy's serializer."""
        probe = Clock()
        probe.clock.sec, probe.clock.nanosec = 12, 345678
        if clock_layout().pack((12, 345678)) != serialize_message(probe):
            raise LayoutMismatch('rosgraph_msgs/msg/Clock: the preallocated CDR bytes differ '
                                 'from what rclpy serializes')


def muscle_states_layout(frame_id: str, names: Sequence[str],
                         labels: Sequence[tuple[str, str, str]]) -> NamedArraysLayout:
    """Return the verified layout of the MuscleStates of muscles ``names``.

    labels: their own states, (muscle, state, unit) each
    (:attr:`fes_sim.muscle.model.MuscleSet.model_state_labels`). LayoutMismatch
    if the layout cannot be verified.
    """
    return FastIO(MuscleStates, frame_id, names, MUSCLE_FIELDS, tail=MODEL_STATE_FIELDS,
                  tail_constants=model_state_constants(labels)).layout()


_FORCE = ('force',)


class LayoutReader:
    """Reads serialized messages in place once their sender's layout is known.

    Messages ``Header header, string[] <names>, float64[] <fields>...``, then
    the ``tail`` fields (string[] and float64[], whose contents and lengths
    the layout takes from the first message).

    The first message of each (sender, names) is deserialized; if all its arrays
    have one entry per name, its layout is learnt (:func:`fixed_layout`, at most
    MAX_LAYOUTS of them) and later messages that match it byte for byte are read
    without conversion. Returns arrays as they are: checking them is the caller's.
    """

    MAX_LAYOUTS = 16

    def __init__(self, msg_type: Any, names_field: str, fields: Sequence[str],
                 read_fields: Sequence[str], tail: Fields = ()) -> None:
        self._type = msg_type
        self._tail = tuple(tail)
        self._names_field = names_field
        self._fields = tuple(fields)
        self._read_fields = tuple(read_fields)
        self._layouts: dict[tuple[str, tuple[str, ...]], Optional[NamedArraysLayout]] = {}

    def read(self, data: bytes) -> tuple[str, int, int, tuple[str, ...], Sequence[np.ndarray]]:
        """(frame_id, sec, nanosec, names, the arrays of ``read_fields``) of one message.

        ValueError if the bytes are not such a message.
        """
        # A known layout's bytes include the frame_id and the names: a match names both.
        for layout in self._layouts.values():
            read = layout.read_stamped(data, self._read_fields) if layout is not None else None
            if read is not None:
                return layout.frame_id, read[0], read[1], layout.names, read[2]
        sec, nanosec, source = header_of_cdr(data)
        try:
            msg = deserialize_message(data, self._type)
        except Exception as err:  # noqa: B902 (malformed bytes: whatever the deserializer raises)
            raise ValueError(f'cannot deserialize: {err}') from None
        names = tuple(getattr(msg, self._names_field))
        key = (source, names)
        if key not in self._layouts and len(self._layouts) < self.MAX_LAYOUTS and \
                all(len(getattr(msg, f)) == len(names) for f in self._fields):
            tail = {f: len(getattr(msg, f)) if kind == FLOATS else tuple(getattr(msg, f))
                    for f, kind in self._tail}
            self._layouts[key] = fixed_layout(self._type, source, names,
                                              [(f, len(names)) for f in self._fields],
                                              self._names_field, self._tail, tail)
        return source, sec, nanosec, names, [np.frombuffer(getattr(msg, f), dtype=np.float64)
                                             for f in self._read_fields]


class MuscleStatesReader:
    """Names and forces of serialized MuscleStates.

    Read in place once a sender's layout is known.
    """

    def __init__(self) -> None:
        self._reader = LayoutReader(MuscleStates, 'name', MUSCLE_FIELDS, _FORCE,
                                    MODEL_STATE_FIELDS)

    def read(self, data: bytes) -> tuple[str, int, int, Sequence[str], np.ndarray]:
        """(frame_id, sec, nanosec, names, force N) of one message; ValueError if malformed."""
        try:
            source, sec, nanosec, names, (force,) = self._reader.read(data)
        except ValueError as err:
            raise ValueError(f'muscle states from {sender_of(data)!r}: {err}') from None
        if len(force) != len(names):
            raise ValueError(f'muscle states from {source!r}: {len(names)} names but '
                             f'{len(force)} forces')
        return source, sec, nanosec, names, force


def sender_of(data: bytes) -> str:
    """Return the frame_id of a serialized stamped message, '?' if unreadable."""
    try:
        return header_of_cdr(data)[2]
    except ValueError:
        return '?'
