"""CDR primitives: the field kinds, alignment, and how one message is written and walked.

Encoding (what rmw_fastrtps writes in Jazzy: Fast CDR, plain XCDR1): a 4-byte
encapsulation header ``00 01 <options>`` (little endian; ``00 00`` is big
endian); every primitive is aligned to its size relative to the end of that
header (:func:`align`); a string is a uint32 length (bytes including the
terminating NUL), the bytes and the NUL; a sequence is a uint32 element count
followed by the elements, and a non-empty float64 sequence is aligned to 8.
Padding and any bytes after the last field are not specified (Fast CDR leaves
them as they were in its buffer), so they are never compared.

A message is described by its :data:`Fields`: (name, kind) pairs in message
order, the kinds :data:`INT32`, :data:`UINT32`, :data:`UINT8`,
:data:`UINT64`, :data:`FLOAT64`, :data:`STRING`, :data:`STRINGS` (string[])
and :data:`FLOATS` (float64[]), in any order.

:class:`Writer` appends fields to a little-endian message (the layouts of
:mod:`fes_sim.wire.layout` are built with it); :func:`read_values` reads
the fields of a payload of either byte order, with :class:`Reader` for the
elements of sequences (every decoder of :mod:`fes_sim.wire` reads with it).

Pure Python and numpy; never imports rclpy.
"""

import struct
from typing import Optional, Sequence, Union

import numpy as np

# Field kinds, as in the .msg files.
INT32 = 'int32'
UINT32 = 'uint32'
UINT8 = 'uint8'
UINT64 = 'uint64'
FLOAT64 = 'float64'
STRING = 'string'
STRINGS = 'string[]'
FLOATS = 'float64[]'

# A message's fields: (name, kind) in message order; nested fields by dotted name.
Fields = tuple[tuple[str, str], ...]

Payload = Union[bytes, bytearray, memoryview, np.ndarray]
Value = Union[int, float, str, tuple, np.ndarray]

# kind -> (struct code, little-endian numpy dtype) of the fixed-size kinds.
SCALARS = {INT32: ('i', '<i4'), UINT32: ('I', '<u4'), UINT8: ('B', 'u1'),
           UINT64: ('Q', '<u8'), FLOAT64: ('d', '<f8')}
SIZES = {kind: struct.calcsize(code) for kind, (code, _) in SCALARS.items()}
# (byte order, kind) -> struct of one number.
_STRUCTS = {(endian, kind): struct.Struct(endian + code)
            for endian in '<>' for kind, (code, _) in SCALARS.items()}

ENCAPSULATION = b'\x00\x01\x00\x00'   # plain CDR, little endian, no options
HEADER_BYTES = len(ENCAPSULATION)


def align(pos: int, size: int) -> int:
    """Offset ``pos`` of a message rounded up to a multiple of ``size`` from the header's end."""
    return pos + (-(pos - HEADER_BYTES) % size)


def byte_order(data: Payload, what: str = 'message') -> str:
    """Return the struct byte order (``<`` or ``>``) of a plain CDR payload.

    ValueError, naming ``what``, if it is shorter than the encapsulation
    header or not plain CDR (``00 01`` little endian, ``00 00`` big endian).
    """
    if len(data) < HEADER_BYTES:
        raise ValueError(f'{what}: {len(data)} bytes, shorter than the CDR header')
    if data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f'{what}: CDR encapsulation {bytes(data[:2]).hex()} is not plain '
                         f'CDR (0001 little endian, 0000 big endian)')
    return '<' if data[1] == 1 else '>'


class Writer:
    """A little-endian message being serialized, with the padding it inserts.

    what: the message, as errors name it. Every method raises ValueError
    naming the field for a value that does not fit its kind.
    """

    def __init__(self, what: str = 'message') -> None:
        self.out = bytearray(ENCAPSULATION)
        self.padding: list[tuple[int, int]] = []    # [a, b) byte ranges of alignment padding
        self.what = what

    def align(self, size: int) -> None:
        pad = align(len(self.out), size) - len(self.out)
        if pad:
            self.padding.append((len(self.out), len(self.out) + pad))
            self.out.extend(bytes(pad))

    def scalar(self, field: str, kind: str, value: object) -> int:
        """Append one number of ``kind``; return its offset."""
        self.align(SIZES[kind])
        at = len(self.out)
        try:
            self.out.extend(_STRUCTS['<', kind].pack(value))
        except struct.error as err:
            raise ValueError(f'{self.what}: field {field}: {value!r} does not fit '
                             f'({err})') from None
        return at

    def string(self, field: str, text: object) -> None:
        if not isinstance(text, str):
            raise ValueError(f'{self.what}: field {field}: expected a string, got {text!r}')
        raw = text.encode('utf-8') + b'\x00'
        self.scalar(field, UINT32, len(raw))
        self.out.extend(raw)

    def strings(self, field: str, items: Sequence[str]) -> None:
        self.scalar(field, UINT32, len(items))
        for i, item in enumerate(items):
            self.string(f'{field}[{i}]', item)

    def floats(self, field: str, count: int) -> tuple[int, int]:
        """Append a float64[] of ``count`` zeros; return the offsets of its count and data."""
        count_at = self.scalar(field, UINT32, count)
        if count:      # the serializer aligns no element of an empty array
            self.align(8)
        at = len(self.out)
        self.out.extend(bytes(8 * count))
        return count_at, at


class Reader:
    """Walk one payload field by field from ``pos`` (either byte order, from its encapsulation).

    what: the message, as errors name it; unicode_errors: how strings that
    are not UTF-8 decode (``strict``: ValueError). Every method raises
    ValueError naming the field for a payload that is cut short or malformed.
    :func:`read_values` walks whole specs; this reads the elements of
    sequences and tells where a payload is cut short.
    """

    __slots__ = ('data', 'what', 'endian', 'pos', 'unicode_errors')

    def __init__(self, data: bytes, what: str = 'message', unicode_errors: str = 'strict',
                 pos: int = HEADER_BYTES) -> None:
        self.endian = byte_order(data, what)
        self.data, self.what, self.pos = data, what, pos
        self.unicode_errors = unicode_errors

    def _need(self, field: str, size: int) -> None:
        if self.pos + size > len(self.data):
            raise ValueError(f'{self.what}: field {field}: truncated at byte {self.pos} '
                             f'of {len(self.data)}')

    def scalar(self, field: str, kind: str) -> object:
        size = SIZES[kind]
        self.pos = pos = align(self.pos, size)
        if pos + size > len(self.data):
            self._need(field, size)
        self.pos = pos + size
        return _STRUCTS[self.endian, kind].unpack_from(self.data, pos)[0]

    def string(self, field: str) -> str:
        return self.characters(field, self.scalar(field, UINT32))

    def characters(self, field: str, length: int) -> str:
        """Read the bytes of a string whose ``length`` (with its NUL) was read."""
        if length == 0:
            raise ValueError(f'{self.what}: field {field}: string length 0 (no NUL)')
        pos = self.pos
        if pos + length > len(self.data):
            self._need(field, length)
        raw = self.data[pos:pos + length]
        if raw[-1] != 0:
            raise ValueError(f'{self.what}: field {field}: string is not NUL-terminated')
        self.pos = pos + length
        try:
            return raw[:-1].decode('utf-8', self.unicode_errors)
        except UnicodeDecodeError as err:
            raise ValueError(f'{self.what}: field {field}: not UTF-8 ({err})') from None

    def field(self, field: str, kind: str) -> Value:
        if kind in SIZES:
            return self.scalar(field, kind)
        if kind not in (STRING, STRINGS, FLOATS):
            raise ValueError(f'{self.what}: field {field}: unsupported kind {kind!r}')
        return self.elements(field, kind, self.scalar(field, UINT32))

    def elements(self, field: str, kind: str, count: int) -> Value:
        """Read a string, string[] or float64[] whose length or ``count`` was read."""
        if kind == STRING:
            return self.characters(field, count)
        if kind == STRINGS:
            if count > len(self.data):
                raise ValueError(f'{self.what}: field {field}: {count} strings in '
                                 f'{len(self.data)} bytes')
            return tuple(self.string(f'{field}[{i}]') for i in range(count))
        if count:
            self.pos = align(self.pos, 8)
        self._need(field, 8 * count)
        values = np.frombuffer(self.data, self.endian + 'f8', count, self.pos)
        self.pos += 8 * count
        return values.astype(np.float64)


def read_values(data: bytes, fields: Fields, what: str = 'message',
                unicode_errors: str = 'strict') -> list:
    """Read ``fields`` from the start of payload ``data``: their values, in message order.

    Either byte order (the encapsulation's). ``fields`` may be the first
    fields of the message only. Each run of numbers, with the length or count
    of the string or sequence after it, is read with one struct, planned once
    per (fields, position mod 8, byte order). ValueError, naming ``what`` and
    the field, for a payload that is not plain CDR, is cut short or is
    malformed.
    """
    if len(data) < HEADER_BYTES or data[0] != 0 or data[1] > 1:
        byte_order(data, what)
    big = data[1] == 0
    plan = _PLANS.get(fields)
    if plan is None:
        plan = _PLANS[fields] = _plan(fields, what)
    out: list = []
    pos, size = HEADER_BYTES, len(data)
    for names, kinds, structs, field, kind in plan[0]:
        key = (pos - HEADER_BYTES) % 8 + (8 if big else 0)
        packer = structs.get(key)
        if packer is None:
            packer = structs[key] = _scalar_run(kinds, key % 8, '>' if big else '<')
        end = pos + packer.size
        if end > size:
            _cut_short(data, what, pos, names, kinds, field)
        numbers = packer.unpack_from(data, pos)
        pos = end
        if kind is None:
            out.extend(numbers)
            continue
        out.extend(numbers[:-1])
        count = numbers[-1]
        end = pos + count
        if kind == STRING and count and end <= size and data[end - 1] == 0:
            try:
                out.append(data[pos:end - 1].decode('utf-8', unicode_errors))
                pos = end
                continue
            except UnicodeDecodeError:
                pass        # the Reader says so
        reader = Reader(data, what, unicode_errors, pos)
        out.append(reader.elements(field, kind, count))
        pos = reader.pos
    return out


def field_names(fields: Fields) -> tuple[str, ...]:
    """Return the names of ``fields``, in message order (the keys of :func:`read_values`)."""
    plan = _PLANS.get(fields)
    return plan[1] if plan is not None else tuple(field for field, _ in fields)


def _cut_short(data: bytes, what: str, pos: int, names: Sequence[str], kinds: Sequence[str],
               field: Optional[str]) -> None:
    """Raise the ValueError naming the field of a run of numbers that ``data`` cuts short.

    names, kinds: the run's numbers from ``pos``; field: the string or
    sequence whose length or count ends the run (None: none).
    """
    reader = Reader(data, what, 'strict', pos)
    for name, kind in zip(names, kinds):
        reader.scalar(name, kind)
    reader.scalar(str(field), UINT32)
    raise ValueError(f'{what}: truncated at byte {pos} of {len(data)}')


# fields -> _plan(fields); one per message spec in use.
_PLANS: dict = {}


def _plan(fields: Fields, what: str) -> tuple[list[tuple], tuple[str, ...]]:
    """Plan the walk of ``fields`` (of message ``what``): (steps, the field names).

    A step is (names, kinds, {}, field, kind): a run of numbers, then the
    string or sequence ``field`` of ``kind`` whose length or count (a uint32,
    last of ``kinds``) ends the run; None, None after the last numbers. The
    dict caches the run's struct per position mod 8 (+ 8 for big endian).
    """
    steps: list[tuple] = []
    names: list[str] = []
    kinds: list[str] = []
    for field, kind in fields:
        if kind in SIZES:
            names.append(field)
            kinds.append(kind)
        elif kind in (STRING, STRINGS, FLOATS):
            steps.append((tuple(names), tuple(kinds) + (UINT32,), {}, field, kind))
            names, kinds = [], []
        else:
            raise ValueError(f'{what}: field {field}: unsupported kind {kind!r}')
    if names:
        steps.append((tuple(names), tuple(kinds), {}, None, None))
    return steps, tuple(field for field, _ in fields)


def _scalar_run(kinds: Sequence[str], phase: int, endian: str) -> struct.Struct:
    """One struct of numbers of ``kinds`` from position ``phase`` (mod 8 from the header's end).

    With the padding before each number, as :func:`align` puts it.
    """
    fmt, at = endian, HEADER_BYTES + phase
    for kind in kinds:
        pad = align(at, SIZES[kind]) - at
        fmt += f'{pad}x{SCALARS[kind][0]}' if pad else SCALARS[kind][0]
        at += pad + SIZES[kind]
    return struct.Struct(fmt)
