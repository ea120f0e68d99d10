"""The layout of a message: its bytes with the numbers at fixed offsets; encoding and decoding.

Messages of one spec (:data:`~fes_sim.wire.primitives.Fields`) whose strings
and array lengths are the same have every number at the same byte offset:
they share a *layout*. A :class:`MessageLayout` is built from the spec and
those constant parts. It holds the message's bytes (``template``) with
writable numpy views of its numbers, which the nodes fill and publish
(:meth:`MessageLayout.view`, :meth:`MessageLayout.block`,
:meth:`MessageLayout.pack`, :meth:`MessageLayout.encode`); it tells whether
a payload has that layout (padding masked) and reads its numbers in place,
one message (:meth:`MessageLayout.matches`, :meth:`MessageLayout.read_stamped`)
or many stacked ones at once (:meth:`MessageLayout.match_rows`,
:meth:`MessageLayout.decode_rows`, used by the recording reader).

Every message fes_sim writes is a layout filled in: :func:`encode_message`
encodes any one message of a spec through its layout. Every payload is
decoded by walking it (:func:`decode_message`, either byte order), or, once
its layout is known (:func:`layout_of`), read in place. Callers check a
layout once against ``rclpy.serialization.serialize_message``
(:meth:`MessageLayout.verify`).

Pure Python and numpy; never imports rclpy.
"""

import struct
from typing import Mapping, Optional, Sequence

import numpy as np

from fes_sim.wire.primitives import (ENCAPSULATION, field_names, Fields, FLOAT64, FLOATS,
                                     HEADER_BYTES, Payload, read_values, SCALARS, SIZES, STRING,
                                     STRINGS, Writer)

_STAMP = struct.Struct('<iI')


def _padding_mask(size: int, padding: Sequence[tuple[int, int]]) -> np.ndarray:
    """0xff for every byte of a message of ``size`` bytes, 0 for its ``padding`` [a, b) ranges."""
    mask = np.full(size, 0xff, dtype=np.uint8)
    for a, b in padding:
        mask[a:b] = 0
    return mask


class MessageLayout:
    """The bytes of a message of ``fields`` whose constant parts are ``constants``.

    constants: field -> value of every STRING (str) and STRINGS (tuple of
    str) field, the length of every FLOATS field, and the value of any number
    that is constant too (it is then part of the layout, like a sequence
    count); missing strings are empty, missing lengths 0. The other numbers
    are zero in ``template`` and are what messages of this layout vary in.
    what: the message, as errors name it.

    offsets / lengths: float64[] field -> byte offset of its first element /
    its element count; scalar_offsets: varying number -> byte offset, in
    message order.
    """

    def __init__(self, fields: Fields, constants: Optional[Mapping[str, object]] = None,
                 what: str = 'layout') -> None:
        constants = {} if constants is None else constants
        writer = Writer(what)
        self.what = what
        self.fields: Fields = tuple(fields)
        self.constants: dict[str, object] = {}
        self.kinds: dict[str, str] = {}
        self.scalar_offsets: dict[str, int] = {}
        self.offsets: dict[str, int] = {}
        self.lengths: dict[str, int] = {}
        self._varying: list[tuple[int, int]] = []   # [a, b) of the numbers messages vary in
        self._counts: list[tuple[int, int]] = []    # (offset, value) of each float64[] count
        # Consecutive varying numbers, packed with one struct: [fmt, offset, end, count].
        runs: list[list] = []
        follows_number = False
        for field, kind in self.fields:
            self.kinds[field] = kind
            if kind in SCALARS:
                if field in constants:
                    self.constants[field] = constants[field]
                    writer.scalar(field, kind, constants[field])
                    follows_number = False
                    continue
                at = writer.scalar(field, kind, 0)
                self.scalar_offsets[field] = at
                self._varying.append((at, at + SIZES[kind]))
                code = SCALARS[kind][0]
                if follows_number:
                    run = runs[-1]
                    run[0] += f'{at - run[2]}x{code}' if at > run[2] else code
                    run[2], run[3] = at + SIZES[kind], run[3] + 1
                else:
                    runs.append(['<' + code, at, at + SIZES[kind], 1])
                follows_number = True
                continue
            follows_number = False
            if kind == STRING:
                text = self.constants[field] = constants.get(field, '')
                writer.string(field, text)
            elif kind == STRINGS:
                items = self.constants[field] = tuple(constants.get(field, ()))
                writer.strings(field, items)
            elif kind == FLOATS:
                n = self.constants[field] = int(constants.get(field, 0))
                if n < 0:
                    raise ValueError(f'{what}: field {field} has a negative length')
                count_at, at = writer.floats(field, n)
                self._counts.append((count_at, n))
                self.offsets[field], self.lengths[field] = at, n
                self._varying.append((at, at + 8 * n))
            else:
                raise ValueError(f'{what}: field {field}: unsupported kind {kind!r}')
        self.template = writer.out
        self.size = len(writer.out)
        self.padding = writer.padding   # [a, b) byte ranges of alignment padding
        self._packers = [(struct.Struct(fmt), at, count) for fmt, at, _, count in runs]
        stamp = self.scalar_offsets.get('header.stamp.sec')
        self.stamp_offset: Optional[int] = (
            stamp if stamp is not None and self.scalar_offsets.get(
                'header.stamp.nanosec') == stamp + 4 else None)
        self._blocks: dict[tuple[str, ...], tuple] = {}   # fields -> (shape, offset, strides)
        self._runs: Optional[list[tuple[int, bytes]]] = None   # set by _set_checks

    def _set_checks(self) -> None:
        """Prepare :meth:`matches` and :meth:`match_rows` (on their first call)."""
        # Byte classes: what defines the layout (compared), what does not (padding, numbers).
        size = self.size
        constant = _padding_mask(size, self.padding).astype(bool)
        for a, b in self._varying:
            constant[a:b] = False
        template = np.frombuffer(bytes(self.template), dtype=np.uint8)
        # Stacked rows: every defining byte but the encapsulation options (bytes 2-3).
        rows = constant.copy()
        rows[2:HEADER_BYTES] = False
        self._row_index = np.flatnonzero(rows).astype(np.intp)
        self._row_bytes = template[self._row_index].copy()
        # One payload: the encapsulation, then runs of defining bytes (padding inside a run
        # compared too, as serializers mostly leave it zero; on a mismatch the masked
        # comparison decides), and the float64[] counts with one unpack.
        self._index = np.flatnonzero(constant).astype(np.intp)
        self._bytes = template[self._index].copy()
        in_run = np.ones(size, dtype=bool)
        for a, b in self._varying:
            in_run[a:b] = False
        for at, _ in self._counts:
            in_run[at:at + 4] = False
        in_run[:HEADER_BYTES] = False
        runs = []
        edges = np.flatnonzero(np.diff(np.concatenate(([0], in_run.astype(np.int8), [0]))))
        for a, b in zip(edges[::2], edges[1::2]):
            inside = np.flatnonzero(constant[a:b])
            if inside.size:       # trimmed of padding at either end
                a, b = a + int(inside[0]), a + int(inside[-1]) + 1
                runs.append((int(a), bytes(self.template[a:b])))
        counts = self._counts
        self._counts_at = counts[0][0] if counts else 0
        count_format, position = '<', self._counts_at
        for offset, _ in counts:
            count_format += f'{offset - position}xI' if offset > position else 'I'
            position = offset + 4
        self._count_struct = struct.Struct(count_format) if counts else None
        self._count_values = tuple(n for _, n in counts)
        self._runs = runs

    # -- the constant parts ---------------------------------------------------

    @property
    def strings(self) -> dict:
        """STRING and STRINGS field -> value, as in every message of this layout."""
        return {f: v for f, v in self.constants.items() if self.kinds[f] in (STRING, STRINGS)}

    @property
    def frame_id(self) -> Optional[str]:
        """Header frame_id of every message of this layout (None without a Header)."""
        value = self.constants.get('header.frame_id')
        return None if value is None else str(value)

    # -- one message: fill and publish ----------------------------------------

    def pack(self, numbers: Sequence[object]) -> bytes:
        """Return the message with the varying numbers ``numbers``, in message order.

        For a message with a std_msgs/Header these start with the stamp (sec,
        nanosec). The arrays are as last filled in. ValueError naming the
        field of a number that does not fit its kind.
        """
        if len(numbers) != len(self.scalar_offsets):
            raise ValueError(f'{self.what}: {len(numbers)} numbers for the '
                             f'{len(self.scalar_offsets)} of {list(self.scalar_offsets)}')
        template, packers = self.template, self._packers
        try:
            if len(packers) == 1:
                packers[0][0].pack_into(template, packers[0][1], *numbers)
            else:
                first = 0
                for packer, offset, count in packers:
                    packer.pack_into(template, offset, *numbers[first:first + count])
                    first += count
        except struct.error:
            self._name_misfit(dict(zip(self.scalar_offsets, numbers)))
            raise
        return bytes(template)

    def encode(self, values: Mapping[str, object]) -> bytes:
        """Return the message with the varying numbers and the arrays of ``values``.

        values: field -> number or float64 values (as :func:`decode_message`
        returns), missing ones 0; the strings and array lengths are the
        layout's. ValueError naming a field that does not fit.
        """
        numbers = [values.get(f) for f in self.scalar_offsets]
        self.pack([0 if v is None else v for v in numbers])
        for field, n in self.lengths.items():
            value = values.get(field)
            data = np.asarray(() if value is None else value, dtype=np.float64).reshape(-1)
            if data.size != n:
                raise ValueError(f'{self.what}: field {field}: {data.size} values for a '
                                 f'layout of {n}')
            self.view(field)[:] = data
        return bytes(self.template)

    def _name_misfit(self, numbers: Mapping[str, object]) -> None:
        """Raise ValueError naming the first of ``numbers`` that its kind does not hold."""
        for field, value in numbers.items():
            try:
                struct.pack('<' + SCALARS[self.kinds[field]][0], value)
            except struct.error as err:
                raise ValueError(f'{self.what}: field {field}: {value!r} does not fit '
                                 f'({err})') from None

    def view(self, field: str) -> np.ndarray:
        """Writable float64 view of float64[] ``field`` in the template."""
        return np.frombuffer(self.template, dtype=np.float64, count=self.lengths[field],
                             offset=self.offsets[field])

    def block(self, fields: Sequence[str]) -> np.ndarray:
        """Writable (len(fields), n) float64 view of consecutive ``fields`` of one length n.

        The arrays of such fields lie at a regular stride in the buffer (each
        one's element count and padding in between), so one view spans them:
        a single copy fills them all. ValueError if they are not so.
        """
        return self._block(self.template, fields)

    def scratch_view(self, field: str) -> np.ndarray:
        """Return :meth:`view` of a copy of the template (for a warm-up, as scratch_block)."""
        return np.frombuffer(bytearray(self.template), dtype=np.float64,
                             count=self.lengths[field], offset=self.offsets[field])

    def scratch_block(self, fields: Sequence[str]) -> np.ndarray:
        """Return :meth:`block` of a copy of the template.

        An array of the same kind (strides, alignment), for a warm-up of
        compiled code that writes blocks.
        """
        return self._block(bytearray(self.template), fields)

    def read_block(self, data: Payload, fields: Sequence[str]) -> np.ndarray:
        """Read-only :meth:`block` view of ``fields`` in a matching message."""
        return self._block(data, fields)

    def _block(self, buffer: Payload, fields: Sequence[str]) -> np.ndarray:
        fields = fields if type(fields) is tuple else tuple(fields)
        geometry = self._blocks.get(fields)
        if geometry is None:
            offsets = [self.offsets[f] for f in fields]
            n = self.lengths[fields[0]]
            stride = offsets[1] - offsets[0] if len(offsets) > 1 else 8 * n
            if stride < 8 * n or any(self.lengths[f] != n for f in fields) or \
                    any(b - a != stride for a, b in zip(offsets, offsets[1:])):
                raise ValueError(f'{self.what}: fields {list(fields)} are not one regular block')
            geometry = self._blocks[fields] = ((len(fields), n), offsets[0], (stride, 8))
        shape, offset, strides = geometry
        # A view of the buffer (writable if the buffer is); it keeps the buffer alive.
        return np.ndarray(shape, np.float64, buffer, offset, strides)

    def set_stamp(self, sec: int, nanosec: int) -> None:
        """Write the header stamp (sec, nanosec) into the template."""
        if self.stamp_offset is None:
            raise ValueError(f'{self.what}: the message has no std_msgs/Header stamp')
        _STAMP.pack_into(self.template, self.stamp_offset, sec, nanosec)

    def stamped(self, sec: int, nanosec: int) -> bytes:
        """Return the message (the template as filled in) with the stamp (sec, nanosec)."""
        if self.stamp_offset is None:
            raise ValueError(f'{self.what}: the message has no std_msgs/Header stamp')
        _STAMP.pack_into(self.template, self.stamp_offset, sec, nanosec)
        return bytes(self.template)

    # -- one message: match and read in place ---------------------------------

    def matches(self, data: bytes) -> bool:
        """Whether serialized ``data`` has this layout (its constant parts; padding aside)."""
        if len(data) != self.size or not data.startswith(ENCAPSULATION):
            return False
        runs = self._runs
        if runs is None:
            self._set_checks()
            runs = self._runs
        for start, run in runs:
            # startswith at an offset compares in place (no copy of the names).
            if not data.startswith(run, start):
                if not np.array_equal(np.frombuffer(data, dtype=np.uint8)[self._index],
                                      self._bytes):
                    return False
                break
        return self._count_struct is None or \
            self._count_struct.unpack_from(data, self._counts_at) == self._count_values

    def read_stamped(self, data: bytes, fields: Sequence[str]
                     ) -> Optional[tuple[int, int, np.ndarray]]:
        """Read the stamp and a block of a message with this layout.

        Returns (sec, nanosec, :meth:`read_block` of ``fields``); None if the
        message has another layout (:meth:`matches`).
        """
        if self.stamp_offset is None:
            raise ValueError(f'{self.what}: the message has no std_msgs/Header stamp')
        if not self.matches(data):
            return None
        sec, nanosec = _STAMP.unpack_from(data, self.stamp_offset)
        return sec, nanosec, self._block(data, fields)

    def read(self, data: Payload, field: str) -> np.ndarray:
        """Read-only float64 view of float64[] ``field`` in a matching message."""
        return np.frombuffer(data, dtype=np.float64, count=self.lengths[field],
                             offset=self.offsets[field])

    def same_content(self, ours: bytes, theirs: bytes) -> bool:
        """Whether two messages of this layout's size agree in every byte but the padding."""
        mask = _padding_mask(self.size, self.padding)
        return np.array_equal(np.frombuffer(ours, dtype=np.uint8, count=self.size) & mask,
                              np.frombuffer(theirs, dtype=np.uint8, count=self.size) & mask)

    def verify(self, serialized: bytes, values: Mapping[str, Sequence[float]],
               stamp: tuple[int, int]) -> Optional[str]:
        """Compare with a serializer's output of the same message; None if equal, else why.

        values: float64[] field -> its values. ``rclpy.serialization.serialize_message``
        may leave a few bytes after the content (8 after an empty array, seen here),
        which a typed publish does not send: those are not compared, and the layout
        keeps the content's size.
        """
        size = self.size
        if not size <= len(serialized) < size + 16:
            return f'layout of {size} bytes, serializer output of {len(serialized)}'
        probe = MessageLayout(self.fields, self.constants, self.what)
        probe.set_stamp(*stamp)
        for field, data in values.items():
            probe.view(field)[:] = data
        if not self.same_content(bytes(probe.template), serialized):
            return 'layout differs from the serializer output'
        return None

    # -- many stacked messages: the recording reader ----------------------------

    def match_rows(self, rows: np.ndarray) -> np.ndarray:
        """Which of ``rows`` (n, length) uint8 payloads have this layout: (n,) bool.

        Bytes after the layout's size (a serializer's slack) are not compared.
        """
        if self._runs is None:
            self._set_checks()
        if rows.shape[1] < self.size:
            return np.zeros(rows.shape[0], dtype=bool)
        if self._row_index.size == 0:
            return np.ones(rows.shape[0], dtype=bool)
        return np.all(rows[:, self._row_index] == self._row_bytes, axis=1)

    def decode_rows(self, rows: np.ndarray, copy: bool = True) -> tuple[dict, dict]:
        """Numbers of ``rows`` (n, length) uint8 that match: (scalars, arrays).

        scalars: varying number -> (n,) int64 (float64 for FLOAT64); arrays:
        float64[] field -> (n, count) float64, copies, or with ``copy=False``
        views of ``rows`` (possibly unaligned) to be copied by the caller before
        ``rows``' buffer goes away.
        """
        n = rows.shape[0]
        scalars = {}
        for field, offset in self.scalar_offsets.items():
            kind = self.kinds[field]
            raw = rows[:, offset:offset + SIZES[kind]].view(SCALARS[kind][1]).reshape(n)
            scalars[field] = raw.astype(np.float64 if kind == FLOAT64 else np.int64)
        arrays = {}
        for field, offset in self.offsets.items():
            count = self.lengths[field]
            if count == 0:
                arrays[field] = np.empty((n, 0))
            else:
                view = rows[:, offset:offset + 8 * count].view('<f8')
                arrays[field] = np.array(view, order='C') if copy else view
        return scalars, arrays


def encode_message(values: Mapping[str, object], fields: Fields, what: str = 'message') -> bytes:
    """Serialize ``values`` (field -> value, as :func:`decode_message` returns) to CDR.

    The bytes rclpy's serialize_message gives for the same message, except
    that padding is zero and nothing follows the last field: the
    :class:`MessageLayout` of the message's strings and array lengths, filled
    in. Missing fields are zero / empty. Raises ValueError naming a field
    that does not fit.
    """
    constants = {}
    for field, kind in fields:
        value = values.get(field)
        if value is None:
            continue
        if kind == STRING:
            constants[field] = value
        elif kind == STRINGS:
            constants[field] = tuple(value)
        elif kind == FLOATS:
            constants[field] = np.size(value)
    key = (fields, what, tuple(constants.items()))
    try:
        layout = _ENCODE_LAYOUTS.get(key)
    except TypeError:         # not a string where one belongs: the layout names the field
        return MessageLayout(fields, constants, what).encode(values)
    if layout is None:
        if len(_ENCODE_LAYOUTS) >= _MAX_ENCODE_LAYOUTS:
            _ENCODE_LAYOUTS.clear()
        layout = _ENCODE_LAYOUTS[key] = MessageLayout(fields, constants, what)
    return layout.encode(values)


# (fields, what, constant parts) -> the MessageLayout encode_message fills: messages of a
# topic mostly share one.
_ENCODE_LAYOUTS: dict = {}
_MAX_ENCODE_LAYOUTS = 64


def decode_message(payload: Payload, fields: Fields, what: str = 'message',
                   unicode_errors: str = 'strict') -> dict:
    """Decode one payload (either byte order): field -> int, float, str, tuple of str, array.

    ``fields`` may be the first fields of the message only: the bytes after
    them are not read. Strings that are not UTF-8 are a ValueError, or
    decoded with ``unicode_errors`` (``replace``). Raises ValueError (naming
    ``what`` and the field) on a malformed payload.
    """
    data = payload if isinstance(payload, bytes) else bytes(payload)
    values = read_values(data, fields, what, unicode_errors)
    return dict(zip(field_names(fields), values))


def layout_of(payload: Payload, fields: Fields, what: str = 'message'
              ) -> Optional[MessageLayout]:
    """Read the :class:`MessageLayout` of one payload of a message with ``fields``.

    None for a big-endian payload (a layout is little endian: such payloads
    are decoded one by one, :func:`decode_message`). Raises ValueError
    (naming ``what`` and the field) on a malformed payload.
    """
    values = decode_message(payload, fields, what)
    if payload[1] != ENCAPSULATION[1]:
        return None
    constants = {f: len(values[f]) if kind == FLOATS else values[f]
                 for f, kind in fields if kind in (STRING, STRINGS, FLOATS)}
    return MessageLayout(fields, constants)
