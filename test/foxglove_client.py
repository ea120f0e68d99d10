"""A test client of Foxglove's WebSocket protocol, on the ``websockets`` package (test-only).

foxglove-sdk's server speaks the protocol of ``foxglove.websocket.v1`` under
the subprotocol name ``foxglove.sdk.v1`` (the only ones it accepts, with
``foxglove.sdk.v1.1``). Text frames are JSON with an ``op``; binary frames
start with an opcode: 1 message data (uint32 subscription id, uint64
timestamp ns, payload), 2 time (uint64 ns), little endian.

test/ is on sys.path (see conftest.py): ``from foxglove_client import FoxgloveClient``.
"""

import json
import socket
import struct
import threading
import time
from typing import Any, Callable, Optional, Sequence

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 1
TIME = 2
_MESSAGE_HEADER = struct.Struct('<BIQ')
_TIME = struct.Struct('<BQ')


def free_port() -> int:
    """Return a TCP port of 127.0.0.1 free a moment ago (the OS's choice)."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


class FoxgloveClient:
    """Connects to ``url`` (retrying until ``timeout_s``) and reads every frame on a thread.

    server_info: the serverInfo op; channels: topic -> its advertisement;
    messages: (subscription id, timestamp ns, payload); arrivals: the
    time.monotonic() each of them came; times: ns of each time frame;
    statuses: the status ops. :meth:`stall` stops reading (the
    frames pile up in the socket, as for a client on a slow link) until
    :meth:`resume`.
    """

    def __init__(self, url: str, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                # max_queue=1: a stalled reader stops the socket being read at once; no
                # keepalive pings, which a stalled reader would not answer.
                self._ws = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5,
                                   max_queue=1, max_size=None, ping_interval=None,
                                   legacy=True)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        self.server_info: Optional[dict] = None
        self.channels: dict[str, dict] = {}
        self.messages: list[tuple[int, int, bytes]] = []
        self.arrivals: list[float] = []
        self.times: list[int] = []
        self.statuses: list[dict] = []
        self.closed = threading.Event()
        self._reading = threading.Event()
        self._reading.set()
        self._subscriptions: dict[int, str] = {}
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            for frame in self._ws:
                self._reading.wait()
                if isinstance(frame, str):
                    self._on_text(json.loads(frame))
                elif frame[0] == MESSAGE_DATA:
                    sub, stamp = _MESSAGE_HEADER.unpack_from(frame)[1:]
                    self.messages.append((sub, stamp, bytes(frame[_MESSAGE_HEADER.size:])))
                    self.arrivals.append(time.monotonic())
                elif frame[0] == TIME:
                    self.times.append(_TIME.unpack_from(frame)[1])
        except ConnectionClosed:
            pass
        finally:
            self.closed.set()

    def _on_text(self, op: dict) -> None:
        if op['op'] == 'serverInfo':
            self.server_info = op
        elif op['op'] == 'advertise':
            for channel in op['channels']:
                self.channels[channel['topic']] = channel
        elif op['op'] == 'status':
            self.statuses.append(op)

    def wait_for(self, condition: Callable[[], Any], timeout_s: float = 30.0) -> Any:
        """Return ``condition()`` once true; AssertionError after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = condition()
            if value:
                return value
            assert time.monotonic() < deadline, f'timed out after {timeout_s:g} s'
            time.sleep(0.01)

    def subscribe(self, topics: Sequence[str], first_id: int = 1,
                  timeout_s: float = 30.0) -> dict[str, int]:
        """Subscribe to ``topics`` once advertised; return topic -> subscription id."""
        self.wait_for(lambda: all(t in self.channels for t in topics), timeout_s)
        ids = {topic: first_id + i for i, topic in enumerate(topics)}
        self._subscriptions.update({i: t for t, i in ids.items()})
        self.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': ids[t], 'channelId': self.channels[t]['id']} for t in topics]}))
        return ids

    def received(self, topic: str) -> list[tuple[int, bytes]]:
        """(timestamp ns, payload) of every message received on ``topic``."""
        return [(stamp, data) for sub, stamp, data in list(self.messages)
                if self._subscriptions.get(sub) == topic]

    def stall(self) -> None:
        """Stop reading frames (the server's sends to this client back up)."""
        self._reading.clear()

    def resume(self) -> None:
        """Read frames again."""
        self._reading.set()

    def send(self, frame: 'str | bytes') -> None:
        self._ws.send(frame)

    def close(self) -> None:
        self.resume()
        self._ws.close()
        self._thread.join(timeout=5)
