"""CDR decoding of the fixed-layout messages fes_sim records, one by one or many at once.

Pure numpy; never imports rclpy.

Encoding (what rmw_fastrtps writes in Jazzy: Fast CDR, plain XCDR1, little
endian): a 4-byte encapsulation header ``00 01 <options>``; every primitive
is aligned to its size relative to the end of that header; a string is a
uint32 length (bytes including the terminating NUL), the bytes and the NUL; a
sequence is a uint32 element count followed by the elements, and a non-empty
float64 sequence is aligned to 8. Padding and any bytes after the last field
are not specified (Fast CDR leaves them as they were in its buffer), so they
are never compared.

Messages that share a *layout* (same length, same strings, same sequence
lengths) have every number at the same byte offset. :func:`layout_of` reads
that layout from one message; :meth:`Layout.matches` checks many messages
against it (comparing only the bytes that define it); :meth:`Layout.decode`
then reads every number of all of them with a few strided numpy copies.
:func:`decode_message` is the one-message fallback.
"""

from dataclasses import dataclass
import struct
from typing import Union

import numpy as np

from fes_sim.wire.fields import JOINT_SIGNALS, MUSCLE_SIGNALS, STIMULATION_SIGNALS

# Field kinds of the supported messages, in CDR order.
INT32 = 'int32'
UINT32 = 'uint32'
STRING = 'string'
STRINGS = 'string[]'
FLOATS = 'float64[]'

Fields = tuple[tuple[str, str], ...]

HEADER_FIELDS: Fields = (('header.stamp.sec', INT32), ('header.stamp.nanosec', UINT32),
                         ('header.frame_id', STRING))

MESSAGE_FIELDS: dict[str, Fields] = {
    'sensor_msgs/msg/JointState': HEADER_FIELDS + (('name', STRINGS),) + tuple(
        (name, FLOATS) for name in JOINT_SIGNALS),
    'fes_sim_msgs/msg/MuscleStates': HEADER_FIELDS + (('name', STRINGS),) + tuple(
        (name, FLOATS) for name in MUSCLE_SIGNALS),
    'fes_sim_msgs/msg/Stimulation': HEADER_FIELDS + (('channel', STRINGS),) + tuple(
        (name, FLOATS) for name in STIMULATION_SIGNALS),
    'rosgraph_msgs/msg/Clock': (('clock.sec', INT32), ('clock.nanosec', UINT32)),
}

_U32 = struct.Struct('<I')
_I32 = struct.Struct('<i')
_HEADER_BYTES = 4

Payload = Union[bytes, bytearray, memoryview, np.ndarray]
Value = Union[int, str, tuple, np.ndarray]


def _align(pos: int, size: int) -> int:
    """Align absolute offset ``pos`` to ``size`` relative to the end of the header."""
    rel = pos - _HEADER_BYTES
    return _HEADER_BYTES + ((rel + size - 1) // size) * size


@dataclass(frozen=True)
class Layout:
    """Byte layout shared by every message that matches it.

    length: payload length (bytes). check_index / check_bytes: positions and
    values of the bytes that define the layout (the encapsulation kind, string
    lengths and text, sequence counts). strings: the string fields' values.
    scalars: field -> byte offset of int32/uint32 fields. arrays: field ->
    (byte offset, count) of float64 sequences.
    """

    length: int
    check_index: np.ndarray
    check_bytes: np.ndarray
    strings: dict
    scalars: dict
    kinds: dict
    arrays: dict

    def matches(self, rows: np.ndarray) -> np.ndarray:
        """Which of ``rows`` (n, length) uint8 have this layout: (n,) bool."""
        if rows.shape[1] != self.length:
            return np.zeros(rows.shape[0], dtype=bool)
        if self.check_index.size == 0:
            return np.ones(rows.shape[0], dtype=bool)
        return np.all(rows[:, self.check_index] == self.check_bytes, axis=1)

    def decode(self, rows: np.ndarray, copy: bool = True) -> tuple[dict, dict]:
        """Numbers of ``rows`` (n, length) uint8 that match: (scalars, arrays).

        scalars: field -> (n,) int64; arrays: field -> (n, count) float64,
        copies, or with ``copy=False`` views of ``rows`` (possibly unaligned)
        to be copied by the caller before ``rows``' buffer goes away.
        """
        n = rows.shape[0]
        scalars = {}
        for field, offset in self.scalars.items():
            raw = rows[:, offset:offset + 4].view('<i4' if self.kinds[field] == INT32 else '<u4')
            scalars[field] = raw.reshape(n).astype(np.int64)
        arrays = {}
        for field, (offset, count) in self.arrays.items():
            if count == 0:
                arrays[field] = np.empty((n, 0))
            else:
                view = rows[:, offset:offset + 8 * count].view('<f8')
                arrays[field] = np.array(view, order='C') if copy else view
        return scalars, arrays


class _Parser:
    """Walk one payload field by field, recording values and the layout."""

    def __init__(self, payload: Payload, what: str) -> None:
        self.data = bytes(payload) if not isinstance(payload, bytes) else payload
        self.what = what
        self.check: list[tuple[int, int]] = [(0, 2)]
        if len(self.data) < _HEADER_BYTES:
            raise ValueError(f'{what}: {len(self.data)} bytes, shorter than the CDR header')
        if self.data[0] != 0 or self.data[1] != 1:
            kind = self.data[:2].hex()
            raise ValueError(f'{what}: CDR encapsulation {kind} is not plain little-endian CDR '
                             f'(0001)')
        self.pos = _HEADER_BYTES

    def _need(self, field: str, size: int) -> None:
        if self.pos + size > len(self.data):
            raise ValueError(f'{self.what}: field {field}: truncated at byte {self.pos} '
                             f'of {len(self.data)}')

    def u32(self, field: str, check: bool) -> int:
        self.pos = _align(self.pos, 4)
        self._need(field, 4)
        value = _U32.unpack_from(self.data, self.pos)[0]
        if check:
            self.check.append((self.pos, self.pos + 4))
        self.pos += 4
        return value

    def string(self, field: str) -> str:
        length = self.u32(field, check=True)
        if length == 0:
            raise ValueError(f'{self.what}: field {field}: string length 0 (no NUL)')
        self._need(field, length)
        raw = self.data[self.pos:self.pos + length]
        if raw[-1] != 0:
            raise ValueError(f'{self.what}: field {field}: string is not NUL-terminated')
        self.check.append((self.pos, self.pos + length))
        self.pos += length
        try:
            return raw[:-1].decode('utf-8')
        except UnicodeDecodeError as err:
            raise ValueError(f'{self.what}: field {field}: not UTF-8 ({err})') from None


def _walk(payload: Payload, fields: Fields, what: str, want_values: bool):
    parser = _Parser(payload, what)
    data = parser.data
    strings: dict = {}
    scalars: dict = {}
    kinds: dict = {}
    arrays: dict = {}
    values: dict = {}
    for field, kind in fields:
        if kind == INT32 or kind == UINT32:
            parser.pos = _align(parser.pos, 4)
            parser._need(field, 4)
            scalars[field] = parser.pos
            kinds[field] = kind
            if want_values:
                unpack = _I32 if kind == INT32 else _U32
                values[field] = unpack.unpack_from(data, parser.pos)[0]
            parser.pos += 4
        elif kind == STRING:
            strings[field] = parser.string(field)
            values[field] = strings[field]
        elif kind == STRINGS:
            count = parser.u32(field, check=True)
            if count > len(data):
                raise ValueError(f'{what}: field {field}: {count} strings in {len(data)} bytes')
            strings[field] = tuple(parser.string(f'{field}[{i}]') for i in range(count))
            values[field] = strings[field]
        elif kind == FLOATS:
            count = parser.u32(field, check=True)
            if count:
                parser.pos = _align(parser.pos, 8)
            parser._need(field, 8 * count)
            arrays[field] = (parser.pos, count)
            if want_values:
                values[field] = np.frombuffer(data, '<f8', count, parser.pos).astype(np.float64)
            parser.pos += 8 * count
        else:
            raise ValueError(f'{what}: field {field}: unsupported kind {kind!r}')
    return parser, strings, scalars, kinds, arrays, values


def layout_of(payload: Payload, fields: Fields, what: str = 'message') -> Layout:
    """Read the :class:`Layout` of one payload of a message with ``fields``.

    Raises ValueError (naming ``what`` and the field) on a malformed payload.
    """
    parser, strings, scalars, kinds, arrays, _ = _walk(payload, fields, what, False)
    index = np.concatenate([np.arange(a, b) for a, b in parser.check]).astype(np.intp)
    raw = np.frombuffer(parser.data, np.uint8)
    return Layout(len(parser.data), index, raw[index].copy(), strings, scalars, kinds, arrays)


def decode_message(payload: Payload, fields: Fields, what: str = 'message') -> dict:
    """Decode one payload: field -> int, str, tuple of str, or (count,) float64 array."""
    return _walk(payload, fields, what, True)[-1]


def encode_message(values: dict, fields: Fields, what: str = 'message') -> bytes:
    """Serialize ``values`` (field -> value, as :func:`decode_message` returns) to CDR.

    The bytes rclpy's serialize_message gives for the same message, except
    that padding is zero and nothing follows the last field. Missing fields
    are zero / empty. Raises ValueError naming a field that does not fit.
    """
    out = bytearray(b'\x00\x01\x00\x00')

    def pad(size: int) -> None:
        out.extend(b'\x00' * (_align(len(out), size) - len(out)))

    def put_u32(value: int) -> None:
        pad(4)
        out.extend(_U32.pack(value))

    def put_string(field: str, text: str) -> None:
        if not isinstance(text, str):
            raise ValueError(f'{what}: field {field}: expected a string, got {text!r}')
        raw = text.encode('utf-8') + b'\x00'
        put_u32(len(raw))
        out.extend(raw)

    for field, kind in fields:
        value = values.get(field)
        try:
            if kind == INT32:
                pad(4)
                out.extend(_I32.pack(int(value or 0)))
            elif kind == UINT32:
                put_u32(int(value or 0))
            elif kind == STRING:
                put_string(field, '' if value is None else value)
            elif kind == STRINGS:
                items = () if value is None else tuple(value)
                put_u32(len(items))
                for i, item in enumerate(items):
                    put_string(f'{field}[{i}]', item)
            elif kind == FLOATS:
                data = np.asarray(() if value is None else value, dtype='<f8').reshape(-1)
                put_u32(data.size)
                if data.size:
                    pad(8)
                    out.extend(data.tobytes())
            else:
                raise ValueError(f'{what}: field {field}: unsupported kind {kind!r}')
        except struct.error as err:
            raise ValueError(f'{what}: field {field}: {value!r} does not fit ({err})') from None
    return bytes(out)
