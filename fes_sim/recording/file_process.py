"""An MCAP file written by a process of its own: ``McapWriter(..., background='process')``.

The recorder of a run in one process shares that process's interpreter lock
with every node: the records ``mcap`` builds in Python (about 11 us a
message) would take it from the lockstep even on a thread of their own.
Here the writer's calls on ``mcap``'s :class:`~mcap.writer.Writer` and on
the file are frames, queued in order and handed in batches to a pipe to a
child process, ``python -m fes_sim.recording.file_process PATH COMPRESSION
CHUNK_SIZE INTERVAL FSYNC``, that owns the file and applies them: on a
machine with a core to spare, the recording's file work costs the run's
process the framing and a pipe write a batch. A message is one frame, a
header packed in one call (kind, length, channel id, sequence, log and
publish times) and the payload as given; the rare other operations
(schemas, channels, attachments, metadata, chunk and stream flushes) are a
pickled frame each. No thread and no wake-up per batch: the caller writes
the pipe without waiting (what a full pipe does not take waits for the next
batch), and the child takes what the pipe holds every CHILD_POLL_S, so
that a batch costs the caller a copy into the pipe and never a switch to
the child (on the 2-core machine a child woken by each batch cost the run
as much as its work).

What the file holds is what the same calls would write in process, record
for record: the child closes chunks by the writer's rule (:class:`ChunkRule`)
as it adds the messages, so that the caller hands them over as they were
queued. The schema and channel ids are known to the caller at once:
``mcap`` numbers both from 1 in the order registered, and the child checks
that its ids are the same. A child that fails (a full disk) exits with its
error on stdout; the next send or :meth:`RemoteFile.close` raises it. A
parent that dies leaves the child the end of its pipe: the child closes the
open chunk and the file stays a readable partial recording (no summary),
as a killed writer's in process.
"""

from collections import deque
import fcntl
import os
import pickle
import select
import struct
import subprocess
import sys
import time
from typing import Any, BinaryIO, Optional

from mcap.writer import CompressionType, Writer

# The chunk compressions by name.
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               'none': CompressionType.NONE}
# How long close waits for the child to finish the file (s, wall) [chosen: a large
# recording's last chunk and summary take well under a second].
CLOSE_TIMEOUT_S = 60.0
# Bytes a Message record adds to its payload inside a chunk (opcode, length,
# channel id, sequence, log time, publish time).
MESSAGE_RECORD_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8
# A frame on the pipe: its kind, then the length of what follows (bytes), little-endian.
_FRAME = struct.Struct('<BI')
# A message frame's header: the frame's, then channel id, sequence, log time (ns) and
# publish time (ns), the fields of mcap's Message record before its data.
_MESSAGE = struct.Struct('<BIHIQQ')
_MESSAGE_FIELDS = _MESSAGE.size - _FRAME.size
_KIND_MESSAGE = 1
_KIND_OPERATION = 2
# The pipe's capacity asked for (bytes; Linux grants up to /proc/sys/fs/pipe-max-size,
# 1 MiB by default) [chosen: the most it grants; a 1 kHz run's states fill it in
# some 30 ms, three times CHILD_POLL_S].
PIPE_SIZE = 1 << 20
# The most the child reads from the pipe at once (bytes).
_READ_SIZE = PIPE_SIZE
# How long the child sleeps when the pipe was empty (s) [chosen: well within the time
# a 1 kHz run takes to fill PIPE_SIZE; measured: 10 ms cost the swing-up in one process
# 33.1 us a step where a child woken by every batch cost 35-36 us, and 50 ms let the pipe
# fill (83 us)].
CHILD_POLL_S = 0.01
# The queued frames go to the pipe once there are this many (a message is two frames)
# [chosen: about 100 steps of a run's states, some 100 kB a pipe write; with the frames
# the pipe has not taken, what a killed caller loses beside the open chunk, unless it
# hands them over sooner (McapWriter.hand_over)].
BATCH_FRAMES = 256
# Bytes the pipe has not taken beyond which a batch waits for the child [chosen: a slow
# disk holds the caller up rather than its memory growing without bound].
MAX_UNSENT = 64 << 20
# How long a send that waits for the pipe sleeps between tries at most (s).
SELECT_S = 0.1


class ChunkRule:
    """When the open chunk closes: at ``chunk_size`` bytes of records or ``flush_interval_ns``.

    The log time a chunk may span (ns; None: it closes by size only), from
    its first message's.
    """

    def __init__(self, chunk_size: int, flush_interval_ns: Optional[int]) -> None:
        self.chunk_size = chunk_size
        self.flush_interval_ns = flush_interval_ns
        self.reset()

    def reset(self) -> None:
        """Start a new chunk."""
        self.bytes = 0
        self.start_ns: Optional[int] = None

    def add(self, log_time_ns: int, size: int) -> bool:
        """Count a message of ``size`` payload bytes; return whether the chunk is due to close."""
        if self.start_ns is None:
            self.start_ns = log_time_ns
        self.bytes += size + MESSAGE_RECORD_OVERHEAD
        return self.bytes >= self.chunk_size or (
            self.flush_interval_ns is not None
            and log_time_ns - self.start_ns >= self.flush_interval_ns)


def message_frame(channel_id: int, sequence: int, log_time_ns: int, publish_time_ns: int,
                  size: int) -> bytes:
    """Return the header frame of a message of ``size`` payload bytes (its payload follows)."""
    return _MESSAGE.pack(_KIND_MESSAGE, _MESSAGE_FIELDS + size, channel_id, sequence,
                         log_time_ns, publish_time_ns)


class FileProcessError(OSError):
    """The child writing the file failed; the message is its error."""


class RemoteFile:
    """Stands for ``mcap``'s Writer and the file of a :class:`~fes_sim.recording.McapWriter`.

    Each call is framed and queued in order; a batch goes to the pipe when it
    is due (BATCH_FRAMES) or on :meth:`send`. Only the calls
    :class:`~fes_sim.recording.writer.McapWriter` makes, from one thread.
    """

    def __init__(self, path: str, compression: str, chunk_size: int,
                 flush_interval_ns: Optional[int], fsync: bool) -> None:
        # The path is checked here, so that a bad one fails in the caller: the child
        # opens it again (truncating this empty file).
        open(path, 'wb').close()
        self._frames: list[bytes] = []
        self._unsent: deque = deque()       # memoryviews the pipe has not taken, in order
        self._unsent_bytes = 0
        self._error = ''          # the child's error, once it failed
        self._schemas = 0
        self._channels = 0
        interval = 'none' if flush_interval_ns is None else str(int(flush_interval_ns))
        self._child: Optional[subprocess.Popen] = subprocess.Popen(
            [sys.executable, '-m', 'fes_sim.recording.file_process', path, compression,
             str(int(chunk_size)), interval, '1' if fsync else '0'],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            close_fds=True)
        self._fd = self._child.stdin.fileno()
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, PIPE_SIZE)
        except (AttributeError, OSError):
            pass            # not Linux, or above the system's limit: the default pipe
        os.set_blocking(self._fd, False)

    def _operation(self, *op: Any) -> None:
        data = pickle.dumps(op, protocol=pickle.HIGHEST_PROTOCOL)
        self._frames.append(_FRAME.pack(_KIND_OPERATION, len(data)) + data)

    # -- mcap.writer.Writer's calls ----------------------------------------------------

    def start(self, profile: str, library: str) -> None:
        self._operation('start', profile, library)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._schemas += 1
        self._operation('schema', self._schemas, name, encoding, data)
        return self._schemas

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict) -> int:
        self._channels += 1
        self._operation('channel', self._channels, topic, message_encoding, schema_id,
                        metadata)
        return self._channels

    def add_message(self, channel_id: int, sequence: int, log_time_ns: int,
                    publish_time_ns: int, data: bytes) -> None:
        """Queue one message (the child adds it and closes the chunks: its ChunkRule)."""
        frames = self._frames
        frames.append(message_frame(channel_id, sequence, log_time_ns, publish_time_ns,
                                    len(data)))
        frames.append(data)
        if len(frames) >= BATCH_FRAMES:
            self.send(wait=False)

    @property
    def frames(self) -> list:
        """The frames queued, for a caller that frames messages itself (:func:`message_frame`).

        It appends a message's two frames, then calls ``send(False)`` once
        there are BATCH_FRAMES.
        """
        return self._frames

    def add_attachment(self, **kwargs: Any) -> None:
        self._operation('attachment', kwargs)

    def add_metadata(self, name: str, data: dict) -> None:
        self._operation('metadata', name, data)

    def flush(self) -> None:
        """Close the open chunk (``Writer.flush``)."""
        self._operation('chunk')

    def finish(self) -> None:
        self._operation('finish')

    # -- the stream's ------------------------------------------------------------------

    def flush_stream(self) -> None:
        self._operation('flush')

    def fsync(self) -> None:
        self._operation('fsync')

    # -- the pipe ------------------------------------------------------------------------

    @property
    def error(self) -> str:
        """The child's error once it failed ('' while it works)."""
        return self._error

    def send(self, wait: bool = True) -> None:
        """Hand the queued frames to the child; FileProcessError if it failed.

        wait: until the pipe took them all; else what the pipe does not take
        now waits for the next send (unless more than MAX_UNSENT bytes wait),
        and a child that failed raises nothing here: its :attr:`error` stays
        for the caller's next checked call (the frames are dropped), so that
        a batch handed over from a publisher's tap never raises in the
        publisher.
        """
        frames, unsent = self._frames, self._unsent
        if frames:
            batch = memoryview(b''.join(frames))
            frames.clear()
            unsent.append(batch)
            self._unsent_bytes += len(batch)
        if not unsent:
            return
        if self._child is None:
            if not wait:
                unsent.clear()
                self._unsent_bytes = 0
                return
            raise FileProcessError(self._error or 'the file is closed')
        wait = wait or self._unsent_bytes > MAX_UNSENT
        try:
            while unsent:
                head = unsent[0]
                try:
                    written = os.write(self._fd, head)
                except BlockingIOError:
                    if not wait:
                        return
                    select.select([], [self._fd], [], SELECT_S)
                    continue
                self._unsent_bytes -= written
                if written == len(head):
                    unsent.popleft()
                else:
                    unsent[0] = head[written:]
        except OSError:     # BrokenPipeError: the child is gone
            error = self._failure()
            if wait:
                raise FileProcessError(error) from None
            unsent.clear()
            self._unsent_bytes = 0

    def close(self) -> None:
        """Send what is queued, let the child close the file and wait for it."""
        if self._child is None:
            if self._error:
                raise FileProcessError(self._error)
            return
        self._operation('close')
        self.send()
        code, error = self._wait_child()
        if code is None:
            raise FileProcessError(f'the file process did not finish within '
                                   f'{CLOSE_TIMEOUT_S:g} s')
        if code != 0:
            raise FileProcessError(error)

    def _failure(self) -> str:
        """Return (and keep) the error of a child that stopped taking operations."""
        _, self._error = self._wait_child()
        return self._error

    def _wait_child(self) -> tuple[Optional[int], str]:
        """Close the child's pipe and wait for it (CLOSE_TIMEOUT_S, else it is killed).

        Returns its exit code (None if it had to be killed) and its error: what
        it wrote, else its exit code in words.
        """
        child, self._child = self._child, None
        os.set_blocking(self._fd, True)
        try:
            out, _ = child.communicate(timeout=CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            child.kill()
            child.communicate()
            return None, f'the file process exited with {child.returncode}'
        return child.returncode, (out.decode('utf-8', 'replace').strip()
                                  or f'the file process exited with {child.returncode}')


def _sync(stream: BinaryIO) -> None:
    stream.flush()
    os.fsync(stream.fileno())


class _File:
    """The child's end: ``mcap``'s writer on the file, with the writer's chunk rule."""

    def __init__(self, stream: BinaryIO, compression: str, rule: ChunkRule,
                 fsync: bool) -> None:
        self.stream = stream
        # Chunks are closed by the frames (the caller's McapWriter's rule), never by mcap.
        self.writer = Writer(stream, chunk_size=2**62, compression=COMPRESSION[compression])
        self.rule = rule
        self.fsync = fsync
        self.closed = False

    def apply(self, data: bytearray) -> int:
        """Apply every whole frame at the start of ``data``; return the bytes they took."""
        add_message, rule = self.writer.add_message, self.rule
        message, frame = _MESSAGE.unpack_from, _FRAME.unpack_from
        offset, end = 0, len(data)
        while not self.closed and end - offset >= _FRAME.size:
            kind, length = frame(data, offset)
            stop = offset + _FRAME.size + length
            if stop > end:
                break
            if kind == _KIND_MESSAGE:
                _, _, channel_id, sequence, log_ns, publish_ns = message(data, offset)
                payload = bytes(data[offset + _MESSAGE.size:stop])
                add_message(channel_id=channel_id, sequence=sequence, log_time=log_ns,
                            publish_time=publish_ns, data=payload)
                if rule.add(log_ns, len(payload)):
                    self.close_chunk()
            elif kind == _KIND_OPERATION:
                self.operation(pickle.loads(data[offset + _FRAME.size:stop]))
            else:
                raise RuntimeError(f'unknown frame kind {kind}')
            offset = stop
        return offset

    def close_chunk(self) -> None:
        self.writer.flush()
        if self.fsync:
            _sync(self.stream)
        self.rule.reset()

    def operation(self, op: tuple) -> None:
        head, writer = op[0], self.writer
        if head == 'chunk':
            writer.flush()
            self.rule.reset()
        elif head == 'flush':
            self.stream.flush()
        elif head == 'fsync':
            _sync(self.stream)
        elif head == 'schema':
            got = writer.register_schema(name=op[2], encoding=op[3], data=op[4])
            if got != op[1]:
                raise RuntimeError(f'schema {op[2]}: id {got}, the writer expected {op[1]}')
        elif head == 'channel':
            got = writer.register_channel(topic=op[2], message_encoding=op[3],
                                          schema_id=op[4], metadata=op[5])
            if got != op[1]:
                raise RuntimeError(f'channel {op[2]}: id {got}, the writer expected {op[1]}')
        elif head == 'attachment':
            writer.add_attachment(**op[1])
        elif head == 'metadata':
            writer.add_metadata(name=op[1], data=op[2])
        elif head == 'start':
            writer.start(profile=op[1], library=op[2])
        elif head == 'finish':
            writer.finish()
        elif head == 'close':
            self.closed = True
        else:
            raise RuntimeError(f'unknown operation {head!r}')


def main(argv: 'list[str] | None' = None) -> int:
    """Apply the frames read from stdin to PATH until ``close`` or stdin ends (the child)."""
    path, compression, chunk_size, interval, fsync = (sys.argv[1:] if argv is None else argv)
    rule = ChunkRule(int(chunk_size), None if interval == 'none' else int(interval))
    source = sys.stdin.buffer.fileno()
    os.set_blocking(source, False)
    stream = open(path, 'wb')
    try:
        file = _File(stream, compression, rule, fsync == '1')
        pending = bytearray()
        while not file.closed:
            try:
                data = os.read(source, _READ_SIZE)
            except BlockingIOError:
                time.sleep(CHILD_POLL_S)        # the pipe is empty (module docstring)
                continue
            if not data:
                # The caller is gone: keep what it sent, as a killed writer would.
                file.writer.flush()
                return 0
            pending += data
            del pending[:file.apply(pending)]
        return 0
    except Exception as err:  # noqa: B902 (the caller raises it: FileProcessError)
        sys.stdout.write(f'{path}: {type(err).__name__}: {err}\n')
        sys.stdout.flush()
        return 1
    finally:
        stream.close()


if __name__ == '__main__':
    sys.exit(main())
