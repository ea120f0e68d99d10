"""Fixed CDR layouts of the lockstep messages, to publish and read them without conversion.

A co-simulation step moves one JointState and one MuscleStates message per
participant; their names never change during a run, only the stamp and the
float64 arrays do. A :class:`Layout` is the serialized message (ROS 2 CDR,
little endian) of a header with a given frame_id, a given list of names and
float64 arrays of given lengths, with the byte offset of every array. The
nodes fill the stamp and arrays of a preallocated buffer and publish the
bytes; on the receiving side they check that a message has the expected
layout (same names, lengths, frame_id) and read the arrays in place. Messages
that do not match are deserialized the ordinary way. Callers check a layout
once against ``rclpy.serialization.serialize_message`` (:meth:`Layout.verify`).
"""

import struct
from typing import Optional, Sequence

import numpy as np

_ENCAPSULATION_LE = b'\x00\x01\x00\x00'


class Layout:
    """Serialized form of ``Header header, string[] name, float64[] <field>...``.

    fields: (name, length) of each float64[] field after ``name``, in
    message order. ``template`` is a buffer holding the message (stamp 0,
    arrays 0); ``view(field)`` is a writable numpy view of one array in it.
    """

    def __init__(self, frame_id: str, names: Sequence[str],
                 fields: Sequence[tuple[str, int]]) -> None:
        body = bytearray()
        padding: list[tuple[int, int]] = []

        def align(n: int) -> None:
            pad = -len(body) % n
            if pad:
                start = len(_ENCAPSULATION_LE) + len(body)
                padding.append((start, start + pad))
                body.extend(b'\x00' * pad)

        def string(text: str) -> None:
            data = text.encode('utf-8')
            align(4)
            body.extend(struct.pack('<I', len(data) + 1))
            body.extend(data + b'\x00')

        align(4)
        self.stamp_offset = len(_ENCAPSULATION_LE) + len(body)
        body.extend(b'\x00' * 8)
        string(frame_id)
        align(4)
        body.extend(struct.pack('<I', len(names)))
        for name in names:
            string(name)
        self._static_end = len(_ENCAPSULATION_LE) + len(body)
        self.offsets: dict[str, int] = {}
        self.lengths: dict[str, int] = {}
        self._count_offsets: list[tuple[int, int]] = []
        for field, n in fields:
            if n < 0:
                raise ValueError(f'layout: field {field} has a negative length')
            align(4)
            self._count_offsets.append((len(_ENCAPSULATION_LE) + len(body), n))
            body.extend(struct.pack('<I', n))
            if n:      # the serializer aligns no element of an empty array
                align(8)
            self.offsets[field] = len(_ENCAPSULATION_LE) + len(body)
            self.lengths[field] = n
            body.extend(b'\x00' * (8 * n))
        # Every array's element count, read with one unpack (they sit between the arrays).
        self._counts_at = self._count_offsets[0][0] if self._count_offsets else 0
        count_format, position = '<', self._counts_at
        for offset, _ in self._count_offsets:
            count_format += f'{offset - position}xI' if offset > position else 'I'
            position = offset + 4
        self._counts = struct.Struct(count_format)
        self._count_values = tuple(n for _, n in self._count_offsets)
        self.frame_id = frame_id
        self.names = tuple(names)
        self.template = bytearray(_ENCAPSULATION_LE + bytes(body))
        self._blocks: dict[tuple[str, ...], tuple] = {}   # fields -> (shape, offset, strides)
        self._padding = padding
        self._set_static()

    def _set_static(self) -> None:
        # Serializers leave padding bytes as they find them: compare the rest.
        start = self.stamp_offset + 8
        self._static = bytes(self.template[start:self._static_end])
        mask = _padding_mask(self._static_end, self._padding)[start:]
        self._static_mask = mask
        self._static_masked = np.frombuffer(self._static, dtype=np.uint8) & mask

    def view(self, field: str) -> np.ndarray:
        """Writable float64 view of ``field`` in the template."""
        return np.frombuffer(self.template, dtype=np.float64, count=self.lengths[field],
                             offset=self.offsets[field])

    def block(self, fields: Sequence[str]) -> np.ndarray:
        """Writable (len(fields), n) float64 view of consecutive ``fields`` of one length n.

        The arrays of such fields lie at a regular stride in the buffer (each
        one's element count and padding in between), so one view spans them:
        a single copy fills them all. ValueError if they are not so.
        """
        return self._block(self.template, fields)

    def scratch_block(self, fields: Sequence[str]) -> np.ndarray:
        """:meth:`block` of a copy of the template: an array of the same kind (strides,
        alignment), for a warm-up of compiled code that writes blocks."""
        return self._block(bytearray(self.template), fields)

    def read_block(self, data: bytes, fields: Sequence[str]) -> np.ndarray:
        """Read-only :meth:`block` view of ``fields`` in a matching message."""
        return self._block(data, fields)

    def _block(self, buffer: 'bytes | bytearray', fields: Sequence[str]) -> np.ndarray:
        fields = fields if type(fields) is tuple else tuple(fields)
        geometry = self._blocks.get(fields)
        if geometry is None:
            offsets = [self.offsets[f] for f in fields]
            n = self.lengths[fields[0]]
            stride = offsets[1] - offsets[0] if len(offsets) > 1 else 8 * n
            if stride < 8 * n or any(self.lengths[f] != n for f in fields) or \
                    any(b - a != stride for a, b in zip(offsets, offsets[1:])):
                raise ValueError(f'layout: fields {list(fields)} are not one regular block')
            geometry = self._blocks[fields] = ((len(fields), n), offsets[0], (stride, 8))
        shape, offset, strides = geometry
        # A view of the buffer (writable if the buffer is); it keeps the buffer alive.
        return np.ndarray(shape, np.float64, buffer, offset, strides)

    def set_stamp(self, sec: int, nanosec: int) -> None:
        _STAMP.pack_into(self.template, self.stamp_offset, sec, nanosec)

    def stamped(self, sec: int, nanosec: int) -> bytes:
        """The message (the template as filled in) with the stamp (sec, nanosec)."""
        _STAMP.pack_into(self.template, self.stamp_offset, sec, nanosec)
        return bytes(self.template)

    def matches(self, data: bytes) -> bool:
        """Whether serialized ``data`` has this layout (names, frame_id, lengths)."""
        if len(data) != len(self.template) or not data.startswith(_ENCAPSULATION_LE):
            return False
        start = self.stamp_offset + 8
        # startswith at an offset compares in place (no copy of the names).
        if not data.startswith(self._static, start) and not np.array_equal(
                np.frombuffer(data, dtype=np.uint8, count=self._static_end - start,
                              offset=start) & self._static_mask, self._static_masked):
            return False
        return self._counts.unpack_from(data, self._counts_at) == self._count_values

    def read_stamped(self, data: bytes, fields: Sequence[str]
                     ) -> Optional[tuple[int, int, np.ndarray]]:
        """(sec, nanosec, :meth:`read_block` of ``fields``) of a message with this
        layout; None if it has another (:meth:`matches`)."""
        if not self.matches(data):
            return None
        sec, nanosec = _STAMP.unpack_from(data, self.stamp_offset)
        return sec, nanosec, self._block(data, fields)

    def read(self, data: bytes, field: str) -> np.ndarray:
        """Read-only float64 view of ``field`` in a matching message."""
        return np.frombuffer(data, dtype=np.float64, count=self.lengths[field],
                             offset=self.offsets[field])

    def verify(self, serialized: bytes, values: dict[str, Sequence[float]],
               stamp: tuple[int, int]) -> Optional[str]:
        """Compare with a serializer's output of the same message; None if equal, else why.

        ``rclpy.serialization.serialize_message`` may leave a few bytes after the
        content (8 after an empty array, seen here), which a typed publish does not
        send: those are not compared, and the layout keeps the content's size.
        """
        size = len(self.template)
        if not size <= len(serialized) < size + 16:
            return f'layout of {size} bytes, serializer output of {len(serialized)}'
        probe = Layout(self.frame_id, self.names,
                       [(f, self.lengths[f]) for f in self.offsets])
        probe.set_stamp(*stamp)
        for field, data in values.items():
            probe.view(field)[:] = data
        mask = _padding_mask(size, probe._padding)
        ours = np.frombuffer(bytes(probe.template), dtype=np.uint8) & mask
        theirs = np.frombuffer(serialized, dtype=np.uint8, count=size) & mask
        if not np.array_equal(ours, theirs):
            return 'layout differs from the serializer output'
        return None


def _padding_mask(size: int, padding: Sequence[tuple[int, int]]) -> np.ndarray:
    """1 for every byte of a message of ``size`` bytes, 0 for its ``padding`` [a, b) ranges
    (serializers leave padding bytes as they find them)."""
    mask = np.ones(size, dtype=np.uint8)
    for a, b in padding:
        mask[a:b] = 0
    return mask


class TransformsLayout:
    """Serialized ``tf2_msgs/TFMessage`` of given (parent, child) frame pairs.

    Each transform's stamp, translation (m) and rotation (quaternion x, y, z, w)
    are packed into a preallocated buffer: :meth:`pack` returns the message's
    bytes. Callers check it once against ``serialize_message``
    (:meth:`verify`), as for :class:`Layout`.
    """

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        body = bytearray(_ENCAPSULATION_LE)
        padding: list[tuple[int, int]] = []

        def align(n: int) -> None:
            pad = -(len(body) - len(_ENCAPSULATION_LE)) % n
            if pad:
                padding.append((len(body), len(body) + pad))
                body.extend(b'\x00' * pad)

        def string(text: str) -> None:
            data = text.encode('utf-8')
            align(4)
            body.extend(struct.pack('<I', len(data) + 1) + data + b'\x00')

        body.extend(struct.pack('<I', len(frames)))
        self._stamps: list[int] = []
        self._values: list[int] = []
        for parent, child in frames:
            align(4)
            self._stamps.append(len(body))
            body.extend(b'\x00' * 8)
            string(parent)
            string(child)
            align(8)
            self._values.append(len(body))
            body.extend(b'\x00' * (8 * 7))
        self.frames = tuple(frames)
        self.template = body
        self._padding = padding
        # The stamps and poses are elements of numpy views of the template (CDR aligns
        # them from the end of the encapsulation header): one assignment sets them all.
        base = len(_ENCAPSULATION_LE)
        self._int32 = np.frombuffer(body, np.int32, (len(body) - base) // 4, base)
        self._uint32 = np.frombuffer(body, np.uint32, (len(body) - base) // 4, base)
        self._float64 = np.frombuffer(body, np.float64, (len(body) - base) // 8, base)
        self._sec_at = np.array([(at - base) // 4 for at in self._stamps], dtype=np.int64)
        self._poses_at = np.array([[(at - base) // 8 + j for j in range(7)]
                                   for at in self._values], dtype=np.int64).reshape(-1, 7)

    def pack(self, sec: int, nanosec: int, poses: 'np.ndarray | Sequence[Sequence[float]]'
             ) -> bytes:
        """The message with every stamp (sec, nanosec) and poses[i] = (tx, ty, tz, qx, qy,
        qz, qw) of transform i (poses: (m, 7))."""
        self._int32[self._sec_at] = sec
        self._uint32[self._sec_at + 1] = nanosec
        self._float64[self._poses_at] = poses
        return bytes(self.template)

    def verify(self, serialized: bytes, sec: int, nanosec: int,
               poses: Sequence[Sequence[float]]) -> bool:
        """Whether :meth:`pack` of these values gives the serializer's bytes (padding aside)."""
        ours = self.pack(sec, nanosec, poses)
        if len(serialized) != len(ours):
            return False
        mask = _padding_mask(len(ours), self._padding)
        return np.array_equal(np.frombuffer(ours, dtype=np.uint8) & mask,
                              np.frombuffer(serialized, dtype=np.uint8) & mask)


# ---------------------------------------------------------------- control messages

# fes_sim_msgs/StepAck and StepPermit after their std_msgs/Header: (field, struct
# code or 'string'), in message order. A dozen of each go out every 32 steps:
# packed and unpacked here they skip the message objects' conversion (several
# microseconds per message each way).
STEP_ACK_FIELDS = (('epoch', 'I'), ('step', 'Q'), ('kind', 'B'), ('message', 'string'))
STEP_PERMIT_FIELDS = (('epoch', 'I'), ('step', 'Q'), ('step_size', 'd'), ('command', 'B'))


class Stamped:
    """A decoded control message: ``frame_id``, ``sec``, ``nanosec`` and its fields."""

    __slots__ = ('frame_id', 'sec', 'nanosec', '__dict__')

    def __init__(self, frame_id: str, sec: int, nanosec: int, **fields: object) -> None:
        self.frame_id, self.sec, self.nanosec = frame_id, sec, nanosec
        self.__dict__.update(fields)


def _encode_with_offsets(fields: Sequence[tuple[str, str]], frame_id: str, sec: int,
                         nanosec: int, values: Sequence[object]) -> tuple[bytes, dict[str, int]]:
    out = bytearray(_ENCAPSULATION_LE)
    offsets: dict[str, int] = {}

    def align(n: int) -> None:
        out.extend(b'\x00' * (-(len(out) - 4) % n))

    def put_string(text: str) -> None:
        data = text.encode('utf-8')
        align(4)
        out.extend(struct.pack('<I', len(data) + 1))
        out.extend(data + b'\x00')

    out.extend(struct.pack('<iI', sec, nanosec))
    put_string(frame_id)
    for (name, code), value in zip(fields, values):
        if code == 'string':
            put_string(str(value))
        else:
            align(struct.calcsize(code))
            offsets[name] = len(out)
            out.extend(struct.pack('<' + code, value))
    return bytes(out), offsets


def encode_stamped(fields: Sequence[tuple[str, str]], frame_id: str, sec: int, nanosec: int,
                   values: Sequence[object]) -> bytes:
    """CDR (little endian) of ``std_msgs/Header header`` followed by ``fields``.

    values: one per field (str for 'string', a number otherwise). The padding
    bytes are zero; rclpy's serializer may leave other values there, which no
    reader looks at.
    """
    return _encode_with_offsets(fields, frame_id, sec, nanosec, values)[0]


class StampedTemplate:
    """The bytes of one stamped message with empty string fields, numbers packed in place.

    For messages sent often from one frame_id (a participant's PROGRESS
    acknowledgements, the coordinator's permits): :meth:`pack` writes the stamp
    and the numeric fields into a preallocated buffer, the same bytes as
    :func:`encode_stamped` with every string field ''.
    """

    def __init__(self, fields: Sequence[tuple[str, str]], frame_id: str) -> None:
        values = ['' if code == 'string' else 0 for _, code in fields]
        data, offsets = _encode_with_offsets(fields, frame_id, 0, 0, values)
        self.template = bytearray(data)
        self._numeric = [(struct.Struct('<' + code), offsets[name])
                         for name, code in fields if code != 'string']

    def pack(self, sec: int, nanosec: int, numbers: Sequence[object]) -> bytes:
        """The message stamped (sec, nanosec) with the numeric fields ``numbers``, in order."""
        _STAMP.pack_into(self.template, 4, sec, nanosec)
        for (packer, offset), value in zip(self._numeric, numbers):
            packer.pack_into(self.template, offset, value)
        return bytes(self.template)


_STAMP = struct.Struct('<iI')
_CLOCK = struct.Struct('<4siI')


def clock_cdr(sec: int, nanosec: int) -> bytes:
    """CDR (little endian) of ``rosgraph_msgs/Clock``, i.e. of one builtin_interfaces/Time."""
    return _CLOCK.pack(_ENCAPSULATION_LE, sec, nanosec)


def decode_stamped(fields: Sequence[tuple[str, str]], data: bytes) -> Stamped:
    """Inverse of :func:`encode_stamped` (either byte order); ValueError if malformed.

    The numeric fields up to the first string field after the frame_id are read
    with one precomputed struct per (fields, byte order, frame_id length): a
    participant decodes a few hundred acknowledgements and permits per run.
    """
    if len(data) < 16 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError('not a CDR message')
    endian = '<' if data[1] == 1 else '>'
    sec, nanosec, length = struct.unpack_from(endian + 'iII', data, 4)
    if length == 0 or 16 + length > len(data):
        raise ValueError('CDR string: bad length')
    frame_id = data[16:15 + length].decode('utf-8', 'replace')
    key = (fields, endian, length)
    plan = _DECODE_PLANS.get(key)
    if plan is None:
        plan = _DECODE_PLANS[key] = _decode_plan(fields, endian, 16 + length)
    leading, names, at, rest = plan
    if at > len(data):
        raise ValueError('CDR message too short')
    values = dict(zip(names, leading.unpack_from(data, 16 + length)))
    if rest:
        values.update(_decode_fields(rest, endian, data, at))
    return Stamped(frame_id, sec, nanosec, **values)


# (fields, byte order, frame_id length) -> _decode_plan(...); a handful per run.
_DECODE_PLANS: dict = {}


def _decode_plan(fields: Sequence[tuple[str, str]], endian: str, start: int
                 ) -> tuple[struct.Struct, tuple[str, ...], int, tuple]:
    """(struct of the leading numeric fields from ``start``, their names, the offset after
    them, the fields from the first string on)."""
    fmt, names, at = endian, [], start
    for i, (name, code) in enumerate(fields):
        if code == 'string':
            return struct.Struct(fmt), tuple(names), at, tuple(fields[i:])
        size = struct.calcsize(code)
        pad = -(at - 4) % size
        fmt += f'{pad}x{code}' if pad else code
        names.append(name)
        at += pad + size
    return struct.Struct(fmt), tuple(names), at, ()


def _decode_fields(fields: Sequence[tuple[str, str]], endian: str, data: bytes,
                   at: int) -> dict[str, object]:
    """The ``fields`` of a CDR message from offset ``at`` on (the general case)."""
    values: dict[str, object] = {}
    for name, code in fields:
        size = 4 if code == 'string' else struct.calcsize(code)
        at += -(at - 4) % size
        if at + size > len(data):
            raise ValueError('CDR message too short')
        value = struct.unpack_from(endian + ('I' if code == 'string' else code), data, at)[0]
        at += size
        if code == 'string':
            if value == 0 or at + value > len(data):
                raise ValueError('CDR string: bad length')
            value, at = data[at:at + value - 1].decode('utf-8', 'replace'), at + value
        values[name] = value
    return values


def header_of_cdr(data: bytes) -> tuple[int, int, str]:
    """(sec, nanosec, frame_id) of a serialized message whose first field is a std_msgs/Header.

    Reads the CDR bytes directly (a few microseconds, no deserialization).
    ValueError if the bytes are too short or not CDR.
    """
    if len(data) < 16:
        raise ValueError(f'CDR message too short ({len(data)} bytes)')
    endian = '<' if data[1] & 1 else '>'
    sec, nanosec, length = struct.unpack_from(endian + 'iII', data, 4)
    if length == 0 or 16 + length > len(data):
        raise ValueError('CDR header: bad frame_id length')
    return sec, nanosec, data[16:16 + length - 1].decode('utf-8', 'replace')
