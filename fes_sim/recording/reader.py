"""Read a fes_sim (or rosbag2) MCAP recording into numpy arrays, without rclpy.

    rec = Recording.open('run.mcap')
    rec.topics                          # name -> TopicInfo (type, count, ...)
    js = rec.joint_states()             # the JointState topic: (n, n_joints) arrays
    ms = rec.muscle_states()            # (n, n_muscles) arrays of u, alpha, k_c, ...
    rec.stimulation(), rec.clock()
    rec.to_frames()                     # topic -> pandas DataFrame (pandas optional)

The file is scanned record by record, so a recording whose writer was killed
(no summary, a cut last chunk) reads up to its last complete chunk
(:attr:`Recording.complete` is then False). A file that is not MCAP raises
ValueError. Complete files are read through their message indexes; the
payloads of a topic are then decoded in bulk by :mod:`fes_sim.wire.bulk_cdr`:
messages sharing a layout (same length, names and array sizes) are decoded
with strided numpy copies, the others one by one.

Messages of a topic come in log-time order (file order among equal times),
as mcap's and rosbag2's readers give them. Times are int64 ns; ``t`` is the
header stamp in s (sim time).
"""

from dataclasses import dataclass, field
import heapq
import mmap
import os
from pathlib import Path
import struct
from typing import Any, Iterable, Iterator, Mapping, Optional, Union
import zlib

import numpy as np

from fes_sim.recording.writer import ROSBAG2_METADATA, SCENARIO_ATTACHMENT, SCENARIO_METADATA
from fes_sim.wire import bulk_cdr as cdr

MAGIC = b'\x89MCAP0\r\n'
JOINT_STATE = 'sensor_msgs/msg/JointState'
MUSCLE_STATES = 'fes_sim_msgs/msg/MuscleStates'
STIMULATION = 'fes_sim_msgs/msg/Stimulation'
CLOCK = 'rosgraph_msgs/msg/Clock'

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_ATTACHMENT, _OP_METADATA = 0x06, 0x07, 0x09, 0x0C
_RECORD = struct.Struct('<BQ')
_MESSAGE_HEAD = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
# Bytes of a Message record before its payload.
_MESSAGE_PREFIX = 1 + 8 + 2 + 4 + 8 + 8
# Fewer rows than this in a group are decoded one by one (numpy's per-call
# cost is larger than the per-message decoder's below it).
_BULK_MIN_ROWS = 8
# Distinct layouts tried per length and chunk before the rest goes one by one.
_MAX_LAYOUTS = 8

PathLike = Union[str, 'os.PathLike[str]']


class _Corrupt(Exception):
    """A record is malformed (raised inside the scan, reported as ValueError)."""


@dataclass(frozen=True)
class Attachment:
    """A file attached to the recording (e.g. ``scenario.yaml``)."""

    name: str
    media_type: str
    data: bytes
    log_time_ns: int
    create_time_ns: int


@dataclass(frozen=True)
class TopicInfo:
    """One topic (MCAP channel) of a recording.

    count: messages read (up to the last complete chunk of a cut file).
    start_ns / end_ns: log time of its first and last message (None if none).
    """

    name: str
    type: str  # noqa: A003 (the schema field and public API name)
    count: int
    channel_id: int
    message_encoding: str
    schema_encoding: str
    schema_text: str
    offered_qos_profiles: str
    type_hash: str
    start_ns: Optional[int]
    end_ns: Optional[int]

    @property
    def rate_hz(self) -> float:
        """Mean message rate (Hz) over its log-time span; 0 with fewer than two messages."""
        if self.count < 2 or self.start_ns is None or self.end_ns == self.start_ns:
            return 0.0
        return (self.count - 1) / ((self.end_ns - self.start_ns) * 1e-9)


@dataclass(frozen=True)
class RawMessage:
    """One message of any type: its topic, times (ns) and payload (CDR bytes)."""

    topic: str
    log_time_ns: int
    publish_time_ns: int
    payload: bytes


@dataclass(frozen=True)
class RawMessages:
    """Payloads (CDR bytes) of one topic with their times (ns)."""

    topic: str
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    payloads: list


class _Stamped:
    """Per-message times of a decoded topic with a std_msgs/Header (``stamp_ns``, ns)."""

    stamp_ns: np.ndarray

    @property
    def t(self) -> np.ndarray:
        """Header stamp (s), (n_msgs,) float64."""
        return self.stamp_ns * 1e-9

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


class _Columns(_Stamped):
    """A decoded topic with one column per name (``names``): JointState, MuscleStates."""

    topic: str
    names: tuple
    _noun = 'name'

    def index(self, name: str) -> int:
        """Column of ``name``; ValueError naming the topic's names otherwise."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f'{self.topic}: no {self._noun} {name!r}; {self._noun}s: '
                             f'{list(self.names)}') from None


@dataclass(frozen=True)
class JointStates(_Columns):
    """A ``sensor_msgs/msg/JointState`` topic; one row per message, one column per joint.

    stamp_ns: header stamp (ns, sim time); log_time_ns / publish_time_ns:
    receive and send time (ns). position (rad), velocity (rad/s), effort
    (N m): (n_msgs, n_joints) float64, NaN where a message left the array empty
    or did not name that joint (columns: every name of any message).
    """

    topic: str
    names: tuple
    frame_id: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    _noun = 'joint'


@dataclass(frozen=True)
class MuscleStates(_Columns):
    """A ``fes_sim_msgs/msg/MuscleStates`` topic; (n_msgs, n_muscles) float64 per signal.

    u (1/s), alpha (1), k_c (N/m), f_c (N), eps_c (1), eps (1), length (m),
    force (N), as in the message definition; times as in :class:`JointStates`.
    A run with several muscle nodes has one message per node and step, each
    naming its own muscles: the other columns of its row are NaN.
    """

    topic: str
    names: tuple
    frame_id: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    u: np.ndarray
    alpha: np.ndarray
    k_c: np.ndarray
    f_c: np.ndarray
    eps_c: np.ndarray
    eps: np.ndarray
    length: np.ndarray
    force: np.ndarray
    _noun = 'muscle'

    def signal(self, key: str) -> np.ndarray:
        """Signal ``key`` (one of cdr.MUSCLE_SIGNALS), (n_msgs, n_muscles)."""
        if key not in cdr.MUSCLE_SIGNALS:
            raise ValueError(f'{self.topic}: no muscle signal {key!r}; signals: '
                             f'{list(cdr.MUSCLE_SIGNALS)}')
        return getattr(self, key)


@dataclass(frozen=True)
class Stimulation(_Stamped):
    """A ``fes_sim_msgs/msg/Stimulation`` topic: a variable set of channels per message.

    channels[i], pulse_width[i] (s), intensity[i] (A), frequency[i] (Hz):
    the channels named by message i and their settings, as sent: a message
    whose arrays do not have one value per channel (which the muscles reject
    whole) is kept as it is.
    """

    topic: str
    stamp_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    channels: tuple
    pulse_width: tuple
    intensity: tuple
    frequency: tuple

    def table(self) -> dict:
        """Tidy long table, one row per (message, channel): column name -> (n_rows,) array.

        Columns: message (index), t (s), log_time_ns, publish_time_ns, channel,
        pulse_width (s), intensity (A), frequency (Hz). A message naming no
        channel (every setting unchanged) is one row with channel '' and NaN
        settings, so that every message is in the table; a setting missing for
        a channel (arrays shorter than the channels) is NaN, and values beyond
        the channels are left out.
        """
        counts = np.array([max(len(c), 1) for c in self.channels], dtype=np.int64)
        message = np.repeat(np.arange(len(self), dtype=np.int64), counts)

        def flat(values: tuple) -> np.ndarray:
            parts = [np.full(n, np.nan) for n in counts]
            for part, v, names in zip(parts, values, self.channels):
                m = min(len(v), len(names))
                part[:m] = v[:m]
            return (np.concatenate(parts) if parts else np.empty(0)).astype(np.float64)
        return {
            'message': message,
            't': self.t[message],
            'log_time_ns': self.log_time_ns[message],
            'publish_time_ns': self.publish_time_ns[message],
            'channel': np.array([c for names in self.channels for c in (names or ('',))],
                                dtype=object),
            'pulse_width': flat(self.pulse_width),
            'intensity': flat(self.intensity),
            'frequency': flat(self.frequency),
        }

    def held(self, channel: str, t: np.ndarray, key: str = 'frequency') -> np.ndarray:
        """Return setting ``key`` of ``channel`` in force at times ``t`` (s); 0 before the first.

        A setting holds from the log time of its message (the simulated time at
        which it reached the run: its stamp from a lockstep source, its arrival
        from a free-running one, whatever that stamped) until the next message
        naming the channel. A message whose arrays do not have one value per
        channel changes nothing (the muscles reject it whole).
        """
        if key not in cdr.STIMULATION_SIGNALS:
            raise ValueError(f'{self.topic}: no stimulation setting {key!r}; settings: '
                             f'{list(cdr.STIMULATION_SIGNALS)}')
        values = getattr(self, key)
        times, settings = [], []
        for i, names in enumerate(self.channels):
            if not len(self.pulse_width[i]) == len(self.intensity[i]) == \
                    len(self.frequency[i]) == len(names):
                continue
            for j, name in enumerate(names):
                if name == channel:
                    times.append(self.log_time_ns[i] * 1e-9)
                    settings.append(values[i][j])
        t = np.asarray(t, dtype=np.float64)
        if not times:
            return np.zeros_like(t)
        order = np.argsort(np.asarray(times), kind='stable')
        times_sorted = np.asarray(times)[order]
        settings_sorted = np.asarray(settings)[order]
        pos = np.searchsorted(times_sorted, t, side='right') - 1
        return np.where(pos >= 0, settings_sorted[np.clip(pos, 0, None)], 0.0)


@dataclass(frozen=True)
class Clock:
    """A ``rosgraph_msgs/msg/Clock`` topic: clock_ns (ns, sim time) per message."""

    topic: str
    clock_ns: np.ndarray
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray

    @property
    def t(self) -> np.ndarray:
        """Clock value (s), (n_msgs,) float64."""
        return self.clock_ns * 1e-9

    def __len__(self) -> int:
        return int(self.clock_ns.shape[0])


Decoded = Union[JointStates, MuscleStates, Stimulation, Clock]


@dataclass
class _Chunk:
    offset: int
    data_start: int
    data_length: int
    compression: str
    uncompressed_size: int
    crc: int
    index: Optional[dict] = None


@dataclass
class _Scan:
    profile: str = ''
    library: str = ''
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    chunks: list = field(default_factory=list)
    loose: list = field(default_factory=list)
    attachments: list = field(default_factory=list)
    metadata: list = field(default_factory=list)
    complete: bool = False
    stopped_at: int = 0


def _string(buf: Any, pos: int, end: int) -> tuple[str, int]:
    if pos + 4 > end:
        raise _Corrupt('string length past the record end')
    length = _U32.unpack_from(buf, pos)[0]
    pos += 4
    if pos + length > end:
        raise _Corrupt('string past the record end')
    return bytes(buf[pos:pos + length]).decode('utf-8', errors='replace'), pos + length


def _string_map(buf: Any, pos: int, end: int) -> tuple[dict, int]:
    if pos + 4 > end:
        raise _Corrupt('map length past the record end')
    length = _U32.unpack_from(buf, pos)[0]
    pos += 4
    stop = pos + length
    if stop > end:
        raise _Corrupt('map past the record end')
    result = {}
    while pos < stop:
        key, pos = _string(buf, pos, stop)
        value, pos = _string(buf, pos, stop)
        result[key] = value
    return result, stop


def _parse_schema(buf: Any, pos: int, end: int) -> tuple[int, tuple]:
    if pos + 2 > end:
        raise _Corrupt('schema record too short')
    schema_id = _U16.unpack_from(buf, pos)[0]
    name, pos = _string(buf, pos + 2, end)
    encoding, pos = _string(buf, pos, end)
    if pos + 4 > end:
        raise _Corrupt('schema data length past the record end')
    length = _U32.unpack_from(buf, pos)[0]
    if pos + 4 + length > end:
        raise _Corrupt('schema data past the record end')
    data = bytes(buf[pos + 4:pos + 4 + length])
    return schema_id, (name, encoding, data)


def _parse_channel(buf: Any, pos: int, end: int) -> tuple[int, tuple]:
    if pos + 4 > end:
        raise _Corrupt('channel record too short')
    channel_id, schema_id = struct.unpack_from('<HH', buf, pos)
    topic, pos = _string(buf, pos + 4, end)
    encoding, pos = _string(buf, pos, end)
    metadata, pos = _string_map(buf, pos, end)
    return channel_id, (topic, encoding, schema_id, metadata)


def _scan_file(buf: Any, path: Path) -> _Scan:
    """Walk the top-level records of ``buf``; stop at the footer or where the file is cut."""
    size = len(buf)
    if size < len(MAGIC) or bytes(buf[:len(MAGIC)]) != MAGIC:
        head = bytes(buf[:8])
        raise ValueError(f'{path}: not an MCAP file (it starts with {head!r}, not the MCAP '
                         f'magic {MAGIC!r})')
    scan = _Scan()
    pos = len(MAGIC)
    chunk: Optional[_Chunk] = None
    while True:
        if pos + 9 > size:
            break
        opcode, length = _RECORD.unpack_from(buf, pos)
        body = pos + 9
        end = body + length
        if end > size:
            break
        if opcode != _OP_MESSAGE_INDEX:
            # Message indexes belong to the chunk right before them.
            chunk = None
        try:
            if opcode == _OP_HEADER:
                scan.profile, p = _string(buf, body, end)
                scan.library, _ = _string(buf, p, end)
            elif opcode == _OP_SCHEMA:
                key, value = _parse_schema(buf, body, end)
                scan.schemas.setdefault(key, value)
            elif opcode == _OP_CHANNEL:
                key, value = _parse_channel(buf, body, end)
                scan.channels.setdefault(key, value)
            elif opcode == _OP_MESSAGE:
                if length < _MESSAGE_HEAD.size:
                    raise _Corrupt('message record too short')
                channel_id, _, log_time, _ = _MESSAGE_HEAD.unpack_from(buf, body)
                scan.loose.append((channel_id, pos, log_time))
            elif opcode == _OP_CHUNK:
                if length < _CHUNK_HEAD.size + 4:
                    raise _Corrupt('chunk record too short')
                _, _, usize, crc = _CHUNK_HEAD.unpack_from(buf, body)
                compression, p = _string(buf, body + _CHUNK_HEAD.size, end)
                if p + 8 > end:
                    raise _Corrupt('chunk records length past the record end')
                records_length = _U64.unpack_from(buf, p)[0]
                if p + 8 + records_length > end:
                    raise _Corrupt('chunk records past the record end')
                chunk = _Chunk(pos, p + 8, records_length, compression, usize, crc)
                scan.chunks.append(chunk)
            elif opcode == _OP_MESSAGE_INDEX:
                if chunk is not None and length >= 6:
                    channel_id = _U16.unpack_from(buf, body)[0]
                    n_bytes = _U32.unpack_from(buf, body + 2)[0]
                    if body + 6 + n_bytes > end or n_bytes % 16:
                        raise _Corrupt('message index past the record end')
                    pairs = np.frombuffer(buf, dtype='<u8', count=n_bytes // 8,
                                          offset=body + 6).reshape(-1, 2)
                    if chunk.index is None:
                        chunk.index = {}
                    chunk.index[channel_id] = pairs.astype(np.int64)
            elif opcode == _OP_ATTACHMENT:
                if length < 16:
                    raise _Corrupt('attachment record too short')
                log_time, create_time = struct.unpack_from('<QQ', buf, body)
                name, p = _string(buf, body + 16, end)
                media_type, p = _string(buf, p, end)
                if p + 8 > end:
                    raise _Corrupt('attachment data length past the record end')
                n_bytes = _U64.unpack_from(buf, p)[0]
                if p + 8 + n_bytes > end:
                    raise _Corrupt('attachment data past the record end')
                scan.attachments.append(Attachment(name, media_type,
                                                   bytes(buf[p + 8:p + 8 + n_bytes]),
                                                   log_time, create_time))
            elif opcode == _OP_METADATA:
                name, p = _string(buf, body, end)
                data, _ = _string_map(buf, p, end)
                scan.metadata.append((name, data))
            elif opcode == _OP_FOOTER:
                pos = end
                scan.complete = bytes(buf[pos:pos + len(MAGIC)]) == MAGIC
                break
        except _Corrupt as err:
            raise ValueError(f'{path}: corrupt MCAP record (opcode 0x{opcode:02x}) at byte '
                             f'{pos}: {err}') from None
        pos = end
    scan.stopped_at = pos
    return scan


def _gather(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """Rows ``buf[s:s + width]`` for each s in ``starts``: (n, width) uint8, a view if regular."""
    n = starts.shape[0]
    if n == 1:
        return buf[starts[0]:starts[0] + width].reshape(1, width)
    step = starts[1] - starts[0]
    if step > 0 and np.all(np.diff(starts) == step):
        return np.lib.stride_tricks.as_strided(buf[starts[0]:], shape=(n, width),
                                               strides=(int(step), 1), writeable=False)
    return buf[starts[:, None] + np.arange(width)]


def _u64_at(rows: np.ndarray, offset: int) -> np.ndarray:
    return np.array(rows[:, offset:offset + 8], order='C', copy=True).view('<u8').reshape(-1)


@dataclass
class _Piece:
    """Messages of one layout: output rows, constant strings, decoded numbers."""

    rows: Union[slice, np.ndarray]
    strings: dict
    arrays: dict


def _rows(rows: np.ndarray) -> Union[slice, np.ndarray]:
    """Return a slice for consecutive increasing rows (cheaper to assign), else the rows."""
    if rows.size and rows[-1] - rows[0] + 1 == rows.size and np.all(np.diff(rows) == 1):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _first_row(rows: Union[slice, np.ndarray]) -> int:
    return rows.start if isinstance(rows, slice) else int(rows.min())


def log_time_rank(log_times: np.ndarray) -> np.ndarray:
    """Output row of each message given in file order: log-time order, stable."""
    if log_times.size and np.any(np.diff(log_times) < 0):
        order = np.argsort(log_times, kind='stable')
        rank = np.empty(log_times.size, dtype=np.int64)
        rank[order] = np.arange(log_times.size)
        return rank
    return np.arange(log_times.size)


class _TopicDecoder:
    """Decode one topic chunk by chunk into its output arrays; see :mod:`fes_sim.wire.bulk_cdr`.

    rank: output row of each message in file order (:func:`log_time_rank`).
    names_field: for types with one name per column (JointState, MuscleStates),
    the field naming the columns; the float arrays go straight into
    (n_msgs, n_names) outputs, one per set of names, merged at the end. Otherwise
    (Stimulation) each layout's arrays are kept as pieces.
    """

    def __init__(self, topic: str, fields: cdr.Fields, rank: np.ndarray,
                 names_field: Optional[str]) -> None:
        self.topic = topic
        self.fields = fields
        self.rank = rank
        self.names_field = names_field
        n = rank.size
        self.count = 0
        self.log_time = np.zeros(n, dtype=np.int64)
        self.publish_time = np.zeros(n, dtype=np.int64)
        self.scalars = {f: np.zeros(n, dtype=np.int64) for f, kind in fields
                        if kind in (cdr.INT32, cdr.UINT32)}
        self.float_fields = [f for f, kind in fields if kind == cdr.FLOATS]
        self.arrays: dict = {}           # names -> field -> (n, len(names)); then merged
        self.rows_of: dict = {}          # names -> (n,) bool, rows naming exactly those
        self.names: Optional[tuple] = None
        self.name_sets: dict = {}
        self.frame_id = ''
        self.frame_row = n
        self.pieces: list = []
        self.layouts: dict = {}

    def feed(self, buf: np.ndarray, offsets: np.ndarray, where: str) -> None:
        """Decode the Message records at ``offsets`` (sorted) of ``buf``."""
        n = offsets.shape[0]
        if n == 0:
            return
        if offsets[-1] + _MESSAGE_PREFIX > buf.shape[0]:
            raise ValueError(f'{where}: message index points past the chunk end')
        if self.count + n > self.rank.size:
            raise ValueError(f'{where}: more {self.topic} messages than indexed')
        heads = _gather(buf, offsets, _MESSAGE_PREFIX)
        if np.any(heads[:, 0] != _OP_MESSAGE):
            raise ValueError(f'{where}: message index does not point at message records')
        lengths = _u64_at(heads, 1).astype(np.int64) - (_MESSAGE_PREFIX - 9)
        starts = offsets + _MESSAGE_PREFIX
        if np.any(lengths < 0) or np.any(starts + lengths > buf.shape[0]):
            raise ValueError(f'{where}: message record past the chunk end')
        index = np.arange(self.count, self.count + n)
        self.count += n
        out = _rows(self.rank[index])
        self.log_time[out] = _u64_at(heads, 15)
        self.publish_time[out] = _u64_at(heads, 23)
        first = lengths[0]
        if np.all(lengths == first):
            groups = [(np.arange(n), int(first))]
        else:
            values, inverse = np.unique(lengths, return_inverse=True)
            groups = [(np.flatnonzero(inverse == k), int(v)) for k, v in enumerate(values)]
        for members, length in groups:
            rows = _gather(buf, starts[members], length)
            self._decode_rows(rows, index[members], where)

    def _decode_rows(self, rows: np.ndarray, index: np.ndarray, where: str) -> None:
        length = rows.shape[1]
        known = self.layouts.setdefault(length, [])
        pending = np.arange(rows.shape[0])
        tried = 0
        while pending.size >= _BULK_MIN_ROWS and tried <= _MAX_LAYOUTS:
            subset = rows if pending.size == rows.shape[0] else rows[pending]
            for layout in known:
                ok = layout.matches(subset)
                if ok.any():
                    chosen = subset if ok.all() else subset[ok]
                    scalars, arrays = layout.decode(chosen, copy=self.names_field is None)
                    self._emit(index[pending[ok]], layout.strings, scalars, arrays)
                    pending = pending[~ok]
                    if pending.size == 0:
                        return
                    subset = rows[pending]
            what = f'{where}: {self.topic} message {int(index[pending[0]])}'
            known.append(cdr.layout_of(rows[pending[0]].tobytes(), self.fields, what))
            tried += 1
        for k in pending:
            what = f'{where}: {self.topic} message {int(index[k])}'
            values = cdr.decode_message(rows[k].tobytes(), self.fields, what)
            strings = {f: values[f] for f, kind in self.fields
                       if kind in (cdr.STRING, cdr.STRINGS)}
            scalars = {f: np.array([values[f]], dtype=np.int64) for f in self.scalars}
            arrays = {f: values[f].reshape(1, -1) for f in self.float_fields}
            self._emit(index[k:k + 1], strings, scalars, arrays)

    def _emit(self, index: np.ndarray, strings: dict, scalars: dict, arrays: dict) -> None:
        """Store decoded messages (file-order ``index``) at their output rows."""
        rows = _rows(self.rank[index])
        for f, values in scalars.items():
            self.scalars[f][rows] = values
        if self.names_field is None:
            self.pieces.append(_Piece(rows, strings, arrays))
            return
        names = tuple(strings[self.names_field])
        first = _first_row(rows)
        if first < self.name_sets.get(names, self.rank.size):
            self.name_sets[names] = first
        if first < self.frame_row:
            self.frame_row = first
            self.frame_id = strings.get('header.frame_id', '')
        if names not in self.arrays:
            # Every row of a lone name set is written exactly once (by this or a later
            # call); with several sets, rows() says which rows each set wrote.
            self.arrays[names] = {f: np.empty((self.rank.size, len(names)))
                                  for f in self.float_fields}
            self.rows_of[names] = np.zeros(self.rank.size, dtype=bool)
        target = self.arrays[names]
        self.rows_of[names][rows] = True
        for f, values in arrays.items():
            if values.shape[1] == len(names):
                target[f][rows] = values
            elif values.shape[1] == 0:
                target[f][rows] = np.nan
            else:
                raise ValueError(
                    f'{self.topic} message {first}: {f} has {values.shape[1]} '
                    f'values for {len(names)} {self.names_field}s')

    def merge_names(self) -> None:
        """Settle the columns: the union of every message's names, in order of appearance.

        Messages naming different sets (several muscle nodes each publishing
        their own muscles, or a JointState that changes its joints) leave NaN
        in the columns they do not name.
        """
        if not self.name_sets:
            return
        order = sorted(self.name_sets, key=self.name_sets.__getitem__)
        if len(order) == 1:
            self.names = order[0]
            self.arrays = self.arrays[order[0]]
            return
        union = tuple(dict.fromkeys(name for names in order for name in names))
        if any(len(set(names)) != len(names) for names in order):
            raise ValueError(f'{self.topic}: a message names a {self.names_field} twice')
        column = {name: j for j, name in enumerate(union)}
        merged = {f: np.full((self.rank.size, len(union)), np.nan) for f in self.float_fields}
        for names in order:
            rows = self.rows_of[names]
            columns = np.array([column[name] for name in names], dtype=np.int64)
            for f in self.float_fields:
                merged[f][np.ix_(rows, columns)] = self.arrays[names][f][rows]
        self.names = union
        self.arrays = merged

    def stamps(self, sec: str, nanosec: str) -> np.ndarray:
        """Time (ns) from a seconds and a nanoseconds field, (n,) int64."""
        return self.scalars[sec] * 1_000_000_000 + self.scalars[nanosec]

    def named_arrays(self) -> dict:
        """Return the (n, n_names) float64 outputs ((n, 0) if there was no message)."""
        if self.names is None:
            return {f: np.empty((self.rank.size, 0)) for f in self.float_fields}
        return self.arrays


class Recording:
    """An MCAP recording opened for reading; see the module docstring.

    Use :meth:`open`. ``complete`` is False for a cut file (read up to its
    last complete chunk). Decoded topics are cached.
    """

    def __init__(self, path: Path, buf: Any, scan: _Scan, file: Any,
                 use_index: Optional[bool], verify_crc: bool) -> None:
        self.path = path
        self._buf = buf
        self._file = file
        self._scan = scan
        self._verify_crc = verify_crc
        self._cache: dict = {}
        self._build_tables(scan.complete if use_index is None else use_index)
        self._topics = self._topic_infos()

    @classmethod
    def open(cls, path: PathLike, use_index: Optional[bool] = None,  # noqa: A003 (public API)
             verify_crc: bool = True) -> 'Recording':
        """Open ``path``; ValueError if it is missing, empty, or not MCAP.

        path: an .mcap file, or a rosbag2 bag directory holding exactly one.
        use_index: read message positions from the message indexes (default:
        when the file is complete) or by walking every chunk (False).
        verify_crc: check each chunk's CRC when it is decompressed.
        """
        path = Path(path)
        if path.is_dir():
            found = sorted(path.glob('*.mcap'))
            if len(found) != 1:
                raise ValueError(f'{path}: a directory with {len(found)} .mcap files; name the '
                                 f'file to read')
            path = found[0]
        if not path.is_file():
            raise ValueError(f'{path}: no such file' if not path.exists()
                             else f'{path}: not a file')
        file = open(path, 'rb')
        try:
            size = os.fstat(file.fileno()).st_size
            if size == 0:
                raise ValueError(f'{path}: empty file, not an MCAP file')
            buf = mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)
            scan = _scan_file(buf, path)
            return cls(path, buf, scan, file, use_index, verify_crc)
        except BaseException:
            file.close()
            raise

    def close(self) -> None:
        """Release the file (arrays already returned stay valid)."""
        self._cache.clear()
        try:
            self._buf.close()
        except (BufferError, AttributeError):
            pass
        self._file.close()

    def __enter__(self) -> 'Recording':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- structure ---------------------------------------------------------

    def _chunk_data(self, k: int) -> bytes:
        chunk = self._scan.chunks[k]
        raw = self._buf[chunk.data_start:chunk.data_start + chunk.data_length]
        where = f'{self.path}: chunk at byte {chunk.offset}'
        if chunk.compression == '':
            data = raw
        elif chunk.compression == 'zstd':
            import zstandard
            try:
                data = zstandard.ZstdDecompressor().decompress(
                    raw, max_output_size=chunk.uncompressed_size)
            except zstandard.ZstdError as err:
                raise ValueError(f'{where}: zstd data does not decompress ({err})') from None
        elif chunk.compression == 'lz4':
            import lz4.frame
            try:
                data = lz4.frame.decompress(raw)
            except RuntimeError as err:
                raise ValueError(f'{where}: lz4 data does not decompress ({err})') from None
        else:
            raise ValueError(f'{where}: unsupported chunk compression {chunk.compression!r}')
        if len(data) != chunk.uncompressed_size:
            raise ValueError(f'{where}: {len(data)} bytes after decompression, the chunk '
                             f'says {chunk.uncompressed_size}')
        if self._verify_crc and chunk.crc and zlib.crc32(data) != chunk.crc:
            raise ValueError(f'{where}: CRC mismatch (corrupt chunk)')
        return data

    def _walk_chunk(self, k: int) -> dict:
        """Offsets and log times per channel of chunk k, by walking its records."""
        data = self._chunk_data(k)
        size = len(data)
        found: dict = {}
        pos = 0
        where = f'{self.path}: chunk at byte {self._scan.chunks[k].offset}'
        unpack_record = _RECORD.unpack_from
        unpack_message = _MESSAGE_HEAD.unpack_from
        while pos + 9 <= size:
            opcode, length = unpack_record(data, pos)
            body = pos + 9
            end = body + length
            if end > size:
                raise ValueError(f'{where}: record at {pos} runs past the chunk end')
            if opcode == _OP_MESSAGE:
                channel_id, _, log_time, _ = unpack_message(data, body)
                entry = found.get(channel_id)
                if entry is None:
                    entry = found[channel_id] = ([], [])
                entry[0].append(pos)
                entry[1].append(log_time)
            elif opcode == _OP_SCHEMA or opcode == _OP_CHANNEL:
                try:
                    parse = _parse_schema if opcode == _OP_SCHEMA else _parse_channel
                    key, value = parse(data, body, end)
                except _Corrupt as err:
                    raise ValueError(f'{where}: corrupt record at {pos}: {err}') from None
                table = self._scan.schemas if opcode == _OP_SCHEMA else self._scan.channels
                table.setdefault(key, value)
            pos = end
        return {ch: (np.array(offs, dtype=np.int64), np.array(logs, dtype=np.int64))
                for ch, (offs, logs) in found.items()}

    def _build_tables(self, use_index: bool) -> None:
        # Per chunk (and -1 for messages outside chunks): channel -> (offsets, log times).
        tables: list = []
        for k, chunk in enumerate(self._scan.chunks):
            if use_index and chunk.index is not None:
                table = {}
                for channel_id, pairs in chunk.index.items():
                    order = np.argsort(pairs[:, 1], kind='stable')
                    table[channel_id] = (pairs[order, 1], pairs[order, 0])
            else:
                table = self._walk_chunk(k)
            tables.append((k, table))
        if self._scan.loose:
            loose: dict = {}
            for channel_id, offset, log_time in self._scan.loose:
                entry = loose.setdefault(channel_id, ([], []))
                entry[0].append(offset)
                entry[1].append(log_time)
            tables.append((-1, {ch: (np.array(o, np.int64), np.array(t, np.int64))
                                for ch, (o, t) in loose.items()}))
        missing = {ch for _, table in tables for ch in table} - set(self._scan.channels)
        if missing and use_index:
            return self._build_tables(False)
        if missing:
            raise ValueError(f'{self.path}: messages on channel(s) {sorted(missing)} that have '
                             f'no Channel record')
        self._tables = tables

    def _topic_infos(self) -> dict:
        counts: dict = {}
        first: dict = {}
        last: dict = {}
        for _, table in self._tables:
            for channel_id, (offsets, logs) in table.items():
                counts[channel_id] = counts.get(channel_id, 0) + int(offsets.size)
                if logs.size:
                    lo, hi = int(logs.min()), int(logs.max())
                    first[channel_id] = min(first.get(channel_id, lo), lo)
                    last[channel_id] = max(last.get(channel_id, hi), hi)
        infos = {}
        for channel_id, (topic, encoding, schema_id, metadata) in sorted(
                self._scan.channels.items()):
            name, schema_encoding, data = self._scan.schemas.get(schema_id, ('', '', b''))
            infos[topic] = TopicInfo(
                name=topic, type=name, count=counts.get(channel_id, 0), channel_id=channel_id,
                message_encoding=encoding, schema_encoding=schema_encoding,
                schema_text=data.decode('utf-8', errors='replace'),
                offered_qos_profiles=metadata.get('offered_qos_profiles', ''),
                type_hash=metadata.get('topic_type_hash', ''),
                start_ns=first.get(channel_id), end_ns=last.get(channel_id))
        return infos

    @property
    def complete(self) -> bool:
        """True if the file ends with its footer (a clean close)."""
        return self._scan.complete

    @property
    def profile(self) -> str:
        return self._scan.profile

    @property
    def library(self) -> str:
        return self._scan.library

    @property
    def topics(self) -> dict:
        """Topic name -> :class:`TopicInfo`, in channel order."""
        return dict(self._topics)

    @property
    def message_count(self) -> int:
        return sum(info.count for info in self._topics.values())

    @property
    def start_ns(self) -> Optional[int]:
        """Log time (ns) of the first message, None if there is none."""
        starts = [i.start_ns for i in self._topics.values() if i.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> Optional[int]:
        """Log time (ns) of the last message, None if there is none."""
        ends = [i.end_ns for i in self._topics.values() if i.end_ns is not None]
        return max(ends) if ends else None

    @property
    def duration_s(self) -> float:
        """Log time (s) from the first to the last message."""
        if self.start_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    @property
    def attachments(self) -> dict:
        """Attachment name -> :class:`Attachment` (the last one of a name)."""
        return {a.name: a for a in self._scan.attachments}

    @property
    def metadata(self) -> dict:
        """Metadata record name -> its key/value strings (the last record of a name)."""
        return {name: dict(data) for name, data in self._scan.metadata}

    @property
    def bag_metadata(self) -> Optional[dict]:
        """The ``rosbag2`` record's ``serialized_metadata`` parsed (None if absent)."""
        text = self.metadata.get(ROSBAG2_METADATA, {}).get('serialized_metadata')
        if not text:
            return None
        import yaml
        try:
            return yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ValueError(f'{self.path}: rosbag2 serialized_metadata is not YAML '
                             f'({err})') from None

    @property
    def scenario_name(self) -> Optional[str]:
        """Name of the scenario recorded (metadata ``scenario`` or ``scenario.yaml``)."""
        name = self.metadata.get(SCENARIO_METADATA, {}).get('name')
        if name:
            return name
        for attachment in self._scan.attachments:
            if attachment.name == SCENARIO_ATTACHMENT or attachment.name == 'scenario':
                import yaml
                try:
                    data = yaml.safe_load(attachment.data.decode('utf-8', errors='replace'))
                except yaml.YAMLError:
                    continue
                if isinstance(data, Mapping) and isinstance(data.get('name'), str):
                    return data['name']
        return None

    def topic(self, name: str) -> TopicInfo:
        """Return the topic ``name`` (with or without its leading ``/``); ValueError if none."""
        if name in self._topics:
            return self._topics[name]
        alternative = name[1:] if name.startswith('/') else f'/{name}'
        if alternative in self._topics:
            return self._topics[alternative]
        raise ValueError(f'{self.path}: no topic {name!r}; topics: {sorted(self._topics)}')

    def find_topic(self, type_name: str, topic: Optional[str] = None) -> str:
        """Name of the topic of ``type_name``: ``topic`` checked, else the only such topic."""
        if topic is not None:
            info = self.topic(topic)
            if info.type != type_name:
                raise ValueError(f'{self.path}: topic {info.name!r} is {info.type}, not '
                                 f'{type_name}')
            return info.name
        matches = [t.name for t in self._topics.values() if t.type == type_name]
        if len(matches) == 1:
            return matches[0]
        if not matches:
            raise ValueError(f'{self.path}: no {type_name} topic; topics: '
                             f'{ {t.name: t.type for t in self._topics.values()} }')
        raise ValueError(f'{self.path}: several {type_name} topics {matches}; name one')

    # -- payloads ----------------------------------------------------------

    def _chunk_buffers(self, channel_ids: Iterable[int]):
        """Yield (buffer, where, {channel: offsets}) for each block holding those channels."""
        wanted = set(channel_ids)
        file_view = None
        for k, table in self._tables:
            present = {ch: entry[0] for ch, entry in table.items() if ch in wanted}
            if not present:
                continue
            if k < 0:
                if file_view is None:
                    file_view = np.frombuffer(self._buf, dtype=np.uint8)
                yield file_view, f'{self.path}', present
            else:
                data = self._chunk_data(k)
                where = f'{self.path}: chunk at byte {self._scan.chunks[k].offset}'
                yield np.frombuffer(data, dtype=np.uint8), where, present

    def raw_messages(self, topic: str) -> RawMessages:
        """Every payload of ``topic`` as bytes, in log-time order."""
        info = self.topic(topic)
        payloads: list = []
        logs: list = []
        pubs: list = []
        for buf, where, present in self._chunk_buffers([info.channel_id]):
            for offset in present[info.channel_id]:
                offset = int(offset)
                if offset + _MESSAGE_PREFIX > buf.shape[0] or buf[offset] != _OP_MESSAGE:
                    raise ValueError(f'{where}: no message record at {offset}')
                length = _U64.unpack_from(buf, offset + 1)[0]
                _, _, log_time, publish_time = _MESSAGE_HEAD.unpack_from(buf, offset + 9)
                end = offset + 9 + length
                if end > buf.shape[0]:
                    raise ValueError(f'{where}: message record at {offset} runs past the end')
                payloads.append(buf[offset + _MESSAGE_PREFIX:end].tobytes())
                logs.append(log_time)
                pubs.append(publish_time)
        log = np.array(logs, dtype=np.int64)
        order = np.argsort(log, kind='stable')
        return RawMessages(info.name, log[order], np.array(pubs, dtype=np.int64)[order],
                           [payloads[i] for i in order])

    def iter_raw_messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[RawMessage]:
        """Yield the messages of ``topics`` (default: every topic) in log-time order.

        Among equal log times, file order (as :meth:`raw_messages` per topic).
        Streams: only the chunks whose log-time ranges reach the current
        message are held decompressed, so a long recording is read in bounded
        memory. A corrupt chunk raises ValueError when the iteration reaches it.
        """
        infos = (list(self._topics.values()) if topics is None
                 else [self.topic(t) for t in topics])
        names = {info.channel_id: info.name for info in infos}
        blocks = []
        for rank, (k, table) in enumerate(self._tables):
            present = {ch: entry for ch, entry in table.items()
                       if ch in names and entry[0].size}
            if present:
                start = min(int(entry[1].min()) for entry in present.values())
                blocks.append((start, rank, k, present))
        blocks.sort(key=lambda block: block[:2])
        heap: list = []
        opened: dict = {}
        next_block = 0
        while heap or next_block < len(blocks):
            # Open every block that starts no later than the earliest pending message.
            while next_block < len(blocks) and (not heap or blocks[next_block][0] <= heap[0][0]):
                _, rank, k, present = blocks[next_block]
                next_block += 1
                channels = np.concatenate([np.full(e[0].size, ch, dtype=np.int64)
                                           for ch, e in present.items()])
                offsets = np.concatenate([e[0] for e in present.values()])
                logs = np.concatenate([e[1] for e in present.values()])
                order = np.lexsort((offsets, logs))
                buf = self._buf if k < 0 else self._chunk_data(k)
                where = (f'{self.path}' if k < 0
                         else f'{self.path}: chunk at byte {self._scan.chunks[k].offset}')
                opened[rank] = (buf, where, logs[order].tolist(), offsets[order].tolist(),
                                channels[order].tolist())
                heapq.heappush(heap, (opened[rank][2][0], rank, 0))
            _, rank, i = heapq.heappop(heap)
            buf, where, logs, offsets, channels = opened[rank]
            offset = offsets[i]
            if offset + _MESSAGE_PREFIX > len(buf) or buf[offset] != _OP_MESSAGE:
                raise ValueError(f'{where}: no message record at {offset}')
            length = _U64.unpack_from(buf, offset + 1)[0]
            _, _, log_time, publish_time = _MESSAGE_HEAD.unpack_from(buf, offset + 9)
            end = offset + 9 + length
            if end > len(buf):
                raise ValueError(f'{where}: message record at {offset} runs past the end')
            if i + 1 < len(logs):
                heapq.heappush(heap, (logs[i + 1], rank, i + 1))
            else:
                del opened[rank]
            yield RawMessage(names[channels[i]], log_time, publish_time,
                             bytes(buf[offset + _MESSAGE_PREFIX:end]))

    def decode(self, topics: Optional[Iterable[str]] = None) -> dict:
        """Decode ``topics`` (default: every supported one) in one pass over the file.

        Returns topic name -> :class:`JointStates`, :class:`MuscleStates`,
        :class:`Stimulation` or :class:`Clock`. ValueError for a topic of
        another type.
        """
        if topics is None:
            names = [t.name for t in self._topics.values() if t.type in cdr.MESSAGE_FIELDS]
        else:
            names = [self.topic(t).name for t in topics]
        result = {}
        todo = []
        for name in names:
            info = self._topics[name]
            if info.type not in cdr.MESSAGE_FIELDS:
                raise ValueError(f'{self.path}: topic {name!r} is {info.type}; this reader '
                                 f'decodes {sorted(cdr.MESSAGE_FIELDS)} (use raw_messages())')
            if info.message_encoding != 'cdr':
                raise ValueError(f'{self.path}: topic {name!r} has message encoding '
                                 f'{info.message_encoding!r}, not cdr')
            if name in self._cache:
                result[name] = self._cache[name]
            else:
                todo.append(name)
        if todo:
            decoders = {}
            for name in todo:
                info = self._topics[name]
                decoders[info.channel_id] = _TopicDecoder(
                    name, cdr.MESSAGE_FIELDS[info.type], log_time_rank(self._log_times(info)),
                    None if info.type in (STIMULATION, CLOCK) else 'name')
            for buf, where, present in self._chunk_buffers(decoders):
                for channel_id, offsets in present.items():
                    decoders[channel_id].feed(buf, offsets, where)
            for decoder in decoders.values():
                if decoder.count != decoder.rank.size:
                    raise ValueError(f'{self.path}: {decoder.topic}: decoded {decoder.count} '
                                     f'of {decoder.rank.size} messages')
                value = self._assemble(decoder, self._topics[decoder.topic].type)
                self._cache[decoder.topic] = value
                result[decoder.topic] = value
        return {name: result[name] for name in names}

    def _log_times(self, info: TopicInfo) -> np.ndarray:
        """Log times (ns) of a topic's messages in the order they are decoded (file order)."""
        parts = [table[info.channel_id][1] for _, table in self._tables
                 if info.channel_id in table]
        return np.concatenate(parts) if parts else np.empty(0, dtype=np.int64)

    def _assemble(self, decoder: _TopicDecoder, type_name: str) -> Decoded:
        topic = decoder.topic
        log, pub = decoder.log_time, decoder.publish_time
        if type_name == CLOCK:
            return Clock(topic, decoder.stamps('clock.sec', 'clock.nanosec'), log, pub)
        stamp = decoder.stamps('header.stamp.sec', 'header.stamp.nanosec')
        if type_name in (JOINT_STATE, MUSCLE_STATES):
            decoder.merge_names()
            result_type = JointStates if type_name == JOINT_STATE else MuscleStates
            return result_type(topic, decoder.names or (), decoder.frame_id, stamp, log, pub,
                               **decoder.named_arrays())
        n = decoder.rank.size
        channels: list = [()] * n
        settings = {s: [np.empty(0)] * n for s in cdr.STIMULATION_SIGNALS}
        for piece in decoder.pieces:
            names = tuple(piece.strings['channel'])
            rows = piece.rows
            rows = range(rows.start, rows.stop) if isinstance(rows, slice) else rows.tolist()
            for j, row in enumerate(rows):
                channels[row] = names
                for s in cdr.STIMULATION_SIGNALS:
                    settings[s][row] = piece.arrays[s][j]
        return Stimulation(topic, stamp, log, pub, tuple(channels),
                           *(tuple(settings[s]) for s in cdr.STIMULATION_SIGNALS))

    def joint_states(self, topic: Optional[str] = None) -> JointStates:
        """Decode the JointState topic ``topic`` (default: the only one)."""
        name = self.find_topic(JOINT_STATE, topic)
        return self.decode([name])[name]

    def muscle_states(self, topic: Optional[str] = None) -> MuscleStates:
        """Decode the MuscleStates topic ``topic`` (default: the only one)."""
        name = self.find_topic(MUSCLE_STATES, topic)
        return self.decode([name])[name]

    def stimulation(self, topic: Optional[str] = None) -> Stimulation:
        """Decode the Stimulation topic ``topic`` (default: the only one)."""
        name = self.find_topic(STIMULATION, topic)
        return self.decode([name])[name]

    def clock(self, topic: Optional[str] = None) -> Clock:
        """Decode the Clock topic ``topic`` (default: the only one)."""
        name = self.find_topic(CLOCK, topic)
        return self.decode([name])[name]

    # -- tables ------------------------------------------------------------

    def columns(self, topic: str) -> dict:
        """Tidy table of ``topic``: column name -> (n_rows,) array, time first.

        JointState: t (s), log_time_ns, publish_time_ns, position.<joint>,
        velocity.<joint>, effort.<joint>. MuscleStates: ..., <signal>.<muscle>.
        Stimulation: one row per (message, channel), see :meth:`Stimulation.table`.
        Clock: t (s), log_time_ns, publish_time_ns.
        """
        name = self.topic(topic).name
        return table_columns(self.decode([name])[name])

    def to_frames(self, topics: Optional[Iterable[str]] = None) -> dict:
        """Topic name -> pandas DataFrame of :meth:`columns` (every supported topic by default).

        Raises ImportError with instructions if pandas is not installed.
        """
        pandas = require_pandas()
        decoded = self.decode(topics)
        return {name: pandas.DataFrame(table_columns(value), copy=False)
                for name, value in decoded.items()}


def table_columns(value: Decoded) -> dict:
    """Tidy columns (name -> (n_rows,) array) of one decoded topic; see Recording.columns."""
    times = {'log_time_ns': value.log_time_ns, 'publish_time_ns': value.publish_time_ns}
    if isinstance(value, Stimulation):
        return value.table()
    columns = {'t': value.t, **times}
    if isinstance(value, JointStates):
        for signal in cdr.JOINT_SIGNALS:
            data = getattr(value, signal)
            for j, joint in enumerate(value.names):
                columns[f'{signal}.{joint}'] = data[:, j]
    elif isinstance(value, MuscleStates):
        for signal in cdr.MUSCLE_SIGNALS:
            data = getattr(value, signal)
            for j, muscle in enumerate(value.names):
                columns[f'{signal}.{muscle}'] = data[:, j]
    return columns


def require_pandas():
    """Import pandas, or raise ImportError saying how to install it."""
    try:
        import pandas
    except ImportError:
        raise ImportError('pandas is not installed: DataFrames and CSV/Parquet export need it '
                          '(.venv/bin/pip install pandas pyarrow); the numpy API '
                          '(Recording.joint_states() etc.) works without it') from None
    return pandas
