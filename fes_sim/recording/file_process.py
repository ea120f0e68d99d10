"""An MCAP file written by a process of its own: ``McapWriter(..., background='process')``.

The recorder of a run in one process shares that process's interpreter lock
with every node: the records ``mcap`` builds in Python (about 11 us a
message) would take it from the lockstep even on a thread of their own.
Here the writer's calls on ``mcap``'s :class:`~mcap.writer.Writer` and on
the file are operations, queued in order and sent in batches (pickled,
length-prefixed, through a pipe) to a child process,
``python -m fes_sim.recording.file_process PATH COMPRESSION``, that owns
the file and applies them: on a machine with a core to spare, the
recording's file work costs the run's process the batches' hand-over only.

What the file holds is what the same calls would write in process, record
for record: the child closes chunks by the writer's rule (:class:`ChunkRule`)
as it adds the messages, so that the caller hands them over as they were
queued, one tuple each. The schema and channel ids are known to the caller at once:
``mcap`` numbers both from 1 in the order registered, and the child checks
that its ids are the same. A child that fails (a full disk) exits with its
error on stdout; the next send or :meth:`RemoteFile.close` raises it. A
parent that dies leaves the child the end of its pipe: the child closes the
open chunk and the file stays a readable partial recording (no summary),
as a killed writer's in process.
"""

import os
import pickle
import struct
import subprocess
import sys
from typing import Any, BinaryIO, Optional

from mcap.writer import CompressionType, Writer

# The chunk compressions by name.
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               'none': CompressionType.NONE}
# The length prefix of a batch (bytes, little-endian unsigned 64-bit).
_LENGTH = struct.Struct('<Q')
# How long close waits for the child to finish the file (s, wall) [chosen: a large
# recording's last chunk and summary take well under a second].
CLOSE_TIMEOUT_S = 60.0
# Bytes a Message record adds to its payload inside a chunk (opcode, length,
# channel id, sequence, log time, publish time).
MESSAGE_RECORD_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8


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


class FileProcessError(OSError):
    """The child writing the file failed; the message is its error."""


class RemoteFile:
    """Stands for ``mcap``'s Writer and the file of a :class:`~fes_sim.recording.McapWriter`.

    Each call is queued as an operation; :meth:`send` hands the queue to the
    child. Only the calls :class:`~fes_sim.recording.writer.McapWriter` makes.
    """

    def __init__(self, path: str, compression: str, chunk_size: int,
                 flush_interval_ns: Optional[int], fsync: bool) -> None:
        # The path is checked here, so that a bad one fails in the caller: the child
        # opens it again (truncating this empty file).
        open(path, 'wb').close()
        self._ops: list[tuple] = []
        self._error = ''          # the child's error, once it failed
        self._schemas = 0
        self._channels = 0
        interval = 'none' if flush_interval_ns is None else str(int(flush_interval_ns))
        self._child: Optional[subprocess.Popen] = subprocess.Popen(
            [sys.executable, '-m', 'fes_sim.recording.file_process', path, compression,
             str(int(chunk_size)), interval, '1' if fsync else '0'],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
            close_fds=True)

    # -- mcap.writer.Writer's calls ----------------------------------------------------

    def start(self, profile: str, library: str) -> None:
        self._ops.append(('start', profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        self._schemas += 1
        self._ops.append(('schema', self._schemas, name, encoding, data))
        return self._schemas

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict) -> int:
        self._channels += 1
        self._ops.append(('channel', self._channels, topic, message_encoding, schema_id,
                          metadata))
        return self._channels

    def add_messages(self, messages: list) -> None:
        """Queue messages (channel id, sequence, log ns, publish ns, payload): the child chunks.

        A message is a tuple that starts with an int (the other operations with a name).
        """
        self._ops.extend(messages)

    def add_attachment(self, **kwargs: Any) -> None:
        self._ops.append(('attachment', kwargs))

    def add_metadata(self, name: str, data: dict) -> None:
        self._ops.append(('metadata', name, data))

    def flush(self) -> None:
        """Close the open chunk (``Writer.flush``)."""
        self._ops.append(('chunk',))

    def finish(self) -> None:
        self._ops.append(('finish',))

    # -- the stream's ------------------------------------------------------------------

    def flush_stream(self) -> None:
        self._ops.append(('flush',))

    def fsync(self) -> None:
        self._ops.append(('fsync',))

    # -- the pipe ------------------------------------------------------------------------

    def send(self) -> None:
        """Hand the queued operations to the child; FileProcessError if it failed."""
        if not self._ops:
            return
        ops, self._ops = self._ops, []
        if self._child is None:
            raise FileProcessError(self._error or 'the file is closed')
        data = pickle.dumps(ops, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            stdin = self._child.stdin
            stdin.write(_LENGTH.pack(len(data)))
            stdin.write(data)
            stdin.flush()
        except (BrokenPipeError, ValueError):
            raise FileProcessError(self._failure()) from None

    def close(self) -> None:
        """Send what is queued, let the child close the file and wait for it."""
        if self._child is None:
            if self._error:
                raise FileProcessError(self._error)
            return
        child = self._child
        self._ops.append(('close',))
        self.send()
        try:
            out, _ = child.communicate(timeout=CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            child.kill()
            child.communicate()
            self._child = None
            raise FileProcessError(f'the file process did not finish within '
                                   f'{CLOSE_TIMEOUT_S:g} s') from None
        self._child = None
        if child.returncode != 0:
            raise FileProcessError(out.decode('utf-8', 'replace').strip()
                                   or f'the file process exited with {child.returncode}')

    def _failure(self) -> str:
        """Return (and keep) the error of a child that stopped taking operations."""
        child = self._child
        self._child = None
        try:
            out, _ = child.communicate(timeout=CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            child.kill()
            child.communicate()
            out = b''
        self._error = (out.decode('utf-8', 'replace').strip()
                       or f'the file process exited with {child.returncode}')
        return self._error


def _sync(stream: BinaryIO) -> None:
    stream.flush()
    os.fsync(stream.fileno())


def _apply(ops: list, stream: BinaryIO, writer: Any, rule: ChunkRule, fsync: bool) -> bool:
    """Apply one batch to ``writer`` and ``stream``; return False after ``close``."""
    add_message = writer.add_message
    for op in ops:
        head = op[0]
        if type(head) is int:
            add_message(channel_id=head, sequence=op[1], log_time=op[2], publish_time=op[3],
                        data=op[4])
            if rule.add(op[2], len(op[4])):
                writer.flush()
                if fsync:
                    _sync(stream)
                rule.reset()
        elif head == 'chunk':
            writer.flush()
            rule.reset()
        elif head == 'flush':
            stream.flush()
        elif head == 'fsync':
            _sync(stream)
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
            return False
        else:
            raise RuntimeError(f'unknown operation {head!r}')
    return True


def _read_exactly(source: BinaryIO, n: int) -> Optional[bytes]:
    data = source.read(n)
    return data if data is not None and len(data) == n else None


def main(argv: 'list[str] | None' = None) -> int:
    """Apply the batches read from stdin to PATH until ``close`` or stdin ends (the child)."""
    path, compression, chunk_size, interval, fsync = (sys.argv[1:] if argv is None else argv)
    rule = ChunkRule(int(chunk_size), None if interval == 'none' else int(interval))
    source = sys.stdin.buffer
    stream = open(path, 'wb')
    try:
        # Chunks are closed by the operations (the parent's McapWriter), never by mcap.
        writer = Writer(stream, chunk_size=2**62, compression=COMPRESSION[compression])
        while True:
            head = _read_exactly(source, _LENGTH.size)
            if head is None:
                # The parent is gone: keep what it sent, as a killed writer would.
                writer.flush()
                return 0
            data = _read_exactly(source, _LENGTH.unpack(head)[0])
            if data is None or not _apply(pickle.loads(data), stream, writer, rule,
                                          fsync == '1'):
                if data is None:
                    writer.flush()
                return 0
    except Exception as err:  # noqa: B902 (the parent raises it: FileProcessError)
        sys.stdout.write(f'{path}: {type(err).__name__}: {err}\n')
        sys.stdout.flush()
        return 1
    finally:
        stream.close()


if __name__ == '__main__':
    sys.exit(main())
