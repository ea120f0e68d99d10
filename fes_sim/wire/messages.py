"""The messages fes_sim sends and records: their specs, their layouts, their headers read.

- Specs (:data:`~fes_sim.wire.primitives.Fields`): :data:`MESSAGE_FIELDS` of
  the recorded types, :data:`HEADER_FIELDS`, :data:`CLOCK_FIELDS`,
  :data:`WRENCH_FIELDS`,
  :data:`STEP_ACK_FIELDS` / :data:`STEP_PERMIT_FIELDS` (the lockstep control
  messages after their header), :data:`RUN_STATE_FIELDS`, :func:`transform_fields` (/tf);
- layouts (:class:`~fes_sim.wire.layout.MessageLayout`):
  :class:`NamedArraysLayout` (a header, one string[] and float64[] arrays,
  then optionally other fields: JointState, MuscleStates, Stimulation),
  :class:`TransformsLayout` (/tf), :func:`stamped_layout` and
  :func:`encode_stamped` (the control messages), :func:`clock_layout`,
  :func:`wrench_layout` (the feet's contact wrenches), :func:`cycling_layout` (a
  ride), :func:`imu_layout` (its pedal IMU);
- reading (either byte order, :func:`~fes_sim.wire.primitives.read_values`):
  :func:`header_of_cdr`, :func:`clock_of_cdr`, :func:`transform_header_of_cdr`,
  :func:`decode_stamped`.

Pure Python and numpy; never imports rclpy.
"""

from typing import Mapping, Optional, Sequence

import numpy as np

from fes_sim.wire.fields import (CYCLING_MUSCLE_SIGNAL, CYCLING_SCALARS, JOINT_SIGNALS,
                                 model_state_label, MODEL_STATE_NAME,
                                 MODEL_STATE_UNIT, MODEL_STATE_VALUE, MUSCLE_SIGNALS,
                                 STIMULATION_SIGNALS)
from fes_sim.wire.layout import decode_message, MessageLayout
from fes_sim.wire.primitives import (Fields, FLOAT64, FLOATS, HEADER_BYTES, INT32, read_values,
                                     STRING, STRINGS, UINT32, UINT64, UINT8)

HEADER_FIELDS: Fields = (('header.stamp.sec', INT32), ('header.stamp.nanosec', UINT32),
                         ('header.frame_id', STRING))
# rosgraph_msgs/Clock: one builtin_interfaces/Time.
CLOCK_FIELDS: Fields = (('clock.sec', INT32), ('clock.nanosec', UINT32))

# geometry_msgs/WrenchStamped after its header: force (N) then torque (N m), x y z each.
WRENCH_FIELDS: Fields = tuple((f'wrench.{part}.{axis}', FLOAT64)
                              for part in ('force', 'torque') for axis in 'xyz')

# sensor_msgs/Imu after its header: orientation (quaternion x y z w), angular velocity
# (rad/s) and linear acceleration (m/s^2), each followed by its float64[9] covariance
# (a fixed array: nine numbers, no count).
IMU_FIELDS: Fields = tuple(
    (name, FLOAT64) for part, axes in (('orientation', 'xyzw'), ('angular_velocity', 'xyz'),
                                       ('linear_acceleration', 'xyz'))
    for name in [f'{part}.{axis}' for axis in axes] + [f'{part}_covariance[{i}]'
                                                       for i in range(9)])
# The values of the IMU's measurements, in message order (what imu_layout packs).
IMU_VALUES = tuple(f'{part}.{axis}' for part, axes in
                   (('orientation', 'xyzw'), ('angular_velocity', 'xyz'),
                    ('linear_acceleration', 'xyz')) for axis in axes)

# fes_sim_msgs/MuscleStates after its per-muscle arrays: the families' own states.
MODEL_STATE_FIELDS: Fields = ((MODEL_STATE_NAME, STRINGS), (MODEL_STATE_UNIT, STRINGS),
                              (MODEL_STATE_VALUE, FLOATS))
# fes_sim_msgs/MuscleStates as recordings made before it had ``fatigue`` and the model
# states hold it (the MCAP's schema text tells which one a recording has).
MUSCLE_STATES_V1_FIELDS: Fields = HEADER_FIELDS + (('name', STRINGS),) + tuple(
    (name, FLOATS) for name in MUSCLE_SIGNALS if name not in ('fatigue', 'activation'))
# fes_sim_msgs/MuscleStates as recordings made before it had ``activation`` hold it.
MUSCLE_STATES_V2_FIELDS: Fields = HEADER_FIELDS + (('name', STRINGS),) + tuple(
    (name, FLOATS) for name in MUSCLE_SIGNALS if name != 'activation') + MODEL_STATE_FIELDS


def model_state_constants(labels: Sequence[tuple[str, str, str]]) -> dict[str, object]:
    """Return the constant parts of :data:`MODEL_STATE_FIELDS` for (muscle, state, unit)s."""
    return {MODEL_STATE_NAME: tuple(model_state_label(m, s) for m, s, _ in labels),
            MODEL_STATE_UNIT: tuple(unit for _, _, unit in labels),
            MODEL_STATE_VALUE: len(labels)}


MESSAGE_FIELDS: dict[str, Fields] = {
    'sensor_msgs/msg/JointState': HEADER_FIELDS + (('name', STRINGS),) + tuple(
        (name, FLOATS) for name in JOINT_SIGNALS),
    'fes_sim_msgs/msg/MuscleStates': HEADER_FIELDS + (('name', STRINGS),) + tuple(
        (name, FLOATS) for name in MUSCLE_SIGNALS) + MODEL_STATE_FIELDS,
    'fes_sim_msgs/msg/Stimulation': HEADER_FIELDS + (('channel', STRINGS),) + tuple(
        (name, FLOATS) for name in STIMULATION_SIGNALS),
    'rosgraph_msgs/msg/Clock': CLOCK_FIELDS,
    'geometry_msgs/msg/WrenchStamped': HEADER_FIELDS + WRENCH_FIELDS,
    'fes_sim_msgs/msg/Cycling': HEADER_FIELDS + tuple((name, FLOAT64) for name in CYCLING_SCALARS)
    + (('name', STRINGS), (CYCLING_MUSCLE_SIGNAL, FLOATS)),
}

# fes_sim_msgs/Emg: an EMG amplifier's blocks (msg_defs/msg/Emg.msg). Not one of the
# tables the reader builds (MESSAGE_FIELDS): Recording.emg decodes it message by message.
EMG_TYPE = 'fes_sim_msgs/msg/Emg'
EMG_FIELDS: Fields = HEADER_FIELDS + (('name', STRINGS), ('sampling_rate', FLOAT64),
                                      ('first_sample', UINT64), ('samples_per_muscle', UINT32),
                                      ('samples', FLOATS))

# fes_sim_msgs/StepAck and StepPermit after their std_msgs/Header. A dozen of each go
# out every 32 steps: packed and unpacked here they skip the message objects'
# conversion (several microseconds per message each way).
STEP_ACK_FIELDS: Fields = (('epoch', UINT32), ('step', UINT64), ('kind', UINT8),
                           ('message', STRING))
STEP_PERMIT_FIELDS: Fields = (('epoch', UINT32), ('step', UINT64), ('step_size', FLOAT64),
                              ('command', UINT8))
# fes_sim_msgs/RunState after its std_msgs/Header (the coordinator's state of the run).
RUN_STATE_FIELDS: Fields = (('state', STRING), ('message', STRING))

# geometry_msgs/TransformStamped's transform: translation (m), rotation (quaternion).
_POSE = tuple(f'transform.{part}.{axis}' for part, axes in
              (('translation', 'xyz'), ('rotation', 'xyzw')) for axis in axes)


def transform_fields(i: int) -> Fields:
    """Return the fields of transform ``i`` of a tf2_msgs/TFMessage (after the count)."""
    return ((f'transforms[{i}].header.stamp.sec', INT32),
            (f'transforms[{i}].header.stamp.nanosec', UINT32),
            (f'transforms[{i}].header.frame_id', STRING),
            (f'transforms[{i}].child_frame_id', STRING)) + tuple(
        (f'transforms[{i}].{name}', FLOAT64) for name in _POSE)


# ---------------------------------------------------------------- layouts

class NamedArraysLayout(MessageLayout):
    """The :class:`MessageLayout` of ``Header header, string[] name, float64[] <field>...``.

    fields: (name, length) of each float64[] field after ``name``, in message
    order; then optionally the ``tail`` fields (any kinds, e.g.
    :data:`MODEL_STATE_FIELDS`) with their constant parts ``tail_constants``
    (as for :class:`MessageLayout`). ``template`` is a buffer holding the
    message (stamp 0, arrays 0); ``view(field)`` is a writable numpy view of
    one array in it. The bytes do not depend on the name of the string[] field
    (``name`` of JointState and MuscleStates, ``channel`` of Stimulation).
    """

    def __init__(self, frame_id: str, names: Sequence[str],
                 fields: Sequence[tuple[str, int]], tail: Fields = (),
                 tail_constants: Optional[Mapping[str, object]] = None) -> None:
        fields = tuple(fields)
        spec = HEADER_FIELDS + (('name', STRINGS),) + tuple(
            (f, FLOATS) for f, _ in fields) + tuple(tail)
        super().__init__(spec, {'header.frame_id': frame_id, 'name': tuple(names),
                                **dict(fields), **(tail_constants or {})})
        self.names = tuple(names)


class TransformsLayout:
    """Serialized ``tf2_msgs/TFMessage`` of given (parent, child) frame pairs.

    Each transform's stamp, translation (m) and rotation (quaternion x, y, z, w)
    are packed into the template of its :class:`MessageLayout`: :meth:`pack`
    returns the message's bytes. Callers check it once against
    ``serialize_message`` (:meth:`verify`), as for :class:`MessageLayout`.
    """

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        self.frames = tuple(frames)
        spec: list[tuple[str, str]] = [('transforms', UINT32)]
        constants: dict[str, object] = {'transforms': len(self.frames)}
        for i, (parent, child) in enumerate(self.frames):
            spec += transform_fields(i)
            constants[f'transforms[{i}].header.frame_id'] = parent
            constants[f'transforms[{i}].child_frame_id'] = child
        self.layout = MessageLayout(tuple(spec), constants, 'tf2_msgs/msg/TFMessage')
        self.template = self.layout.template
        # The stamps and poses are elements of numpy views of the template (CDR aligns
        # them from the end of the encapsulation header): one assignment sets them all.
        body, base, at = self.template, HEADER_BYTES, self.layout.scalar_offsets
        self._int32 = np.frombuffer(body, np.int32, (len(body) - base) // 4, base)
        self._uint32 = np.frombuffer(body, np.uint32, (len(body) - base) // 4, base)
        self._float64 = np.frombuffer(body, np.float64, (len(body) - base) // 8, base)
        self._sec_at = np.array([(at[f'transforms[{i}].header.stamp.sec'] - base) // 4
                                 for i in range(len(self.frames))], dtype=np.int64)
        self._poses_at = np.array([[(at[f'transforms[{i}].{name}'] - base) // 8
                                    for name in _POSE] for i in range(len(self.frames))],
                                  dtype=np.int64).reshape(-1, 7)

    def pack(self, sec: int, nanosec: int, poses: 'np.ndarray | Sequence[Sequence[float]]'
             ) -> bytes:
        """Return the message with every stamp (sec, nanosec) and the poses.

        poses: (m, 7), poses[i] = (tx, ty, tz, qx, qy, qz, qw) of transform i.
        """
        self._int32[self._sec_at] = sec
        self._uint32[self._sec_at + 1] = nanosec
        self._float64[self._poses_at] = poses
        return bytes(self.template)

    def verify(self, serialized: bytes, sec: int, nanosec: int,
               poses: Sequence[Sequence[float]]) -> bool:
        """Whether :meth:`pack` of these values gives the serializer's bytes (padding aside)."""
        ours = self.pack(sec, nanosec, poses)
        return len(serialized) == len(ours) and self.layout.same_content(ours, serialized)


def stamped_layout(fields: Fields, frame_id: str,
                   strings: Optional[Mapping[str, str]] = None) -> MessageLayout:
    """Return the layout of a std_msgs/Header from ``frame_id`` followed by ``fields``.

    strings: the value of each string field of ``fields`` (default ''). Its
    :meth:`~MessageLayout.pack` takes the stamp (sec, nanosec) and then the
    numbers of ``fields`` in order: for messages sent often from one frame_id
    (a participant's acknowledgements, the coordinator's permits).
    """
    return MessageLayout(HEADER_FIELDS + tuple(fields),
                         {'header.frame_id': frame_id, **(strings or {})}, 'stamped message')


def encode_stamped(fields: Fields, frame_id: str, sec: int, nanosec: int,
                   values: Sequence[object]) -> bytes:
    """CDR (little endian) of a std_msgs/Header followed by ``fields``: :func:`stamped_layout`.

    values: one per field (str for STRING, a number otherwise). The padding
    bytes are zero; rclpy's serializer may leave other values there, which no
    reader looks at.
    """
    strings = {name: value for (name, kind), value in zip(fields, values) if kind == STRING}
    numbers = [value for (_, kind), value in zip(fields, values) if kind != STRING]
    return stamped_layout(fields, frame_id, strings).pack((sec, nanosec, *numbers))


def wrench_layout(frame_id: str) -> MessageLayout:
    """Return the layout of ``geometry_msgs/WrenchStamped`` in ``frame_id``.

    Its :meth:`~MessageLayout.pack` takes (sec, nanosec, fx, fy, fz, tx, ty,
    tz): force (N) and torque (N m) in that frame's axes, about its origin.
    """
    return MessageLayout(HEADER_FIELDS + WRENCH_FIELDS, {'header.frame_id': frame_id},
                         'geometry_msgs/msg/WrenchStamped')


def cycling_layout(frame_id: str, names: Sequence[str]) -> MessageLayout:
    """Return the layout of ``fes_sim_msgs/Cycling`` from ``frame_id`` for the muscles ``names``.

    Its :meth:`~MessageLayout.pack` takes (sec, nanosec, then the
    :data:`~fes_sim.wire.fields.CYCLING_SCALARS` in order); the muscles' crank
    torques (N m) go into ``view('crank_torque')`` first.
    """
    return MessageLayout(MESSAGE_FIELDS['fes_sim_msgs/msg/Cycling'],
                         {'header.frame_id': frame_id, 'name': tuple(names),
                          CYCLING_MUSCLE_SIGNAL: len(names)}, 'fes_sim_msgs/msg/Cycling')


def imu_layout(frame_id: str, covariance: float = 0.0) -> MessageLayout:
    """Return the layout of ``sensor_msgs/Imu`` in ``frame_id``, every covariance entry fixed.

    covariance: the value of every entry of the three covariance matrices (0:
    unknown, sensor_msgs' convention). Its :meth:`~MessageLayout.pack` takes
    (sec, nanosec, then :data:`IMU_VALUES`: qx, qy, qz, qw, wx, wy, wz (rad/s),
    ax, ay, az (m/s^2)).
    """
    constants: dict[str, object] = {'header.frame_id': frame_id}
    constants.update({name: float(covariance) for name, _ in IMU_FIELDS if '_covariance[' in name})
    return MessageLayout(HEADER_FIELDS + IMU_FIELDS, constants, 'sensor_msgs/msg/Imu')


def clock_layout() -> MessageLayout:
    """Return the layout of ``rosgraph_msgs/Clock``: :meth:`~MessageLayout.pack` (sec, nanosec)."""
    return MessageLayout(CLOCK_FIELDS, what='rosgraph_msgs/msg/Clock')


# ---------------------------------------------------------------- reading

class Stamped:
    """A decoded control message: ``frame_id``, ``sec``, ``nanosec`` and its fields."""

    __slots__ = ('frame_id', 'sec', 'nanosec', '__dict__')

    def __init__(self, frame_id: str, sec: int, nanosec: int, **fields: object) -> None:
        self.frame_id, self.sec, self.nanosec = frame_id, sec, nanosec
        self.__dict__.update(fields)


def header_of_cdr(data: bytes) -> tuple[int, int, str]:
    """(sec, nanosec, frame_id) of a serialized message whose first field is a std_msgs/Header.

    Reads the header's bytes only (a few microseconds, no deserialization),
    either byte order. ValueError if the bytes are too short or not CDR.
    """
    sec, nanosec, frame_id = read_values(data, HEADER_FIELDS, 'CDR header', 'replace')
    return sec, nanosec, frame_id


def clock_of_cdr(data: bytes) -> tuple[int, int]:
    """(sec, nanosec) of a serialized rosgraph_msgs/Clock, either byte order; else ValueError."""
    sec, nanosec = read_values(data, CLOCK_FIELDS, 'rosgraph_msgs/msg/Clock')
    return sec, nanosec


_TRANSFORM_COUNT: Fields = (('transforms', UINT32),)
_FIRST_TRANSFORM_HEADER = _TRANSFORM_COUNT + transform_fields(0)[:3]


def transform_header_of_cdr(data: bytes) -> Optional[tuple[int, int, str]]:
    """(sec, nanosec, frame_id) of the first transform of a serialized tf2_msgs/TFMessage.

    None if it has no transform; either byte order. ValueError if the bytes
    are not a TFMessage's.
    """
    what = 'tf2_msgs/msg/TFMessage'
    if not read_values(data, _TRANSFORM_COUNT, what)[0]:
        return None
    _, sec, nanosec, frame_id = read_values(data, _FIRST_TRANSFORM_HEADER, what, 'replace')
    return sec, nanosec, frame_id


def decode_stamped(fields: Fields, data: bytes) -> Stamped:
    """Decode a std_msgs/Header, then ``fields`` (either byte order); ValueError if malformed."""
    values = decode_message(data, HEADER_FIELDS + fields, 'stamped message', 'replace')
    return Stamped(values.pop('header.frame_id'), values.pop('header.stamp.sec'),
                   values.pop('header.stamp.nanosec'), **values)
