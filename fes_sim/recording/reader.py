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
payloads of a topic are then decoded in bulk (:mod:`fes_sim.recording.decode`):
messages sharing a layout (same length, names and array sizes) are decoded
with strided numpy copies, the others one by one.

Messages of a topic come in log-time order (file order among equal times),
as mcap's and rosbag2's readers give them. Times are int64 ns; ``t`` is the
header stamp in s (sim time).

This module is the :class:`Recording` facade; the result types are
:mod:`fes_sim.recording.tables`, the MCAP record scanner
:mod:`fes_sim.recording.scan`, the bulk decoder :mod:`fes_sim.recording.decode`.
"""

import heapq
import mmap
import os
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Optional, Union

import numpy as np

from fes_sim.recording.decode import assemble, fields_of, LABELLED, log_time_rank, TopicDecoder
from fes_sim.recording.scan import (chunk_data, chunk_where, MAGIC, message_at, Scan,
                                    scan_file, walk_chunk)
from fes_sim.recording.tables import (Attachment, CLOCK, Clock, CYCLING, Cycling, Decoded,
                                      JOINT_STATE,
                                      JointStates, MUSCLE_STATES, MuscleStates, RawMessage,
                                      RawMessages, require_pandas, STIMULATION, Stimulation,
                                      table_columns, TopicInfo, WRENCH_STAMPED, Wrenches)
from fes_sim.recording.writer import ROSBAG2_METADATA, SCENARIO_ATTACHMENT, SCENARIO_METADATA
from fes_sim.wire.layout import decode_message
from fes_sim.wire.messages import EMG_FIELDS, EMG_TYPE, MESSAGE_FIELDS

# Names of the reader's result types and helpers, importable from here.
__all__ = ['Attachment', 'CLOCK', 'Clock', 'CYCLING', 'Cycling', 'Decoded', 'JOINT_STATE',
           'JointStates', 'MAGIC',
           'MUSCLE_STATES', 'MuscleStates', 'PathLike', 'RawMessage', 'RawMessages',
           'Recording', 'STIMULATION', 'Stimulation', 'TopicInfo', 'WRENCH_STAMPED', 'Wrenches',
           'log_time_rank', 'require_pandas', 'table_columns']

PathLike = Union[str, 'os.PathLike[str]']


class Recording:
    """An MCAP recording opened for reading; see the module docstring.

    Use :meth:`open`. ``complete`` is False for a cut file (read up to its
    last complete chunk). Decoded topics are cached.
    """

    def __init__(self, path: Path, buf: Any, scan: Scan, file: Any,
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
            scan = scan_file(buf, path)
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
        return chunk_data(self._buf, chunk, chunk_where(self.path, chunk), self._verify_crc)

    def _walk_chunk(self, k: int) -> dict:
        """Offsets and log times per channel of chunk k, by walking its records."""
        return walk_chunk(self._chunk_data(k), chunk_where(self.path, self._scan.chunks[k]),
                          self._scan)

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
                where = chunk_where(self.path, self._scan.chunks[k])
                yield np.frombuffer(data, dtype=np.uint8), where, present

    def raw_messages(self, topic: str) -> RawMessages:
        """Every payload of ``topic`` as bytes, in log-time order."""
        info = self.topic(topic)
        payloads: list = []
        logs: list = []
        pubs: list = []
        for buf, where, present in self._chunk_buffers([info.channel_id]):
            for offset in present[info.channel_id]:
                log_time, publish_time, payload = message_at(buf, int(offset), where)
                payloads.append(payload)
                logs.append(log_time)
                pubs.append(publish_time)
        log = np.array(logs, dtype=np.int64)
        order = np.argsort(log, kind='stable')
        return RawMessages(info.name, log[order], np.array(pubs, dtype=np.int64)[order],
                           [payloads[i] for i in order])

    def emg(self, topic: str) -> list[dict]:
        """Every ``fes_sim_msgs/Emg`` message of ``topic``, decoded, in log-time order.

        Each a dict of the message's fields (msg_defs/msg/Emg.msg): ``stamp_s``
        (header.stamp, s), ``log_time_s`` (its log time, s), ``frame_id``, ``name``
        (tuple), ``sampling_rate`` (Hz), ``first_sample``, ``samples_per_muscle``,
        ``samples`` (float64 array, muscle after muscle), as recorded (rejected
        blocks too). ValueError if the topic is not of that type or a payload does
        not decode.
        """
        info = self.topic(topic)
        if info.type != EMG_TYPE:
            raise ValueError(f'{self.path}: topic {info.name} is {info.type}, not {EMG_TYPE}')
        out = []
        raw = self.raw_messages(info.name)
        for payload, log_ns in zip(raw.payloads, raw.log_time_ns.tolist()):
            values = decode_message(payload, EMG_FIELDS, f'{info.name} message')
            out.append({'stamp_s': values['header.stamp.sec']
                        + values['header.stamp.nanosec'] * 1e-9, 'log_time_s': log_ns * 1e-9,
                        'frame_id': values['header.frame_id'], 'name': tuple(values['name']),
                        'sampling_rate': float(values['sampling_rate']),
                        'first_sample': int(values['first_sample']),
                        'samples_per_muscle': int(values['samples_per_muscle']),
                        'samples': np.asarray(values['samples'], dtype=float)})
        return out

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
                         else chunk_where(self.path, self._scan.chunks[k]))
                opened[rank] = (buf, where, logs[order].tolist(), offsets[order].tolist(),
                                channels[order].tolist())
                heapq.heappush(heap, (opened[rank][2][0], rank, 0))
            _, rank, i = heapq.heappop(heap)
            buf, where, logs, offsets, channels = opened[rank]
            log_time, publish_time, payload = message_at(buf, offsets[i], where)
            if i + 1 < len(logs):
                heapq.heappush(heap, (logs[i + 1], rank, i + 1))
            else:
                del opened[rank]
            yield RawMessage(names[channels[i]], log_time, publish_time, payload)

    def decode(self, topics: Optional[Iterable[str]] = None) -> dict:
        """Decode ``topics`` (default: every supported one) in one pass over the file.

        Returns topic name -> :class:`JointStates`, :class:`MuscleStates`,
        :class:`Stimulation`, :class:`Clock` or :class:`Wrenches`. ValueError
        for a topic of another type.
        """
        if topics is None:
            names = [t.name for t in self._topics.values() if t.type in MESSAGE_FIELDS]
        else:
            names = [self.topic(t).name for t in topics]
        result = {}
        todo = []
        for name in names:
            info = self._topics[name]
            if info.type not in MESSAGE_FIELDS:
                raise ValueError(f'{self.path}: topic {name!r} is {info.type}; this reader '
                                 f'decodes {sorted(MESSAGE_FIELDS)} (use raw_messages())')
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
                decoders[info.channel_id] = TopicDecoder(
                    name, fields_of(info.type, info.schema_text),
                    log_time_rank(self._log_times(info)),
                    None if info.type in (STIMULATION, CLOCK, WRENCH_STAMPED) else 'name',
                    LABELLED)
            for buf, where, present in self._chunk_buffers(decoders):
                for channel_id, offsets in present.items():
                    decoders[channel_id].feed(buf, offsets, where)
            for decoder in decoders.values():
                if decoder.count != decoder.rank.size:
                    raise ValueError(f'{self.path}: {decoder.topic}: decoded {decoder.count} '
                                     f'of {decoder.rank.size} messages')
                value = assemble(decoder, self._topics[decoder.topic].type)
                self._cache[decoder.topic] = value
                result[decoder.topic] = value
        return {name: result[name] for name in names}

    def _log_times(self, info: TopicInfo) -> np.ndarray:
        """Log times (ns) of a topic's messages in the order they are decoded (file order)."""
        parts = [table[info.channel_id][1] for _, table in self._tables
                 if info.channel_id in table]
        return np.concatenate(parts) if parts else np.empty(0, dtype=np.int64)

    def _decode_only(self, type_name: str, topic: Optional[str]) -> Decoded:
        name = self.find_topic(type_name, topic)
        return self.decode([name])[name]

    def joint_states(self, topic: Optional[str] = None) -> JointStates:
        """Decode the JointState topic ``topic`` (default: the only one)."""
        return self._decode_only(JOINT_STATE, topic)

    def muscle_states(self, topic: Optional[str] = None) -> MuscleStates:
        """Decode the MuscleStates topic ``topic`` (default: the only one)."""
        return self._decode_only(MUSCLE_STATES, topic)

    def model_states(self, topic: Optional[str] = None
                     ) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
        """Return the families' own states of MuscleStates ``topic`` (default: the only one).

        Returns (names "muscle/state", units, (n_msgs, n_states) values); empty
        for a recording made before MuscleStates had them.
        """
        muscles = self.muscle_states(topic)
        return muscles.state_names, muscles.state_units, muscles.state_values

    def model_state(self, muscle: str, state: str, topic: Optional[str] = None
                    ) -> tuple[np.ndarray, str]:
        """Return (values (n_msgs,), unit) of one muscle's own state.

        E.g. ('right_quadriceps', 'c_n'); KeyError naming the muscle's recorded
        states otherwise.
        """
        return self.muscle_states(topic).model_state(muscle, state)

    def stimulation(self, topic: Optional[str] = None) -> Stimulation:
        """Decode the Stimulation topic ``topic`` (default: the only one)."""
        return self._decode_only(STIMULATION, topic)

    def cycling(self, topic: Optional[str] = None) -> Cycling:
        """Decode the Cycling topic ``topic`` (default: the only one; a ride's)."""
        return self._decode_only(CYCLING, topic)

    def clock(self, topic: Optional[str] = None) -> Clock:
        """Decode the Clock topic ``topic`` (default: the only one)."""
        return self._decode_only(CLOCK, topic)

    def wrenches(self, topic: str) -> Wrenches:
        """Decode the WrenchStamped topic ``topic`` (e.g. ``/fes/contact/right_foot``)."""
        return self._decode_only(WRENCH_STAMPED, topic)

    # -- tables ------------------------------------------------------------

    def columns(self, topic: str) -> dict:
        """Tidy table of ``topic``: column name -> (n_rows,) array, time first.

        JointState: t (s), log_time_ns, publish_time_ns, position.<joint>,
        velocity.<joint>, effort.<joint>. MuscleStates: ..., <signal>.<muscle>, then
        one column per own state of a muscle, ``<muscle>/<state> [<unit>]``.
        Stimulation: one row per (message, channel), see :meth:`Stimulation.table`.
        Clock: t (s), log_time_ns, publish_time_ns. WrenchStamped: ...,
        force.x, force.y, force.z (N), torque.x, torque.y, torque.z (N m).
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
