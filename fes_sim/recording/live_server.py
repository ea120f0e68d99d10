"""A Foxglove WebSocket server that serves ROS 2 topics as the recording holds them.

``fes-sim run --live`` and ``fes-sim play --live`` serve their topics through
:class:`LiveServer` (foxglove-sdk's server, Foxglove's WebSocket protocol):
one channel per topic, named as the recording names it, with message encoding
``cdr`` and schema encoding ``ros2msg`` with the schema text the recording
holds. Each message goes out as the CDR bytes it was received (or recorded)
with, stamped with its log time; ``/clock`` also sets the server's time (the
``time`` capability), as ``foxglove_bridge`` does for a ``use_sim_time``
node. A client that subscribes to a transient-local topic
(``robot_description``, ``/tf_static``, the run's state, ``/tf``) gets its
latest message at once, as a late ROS subscriber would.

Logging a message never waits for a client: the SDK queues it for each
connected client (``message_backlog_size`` messages, :data:`MESSAGE_BACKLOG`)
and a background task sends the queue; when a slow client's queue is full,
its oldest queued message is dropped. Protocol replies (advertisements,
status) have a queue of their own of the same size; a client that lets that
one fill up is disconnected. docs/live.md says what a client sees.

Pure Python beside the SDK: no rclpy. ``foxglove`` is imported when a server
starts (some 90 ms), so nothing else pays for it.
"""

import argparse
import errno
import importlib.util
import socket
import threading
from typing import Any, Optional, Sequence, Union

from fes_sim.recording.schema import (full_type_name, MESSAGE_ENCODING, QosProfile,
                                      ros2msg_schema, SCHEMA_ENCODING)

DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765          # Foxglove's default connection string: ws://localhost:8765
# Messages queued per client before its oldest is dropped (the SDK's default).
MESSAGE_BACKLOG = 1024
TIME_TOPIC = '/clock'
# At the end of a run or a replay, the server stays up this long (s, wall) so that
# the clients' queues drain before it closes.
DRAIN_S = 0.5
SERVER_NAME = 'fes_sim'


def check_port(host: str, port: int, what: str = '--live') -> None:
    """Refuse a port that a live server could not bind, before anything runs.

    Probes ``host``:``port`` with a TCP socket bound the way the server binds
    it (SO_REUSEADDR, so that a port a finished run left in TIME_WAIT is
    free). ValueError naming ``what``, the port and the host: out of range,
    a host that does not resolve, or a port already taken.
    """
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f'{what} {port!r}: a TCP port is 0 to 65535 (0: any free port)')
    try:
        family, kind, proto, _, address = socket.getaddrinfo(
            host, port, type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError) as err:
        raise ValueError(f'{what}-host {host!r}: cannot be resolved ({err})') from None
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
            probe.listen(1)
        except OSError as err:
            reason = 'already in use' if err.errno == errno.EADDRINUSE else err.strerror
            raise ValueError(f'{what} {port}: port {port} on {host} is {reason} (another '
                             f'server, or a run with --live still going?); give another port, '
                             f'e.g. {what} {port + 1 if port < 65535 else 8766}') from None


def live_port(text: str) -> int:
    """Parse the PORT of ``--live [PORT]`` (argparse type); say where --live goes if not one."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'{text!r} is not a port: put --live after the file it serves, or give its '
            f'PORT (--live {DEFAULT_PORT} {text})') from None


def add_live_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """Add ``--live [PORT]`` and ``--live-host HOST`` to ``parser``; ``what`` is served."""
    parser.add_argument('--live', type=live_port, nargs='?', const=DEFAULT_PORT, default=None,
                        metavar='PORT',
                        help=f'serve {what} to Foxglove as it happens: a Foxglove WebSocket '
                        f'server on {DEFAULT_HOST}:PORT (default {DEFAULT_PORT}; 0: any free '
                        'port, printed); put it after the file it serves, or give PORT')
    parser.add_argument('--live-host', default=None, metavar='HOST',
                        help=f'bind the --live server to HOST instead of {DEFAULT_HOST} '
                        '(0.0.0.0: every interface; anyone who can reach it sees the run, '
                        'without authentication; docs/live.md)')


def live_target(args: argparse.Namespace) -> Optional[tuple[str, int]]:
    """Return (host, port) of ``--live`` (checked with :func:`check_port`), None without it.

    ImportError if foxglove-sdk is not installed.
    """
    host = args.live_host
    if args.live is None:
        if host is not None:
            raise ValueError('--live-host: give --live too')
        return None
    host = DEFAULT_HOST if host is None else host
    if not host:
        raise ValueError('--live-host: empty host')
    if importlib.util.find_spec('foxglove') is None:
        raise ImportError('--live needs foxglove-sdk: pip install -c constraints.txt -r '
                          'requirements.txt')
    check_port(host, args.live)
    return host, args.live


class LiveServer:
    """A Foxglove WebSocket server on ``host``:``port`` (0: any free port), started at once.

    :meth:`add_topic` gives a topic its channel (the signature of
    :meth:`fes_sim.recording.McapWriter.add_topic`, so that what registers
    topics with a recorder registers them here alike); :meth:`log` sends a
    message. ValueError, naming the address, if the server cannot start.
    Channels and server belong to a foxglove Context of their own: nothing
    else in the process logs to them.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 name: str = SERVER_NAME, backlog: int = MESSAGE_BACKLOG) -> None:
        import foxglove
        from foxglove.websocket import Capability
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._channels: dict[str, Any] = {}
        self._latched_topics: set[str] = set()
        # channel id -> (topic, latest message, its log time) of a transient-local topic
        self._latest: dict[int, tuple[str, bytes, int]] = {}
        self._lock = threading.Lock()
        # Set once a client has subscribed to a channel (fes-sim play --live waits for it).
        self.subscribed = threading.Event()
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, capabilities=[Capability.Time],
                server_listener=_Listener(self), context=self._context,
                message_backlog_size=backlog)
        except RuntimeError as err:
            raise ValueError(f'live server on {host}:{port}: {err}') from None
        self.host = host
        self.port: int = self._server.port

    @property
    def url(self) -> str:
        """Return the address a Foxglove client opens (``ws://host:port``)."""
        return f'ws://{self.host}:{self.port}'

    @property
    def topics(self) -> list[str]:
        """Return the topics served, in the order they were added."""
        return list(self._channels)

    def add_topic(self, name: str, type_name: str,
                  qos: Union[QosProfile, Sequence[QosProfile], None] = None,
                  schema_text: Optional[str] = None) -> int:
        """Serve topic ``name`` of ``type_name`` (``pkg/msg/Type``); return its channel id.

        schema_text: the ros2msg schema (default: built from the ament index,
        as the recorder builds it). qos: the offered profile(s); a topic
        whose every offer is transient local is latched (its latest message
        goes to each new subscriber). Adding a topic again returns its id.
        """
        if name in self._channels:
            return int(self._channels[name].id())
        type_name = full_type_name(type_name)
        text = schema_text if schema_text is not None else ros2msg_schema(type_name)
        profiles = () if qos is None else (qos,) if isinstance(qos, QosProfile) else tuple(qos)
        channel = self._foxglove.Channel(
            name, message_encoding=MESSAGE_ENCODING, context=self._context,
            schema=self._foxglove.Schema(name=type_name, encoding=SCHEMA_ENCODING,
                                         data=text.encode('utf-8')))
        self._channels[name] = channel
        if profiles and all(p.durability == 'transient_local' for p in profiles):
            self._latched_topics.add(name)
        return int(channel.id())

    def add_recorded_topic(self, info: Any, qos: Optional[QosProfile] = None) -> int:
        """Serve a topic of a recording (its :class:`~fes_sim.recording.TopicInfo`) as recorded.

        Its schema text is the recording's when that is ros2msg, else built
        from the ament index. qos: as :meth:`add_topic`.
        """
        text = info.schema_text if info.schema_encoding == SCHEMA_ENCODING else None
        return self.add_topic(info.name, info.type, qos, schema_text=text)

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send ``data`` (CDR) on ``topic`` stamped ``log_time_ns``; never waits for a client.

        ``/clock`` also sets the server's time. KeyError for a topic not added.
        """
        channel = self._channels[topic]
        channel.base.log(data, log_time_ns)
        if topic in self._latched_topics:
            with self._lock:
                self._latest[channel.id()] = (topic, data, log_time_ns)
        if topic == TIME_TOPIC:
            self._server.broadcast_time(log_time_ns)

    def send_latest(self, client_id: int, channel_id: int) -> None:
        """Send ``channel_id``'s latest message, if latched, to client ``client_id`` alone."""
        self.subscribed.set()
        with self._lock:
            latest = self._latest.get(channel_id)
        if latest is not None:
            topic, data, log_time_ns = latest
            # The SDK's sink id of a WebSocket client is its client id.
            self._channels[topic].base.log(data, log_time_ns, client_id)

    def stop(self) -> None:
        """Close the server: every client is disconnected."""
        self._server.stop()
        for channel in self._channels.values():
            channel.close()


class _Listener:
    """The server's callbacks (foxglove.websocket.ServerListener), on the SDK's thread."""

    def __init__(self, server: LiveServer) -> None:
        self._live = server

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._live.send_latest(client.id, channel.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """Nothing to undo: a client's queue goes with its subscription."""
