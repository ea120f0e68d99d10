"""Write a recording as rosbag2 (Jazzy) writes MCAP: profile ros2, ros2msg schemas, CDR payloads.

Pure Python on the ``mcap`` package; takes messages already serialized
(``rclpy.serialization.serialize_message`` output, or any CDR bytes) and never
imports rclpy.

What a reader finds, as in a bag recorded by ``ros2 bag record -s mcap``:

- header profile ``ros2``; one schema per message type (``pkg/msg/Type``,
  encoding ``ros2msg``, text from :mod:`fes_sim.recording.schema`);
- one channel per topic, message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (bag format 9 YAML) and ``topic_type_hash``;
- log time = receive time and publish time = send time, in ns (sim time when
  the recording runs on sim time);
- on :meth:`McapWriter.close`, a metadata record ``rosbag2`` whose key
  ``serialized_metadata`` holds the bag metadata (format version 9), then the
  summary section and footer.

Crash safety. The file is written in place, never under a temporary name: a
writer that is killed leaves a readable partial file. Messages are grouped in
chunks, and a chunk is closed, written and flushed to the operating system
when it reaches ``chunk_size`` bytes or spans ``flush_interval_ms`` of log
time, whichever comes first. A killed writer therefore loses its open chunk
only, at most ``flush_interval_ms`` of log time (default 1 s) plus the
summary; :class:`fes_sim.recording.reader.Recording` reads such a file up to
its last complete chunk. ``fsync=True`` also survives a power loss, at the
cost of one fsync per chunk. A clean :meth:`McapWriter.close` (also on an
exception inside ``with McapWriter(...)``) always finalises the file.

In the background. ``background=True`` takes :meth:`McapWriter.write` off
the caller's path: it checks the message, counts it and queues it, and a
thread of the writer's own encodes the records, compresses the chunks and
writes them (every :data:`BACKGROUND_PERIOD_S`, and before anything else
touches the file). The counts, the times and the bag metadata are those of
every message given, at once; a killed writer also loses what was queued
(at most that period's messages, beside the open chunk).
``background='process'`` takes the records and the file off the caller's
process, without a thread: each message is framed as it is written (one
header packed, the payload as given) and the frames go in batches to a
process of the writer's own (:mod:`fes_sim.recording.file_process`), which
writes the same file; a killed writer also loses its last batch
(:data:`~fes_sim.recording.file_process.BATCH_FRAMES` frames at most, and
what its pipe had not taken; :meth:`McapWriter.hand_over` now and then
bounds it in time).
"""

from collections import deque
from contextlib import contextmanager
import os
from pathlib import Path
import threading
import time
from typing import BinaryIO, Callable, Iterator, Mapping, Optional, Sequence, Union

from mcap.writer import Writer

from fes_sim.recording.file_process import (BATCH_FRAMES, ChunkRule, COMPRESSION,
                                            message_frame, RemoteFile)
from fes_sim.recording.schema import (
    dump_yaml, full_type_name, MESSAGE_ENCODING, offered_qos_profiles_yaml, QosProfile,
    ros2msg_schema, SCHEMA_ENCODING, type_hash)

PROFILE = 'ros2'
LIBRARY = 'fes_sim.recording'
BAG_FORMAT_VERSION = 9
ROS_DISTRO = 'jazzy'
# libmcap's default chunk size, which rosbag2's MCAP plugin keeps.
DEFAULT_CHUNK_SIZE = 768 * 1024
DEFAULT_FLUSH_INTERVAL_MS = 1000.0
# Metadata record and attachment names that fes_sim's tools look for.
ROSBAG2_METADATA = 'rosbag2'
SCENARIO_METADATA = 'scenario'
SCENARIO_ATTACHMENT = 'scenario.yaml'
_CDR_LE = b'\x00\x01'
# How often the background writer takes the queued messages (s, wall) [chosen: a few
# hundred messages of a 1 kHz run per batch, so that the thread takes the GIL seldom,
# and little is queued when a writer is killed].
BACKGROUND_PERIOD_S = 0.005

PathLike = Union[str, 'os.PathLike[str]']


class _Topic:
    __slots__ = ('name', 'type', 'channel_id', 'qos', 'type_hash', 'count', 'sequence')

    def __init__(self, name: str, type_name: str, channel_id: int,
                 qos: Sequence[QosProfile], hash_string: str) -> None:
        self.name = name
        self.type = type_name
        self.channel_id = channel_id
        self.qos = tuple(qos)
        self.type_hash = hash_string
        self.count = 0
        self.sequence = 0


class McapWriter:
    """Write ROS 2 messages (CDR bytes) to ``path`` as a rosbag2-style MCAP file.

    compression: ``'zstd'``, ``'lz4'`` or ``'none'`` (per chunk).
    chunk_size: bytes of records after which a chunk is closed.
    flush_interval_ms: log time (ms) after which a chunk is closed and flushed,
    bounding what a killed writer loses; ``None`` closes chunks by size only.
    fsync: also fsync the file after each chunk.
    ament_prefixes: where to find message definitions (default
    ``$AMENT_PREFIX_PATH``).
    background: encode, compress and write in a thread of its own (True),
    or hand that to a process of its own (``'process'``; module docstring);
    an error there is raised by the next call, or by close.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, path: PathLike, compression: str = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval_ms: Optional[float] = DEFAULT_FLUSH_INTERVAL_MS,
                 fsync: bool = False, ros_distro: str = ROS_DISTRO,
                 ament_prefixes: Optional[Sequence[PathLike]] = None,
                 background: 'bool | str' = False) -> None:
        if background not in (False, True, 'process'):
            raise ValueError(f"McapWriter background: must be False, True or 'process', "
                             f'got {background!r}')
        if compression not in COMPRESSION:
            raise ValueError(f'McapWriter compression: {compression!r} is not one of '
                             f'{sorted(COMPRESSION)}')
        if not isinstance(chunk_size, int) or chunk_size < 1:
            raise ValueError(f'McapWriter chunk_size: must be a positive integer (bytes), '
                             f'got {chunk_size!r}')
        if flush_interval_ms is not None and not flush_interval_ms > 0:
            raise ValueError(f'McapWriter flush_interval_ms: must be > 0 (ms) or None, '
                             f'got {flush_interval_ms!r}')
        self.path = Path(path)
        self.compression = compression
        self.chunk_size = chunk_size
        self.flush_interval_ns = (None if flush_interval_ms is None
                                  else int(round(flush_interval_ms * 1e6)))
        self._fsync = fsync
        self._ros_distro = ros_distro
        self._ament_prefixes = ament_prefixes
        self._topics: dict[str, _Topic] = {}
        self._schema_ids: dict[str, int] = {}
        self._custom_data: dict[str, str] = {}
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._chunks = ChunkRule(chunk_size, self.flush_interval_ns)
        # Chunks closed (in line or by the thread; a file process keeps its own count).
        self.chunks_flushed = 0
        self._closed = False
        # Background writing: queued (channel id, sequence, log ns, publish ns, payload),
        # the lock whoever writes to the file holds, the thread and its error.
        self._queue: deque = deque()
        self._lock = threading.Lock()
        self._thread: Optional[threading.Thread] = None
        self._stop = threading.Event()
        self._error: Optional[BaseException] = None
        self._remote: Optional[RemoteFile] = None
        if background == 'process':
            self._remote = RemoteFile(str(self.path), compression, chunk_size,
                                      self.flush_interval_ns, fsync)
            self._writer: 'Writer | RemoteFile' = self._remote
        else:
            self._stream: BinaryIO = open(self.path, 'wb')
            try:
                # Chunks are closed here (size or log time), never by mcap itself.
                self._writer = Writer(self._stream, chunk_size=2**62,
                                      compression=COMPRESSION[compression])
            except BaseException:
                self._stream.close()
                raise
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._flush_stream()
        if background is True:
            self._thread = threading.Thread(target=self._run_background, daemon=True,
                                            name=f'mcap writer {self.path.name}')
            self._thread.start()

    def _run_background(self) -> None:
        """Write what is queued, every BACKGROUND_PERIOD_S (the background thread)."""
        while not self._stop.wait(BACKGROUND_PERIOD_S):
            try:
                with self._lock:
                    self._drain()
            except BaseException as err:  # noqa: B902 (raised again in the caller's thread)
                self._error = err
                return

    def _flush_stream(self) -> None:
        """Hand what is written to the operating system (the file process: in order)."""
        if self._remote is not None:
            self._remote.flush_stream()
        else:
            self._stream.flush()

    def _sync(self) -> None:
        """Flush the file and fsync it."""
        if self._remote is not None:
            self._remote.fsync()
        else:
            self._stream.flush()
            os.fsync(self._stream.fileno())

    def _drain(self) -> None:
        """Write every queued message (the caller holds the lock)."""
        queue = self._queue
        while queue:
            self._add(*queue.popleft())

    def _raise_background_error(self) -> None:
        if self._error is not None:
            raise ValueError(f'McapWriter: {self.path}: writing failed in the background: '
                             f'{self._error}') from self._error
        if self._remote is not None and self._remote.error:
            raise ValueError(f'McapWriter: {self.path}: the file process failed: '
                             f'{self._remote.error}')

    @contextmanager
    def _file(self) -> Iterator[None]:
        """Hold the file: what the background thread had queued is written first."""
        self._raise_background_error()
        if self._thread is None:
            yield
            if self._remote is not None:
                self._remote.send()
            return
        with self._lock:
            self._drain()
            yield

    def __enter__(self) -> 'McapWriter':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {name: topic.count for name, topic in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(topic.count for topic in self._topics.values())

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type (``pkg/msg/Type``)."""
        return {name: topic.type for name, topic in self._topics.items()}

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise ValueError(f'McapWriter.{what}: {self.path} is already closed')

    def add_topic(self, name: str, type_name: str,
                  qos: Union[QosProfile, Sequence[QosProfile], None] = None,
                  schema_text: Optional[str] = None,
                  type_description_hash: Optional[str] = None) -> int:
        """Register topic ``name`` of ``type_name`` (``pkg/msg/Type``); return its channel id.

        qos: the offered profile(s) (default: :class:`QosProfile` defaults).
        schema_text / type_description_hash: override the ament index look-up.
        Registering a topic again with the same type and QoS returns its id.
        """
        self._check_open('add_topic')
        if not isinstance(name, str) or not name:
            raise ValueError(f'McapWriter.add_topic: topic name must be a non-empty string, '
                             f'got {name!r}')
        type_name = full_type_name(type_name)
        profiles = ((QosProfile(),) if qos is None
                    else (qos,) if isinstance(qos, QosProfile) else tuple(qos))
        if name in self._topics:
            topic = self._topics[name]
            if topic.type != type_name or topic.qos != profiles:
                raise ValueError(f'McapWriter.add_topic: topic {name!r} is already registered '
                                 f'as {topic.type} with other settings')
            return topic.channel_id
        text = None
        if type_name not in self._schema_ids:
            text = (schema_text if schema_text is not None
                    else ros2msg_schema(type_name, self._ament_prefixes))
        hash_string = (type_description_hash if type_description_hash is not None
                       else type_hash(type_name, self._ament_prefixes))
        with self._file():
            if text is not None:
                self._schema_ids[type_name] = self._writer.register_schema(
                    name=type_name, encoding=SCHEMA_ENCODING, data=text.encode('utf-8'))
            channel_id = self._writer.register_channel(
                topic=name, message_encoding=MESSAGE_ENCODING,
                schema_id=self._schema_ids[type_name],
                metadata={'offered_qos_profiles': offered_qos_profiles_yaml(profiles),
                          'topic_type_hash': hash_string})
        self._topics[name] = _Topic(name, type_name, channel_id, profiles, hash_string)
        return channel_id

    def write(self, topic: str, cdr_bytes: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Append one serialized message to ``topic``.

        log_time_ns: receive time (ns); publish_time_ns: send time (ns),
        default ``log_time_ns``. ``cdr_bytes`` must start with the little-endian
        CDR encapsulation header (``00 01``), as rclpy's serialize_message output.
        """
        try:
            entry = self._topics[topic]
        except KeyError:
            self._check_open('write')
            raise ValueError(f'McapWriter.write: topic {topic!r} is not registered '
                             f'(add_topic first; known: {sorted(self._topics)})') from None
        self._check_open('write')
        if cdr_bytes[:2] != _CDR_LE:
            raise ValueError(f'McapWriter.write: topic {topic!r}: payload does not start with '
                             f'the CDR little-endian header 00 01 (got {bytes(cdr_bytes[:4])!r})')
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        if log_time_ns < 0 or publish_time_ns < 0:
            raise ValueError(f'McapWriter.write: topic {topic!r}: times must be >= 0 ns, got '
                             f'log {log_time_ns}, publish {publish_time_ns}')
        self._raise_background_error()
        self._take(entry, log_time_ns, publish_time_ns, cdr_bytes)

    def _take(self, entry: _Topic, log_time_ns: int, publish_time_ns: int,
              cdr_bytes: bytes) -> None:
        """Count a checked message of ``entry``'s topic, then add it (in line) or queue it."""
        sequence = entry.sequence & 0xFFFFFFFF
        entry.sequence += 1
        entry.count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if self._end_ns is None or log_time_ns > self._end_ns:
            self._end_ns = log_time_ns
        if self._remote is not None:
            # Framed as it comes; the file process closes the chunks (its ChunkRule).
            self._remote.add_message(entry.channel_id, sequence, log_time_ns, publish_time_ns,
                                     cdr_bytes)
        elif self._thread is None:
            self._add(entry.channel_id, sequence, log_time_ns, publish_time_ns, cdr_bytes)
        else:
            self._queue.append((entry.channel_id, sequence, log_time_ns, publish_time_ns,
                                cdr_bytes))

    def appender(self, topic: str) -> Callable[[bytes, int], None]:
        """Return ``append(cdr_bytes, log_time_ns)``: :meth:`write` to ``topic``, unchecked.

        For a caller that vouches for its payloads (CDR little-endian, as its
        own publishers made them) and its log times (>= 0 ns, publish time the
        same): counted and queued as :meth:`write` does, without the checks;
        what comes after :meth:`close` is dropped, and a background error is
        raised by the next checked call. ValueError if the topic is not
        registered.
        """
        try:
            entry = self._topics[topic]
        except KeyError:
            raise ValueError(f'McapWriter.appender: topic {topic!r} is not registered') from None
        if self._remote is None:
            take = self._take

            def append(cdr_bytes: bytes, log_time_ns: int) -> None:
                if not self._closed:
                    take(entry, log_time_ns, log_time_ns, cdr_bytes)
            return append
        # A file process: _take and its add_message in line, in one call (a recorder's
        # taps: a message a step each).
        frames, send, channel_id = self._remote.frames, self._remote.send, entry.channel_id

        def append_framed(cdr_bytes: bytes, log_time_ns: int) -> None:
            if self._closed:
                return
            sequence = entry.sequence
            entry.sequence = sequence + 1
            entry.count += 1
            start, end = self._start_ns, self._end_ns
            if start is None or log_time_ns < start:
                self._start_ns = log_time_ns
            if end is None or log_time_ns > end:
                self._end_ns = log_time_ns
            frames.append(message_frame(channel_id, sequence & 0xFFFFFFFF, log_time_ns,
                                        log_time_ns, len(cdr_bytes)))
            frames.append(cdr_bytes)
            if len(frames) >= BATCH_FRAMES:
                send(False)
        return append_framed

    def hand_over(self, wait: bool = False) -> None:
        """Give a file process what is queued for it (else nothing).

        wait: until its pipe took everything; else what it takes now. Bounds
        what a killed caller loses when it writes seldom (a paused run): call
        it now and then.
        """
        if self._remote is not None and not self._closed:
            self._remote.send(wait=wait)

    def _add(self, channel_id: int, sequence: int, log_time_ns: int, publish_time_ns: int,
             cdr_bytes: bytes) -> None:
        """Add one message record to the open chunk; close the chunk when it is due."""
        self._writer.add_message(channel_id=channel_id, log_time=log_time_ns,
                                 data=cdr_bytes, publish_time=publish_time_ns,
                                 sequence=sequence)
        if self._chunks.add(log_time_ns, len(cdr_bytes)):
            self._flush()

    def flush(self) -> None:
        """Close the open chunk (if it has messages) and hand everything to the OS."""
        self._check_open('flush')
        with self._file():
            self._flush()

    def _flush(self) -> None:
        had_messages = self._chunks.start_ns is not None
        self._writer.flush()
        if self._fsync:
            self._sync()
        self._chunks.reset()
        if had_messages:
            self.chunks_flushed += 1

    def add_attachment(self, name: str, data: bytes, media_type: str = 'application/octet-stream',
                       log_time_ns: Optional[int] = None,
                       create_time_ns: Optional[int] = None) -> None:
        """Attach a file (e.g. the scenario YAML) to the recording.

        log_time_ns defaults to the first message's log time (0 before any);
        create_time_ns to the wall clock now.
        """
        self._check_open('add_attachment')
        if not isinstance(name, str) or not name:
            raise ValueError(f'McapWriter.add_attachment: name must be a non-empty string, '
                             f'got {name!r}')
        if isinstance(data, str):
            raise ValueError(f'McapWriter.add_attachment: {name}: data must be bytes, not str '
                             f'(encode it first)')
        with self._file():
            self._writer.add_attachment(
                create_time=time.time_ns() if create_time_ns is None else int(create_time_ns),
                log_time=(self._start_ns or 0) if log_time_ns is None else int(log_time_ns),
                name=name, media_type=media_type, data=bytes(data))
            self._flush_stream()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record ``name`` with string keys and values."""
        self._check_open('add_metadata')
        if not isinstance(name, str) or not name:
            raise ValueError(f'McapWriter.add_metadata: name must be a non-empty string, '
                             f'got {name!r}')
        if name == ROSBAG2_METADATA:
            raise ValueError(f'McapWriter.add_metadata: {name!r} is written by close(); use '
                             f'set_custom_data() to add to it')
        for key, value in data.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise ValueError(f'McapWriter.add_metadata: {name}: keys and values must be '
                                 f'strings, got {key!r}: {value!r}')
        with self._file():
            self._writer.add_metadata(name=name, data=dict(data))
            self._flush_stream()

    def add_scenario(self, name: str, text: Optional[str] = None,
                     description: str = '') -> None:
        """Record which scenario ran: metadata ``scenario`` and, if given, its YAML text."""
        fields = {'name': name}
        if description:
            fields['description'] = description
        self.add_metadata(SCENARIO_METADATA, fields)
        if text is not None:
            self.add_attachment(SCENARIO_ATTACHMENT, text.encode('utf-8'), 'application/yaml')

    def set_custom_data(self, key: str, value: str) -> None:
        """Set ``custom_data[key]`` of the bag metadata written on close."""
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(f'McapWriter.set_custom_data: key and value must be strings, '
                             f'got {key!r}: {value!r}')
        self._custom_data[key] = value

    def bag_metadata(self, relative_file_path: Optional[str] = None) -> dict:
        """Return the bag metadata (format 9) of what has been written, as a mapping."""
        start = self._start_ns if self._start_ns is not None else 0
        duration = (self._end_ns - self._start_ns) if self._start_ns is not None else 0
        name = relative_file_path or self.path.name
        return {
            'version': BAG_FORMAT_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self.message_count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': topic.name,
                    'type': topic.type,
                    'serialization_format': MESSAGE_ENCODING,
                    'offered_qos_profiles': [p.as_dict() for p in topic.qos],
                    'type_description_hash': topic.type_hash},
                 'message_count': topic.count}
                for topic in self._topics.values()],
            # MCAP compresses chunks itself; rosbag2's own compression is off.
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [name],
            'files': [{'path': name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': self.message_count}],
            'custom_data': dict(self._custom_data),
            'ros_distro': self._ros_distro,
        }

    def write_bag_metadata_yaml(self, directory: Optional[PathLike] = None) -> Path:
        """Write ``metadata.yaml`` (bag format 9) into ``directory`` (default: the file's).

        Makes the directory a rosbag2 bag that ``ros2 bag info`` and rosbags'
        directory reader open. The file must be in ``directory``. Written under
        a temporary name and renamed, so it is never half-written.
        """
        directory = self.path.parent if directory is None else Path(directory)
        if self.path.resolve().parent != directory.resolve():
            raise ValueError(f'write_bag_metadata_yaml: {self.path} is not in {directory}')
        text = dump_yaml({'rosbag2_bagfile_information': self.bag_metadata()}) + '\n'
        target = directory / 'metadata.yaml'
        tmp = directory / f'.metadata.yaml.{os.getpid()}.tmp'
        try:
            tmp.write_text(text, encoding='utf-8')
            os.replace(tmp, target)
        finally:
            if tmp.exists():
                tmp.unlink()
        return target

    def close(self) -> None:
        """Finalise the file: last chunk, the ``rosbag2`` metadata record, summary, footer.

        Safe to call twice.
        """
        if self._closed:
            return
        try:
            if self._thread is not None:
                self._stop.set()
                self._thread.join()
                self._raise_background_error()
                self._drain()
            self._writer.flush()
            self._writer.add_metadata(
                name=ROSBAG2_METADATA,
                data={'serialized_metadata': dump_yaml(self.bag_metadata())})
            self._writer.finish()
            if self._fsync:
                self._sync()
            else:
                self._flush_stream()
        finally:
            self._closed = True
            if self._remote is not None:
                self._remote.close()
            else:
                self._stream.close()
