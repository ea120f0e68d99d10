"""The Foxglove WebSocket server of ``--live`` (fes_sim.recording.live_server), without ROS.

A client of the protocol (test/foxglove_client.py) checks what it serves:
the channels with their ros2msg schemas, the CDR bytes at their log times,
the latest message of a latched topic to a late subscriber, the server time
from /clock; that bad clients get the protocol's errors while a good one is
still served; that a stalled client never holds up logging; and the port
checks that refuse a port before anything runs.
"""

import argparse
import json
import socket
import time

import pytest

from fes_sim.recording.live_server import (add_live_arguments, check_port, DEFAULT_HOST,
                                           DEFAULT_PORT, live_target, LiveServer,
                                           MESSAGE_BACKLOG)
from fes_sim.recording.schema import QosProfile, ros2msg_schema
from fes_sim.wire.messages import clock_layout
from foxglove_client import FoxgloveClient, free_port

LATCHED = QosProfile(durability='transient_local', depth=1)
CLOCK = clock_layout()
# Pause between bursts of 50 messages of 4 kB (s): some 10 MB/s, which a Python client keeps up
# with on a loaded machine.
PAUSE_S = 0.02


@pytest.fixture
def server():
    live = LiveServer('127.0.0.1', 0)
    live.add_topic('/robot_description', 'std_msgs/msg/String', LATCHED)
    live.add_topic('/clock', 'rosgraph_msgs/msg/Clock', QosProfile())
    yield live
    live.stop()


@pytest.fixture
def client(server):
    got = FoxgloveClient(server.url)
    yield got
    got.close()


def test_every_topic_is_advertised_with_its_ros2msg_schema_and_cdr(server, client):
    client.wait_for(lambda: len(client.channels) == 2)
    assert client.server_info['name'] == 'fes_sim'
    assert 'time' in client.server_info['capabilities']
    channel = client.channels['/clock']
    assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == \
        ('cdr', 'rosgraph_msgs/msg/Clock', 'ros2msg')
    assert channel['schema'] == ros2msg_schema('rosgraph_msgs/msg/Clock')


def test_messages_go_out_as_logged_at_their_log_time_and_clock_sets_the_time(server, client):
    ids = client.subscribe(['/clock'])
    client.wait_for(lambda: server.subscribed.is_set())
    ticks = [CLOCK.pack((s, 500_000_000)) for s in range(3)]
    for s, tick in enumerate(ticks):
        server.log('/clock', tick, s * 1_000_000_000 + 500_000_000)
    client.wait_for(lambda: len(client.received('/clock')) == 3)
    assert client.received('/clock') == [(s * 1_000_000_000 + 500_000_000, tick)
                                         for s, tick in enumerate(ticks)]
    assert {sub for sub, _, _ in client.messages} == {ids['/clock']}
    client.wait_for(lambda: len(client.times) == 3)
    assert client.times == [s * 1_000_000_000 + 500_000_000 for s in range(3)]


def test_a_late_subscriber_gets_the_latest_message_of_a_latched_topic_only(server, client):
    server.log('/robot_description', b'\x00\x01\x00\x00\x02\x00\x00\x00a\x00', 0)
    server.log('/robot_description', b'\x00\x01\x00\x00\x02\x00\x00\x00b\x00', 0)
    server.log('/clock', CLOCK.pack((1, 0)), 1_000_000_000)     # not latched: gone
    client.subscribe(['/robot_description', '/clock'])
    client.wait_for(lambda: client.received('/robot_description'))
    time.sleep(0.2)
    assert client.received('/robot_description') == \
        [(0, b'\x00\x01\x00\x00\x02\x00\x00\x00b\x00')]
    assert client.received('/clock') == []


def test_bad_clients_get_the_protocols_errors_and_a_good_client_is_still_served(server, client):
    for _ in range(20):                 # connect and disconnect in a loop
        FoxgloveClient(server.url).close()
    with socket.create_connection(('127.0.0.1', server.port)) as raw:
        raw.sendall(b'GET / HTTP/1.1\r\n\r\n\xff\xfe not a handshake')
    bad = FoxgloveClient(server.url)
    try:
        bad.wait_for(lambda: len(bad.channels) == 2)
        bad.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': 1, 'channelId': 999}]}))
        bad.send(b'\xff\x00 unknown opcode')
        bad.send('{not json')
        bad.send(json.dumps({'op': 'noSuchOp'}))
        bad.wait_for(lambda: len(bad.statuses) >= 3)
        messages = [s['message'] for s in bad.statuses]
        assert all(s['level'] == 2 for s in bad.statuses), bad.statuses     # error
        assert any('999' in m for m in messages), messages
        assert any('opcode' in m.lower() for m in messages), messages
    finally:
        bad.close()
    client.subscribe(['/clock'])
    client.wait_for(lambda: server.subscribed.is_set())
    time.sleep(0.1)
    server.log('/clock', CLOCK.pack((2, 0)), 2_000_000_000)
    client.wait_for(lambda: client.received('/clock'))
    assert client.statuses == []


def test_a_stalled_client_never_holds_up_logging_and_is_disconnected(server, client):
    stalled = FoxgloveClient(server.url)
    try:
        for c in (client, stalled):
            c.subscribe(['/clock'])
        client.wait_for(lambda: server.subscribed.is_set())
        time.sleep(0.2)
        stalled.stall()
        # Five backlogs of 4 kB messages: more than the stalled socket and its queue take.
        payload = CLOCK.pack((0, 0)) + bytes(4096)
        count = 5 * MESSAGE_BACKLOG
        start = time.perf_counter()
        for i in range(count):
            server.log('/clock', payload, i)
            if i % 50 == 49:
                time.sleep(PAUSE_S)     # the good client (Python) keeps up
        logging_s = time.perf_counter() - start
        client.wait_for(lambda: len(client.received('/clock')) == count or client.closed.is_set(),
                        60)
        stalled.resume()
        stalled.wait_for(stalled.closed.is_set, 10)
    finally:
        stalled.close()
    # The pauses, and well under 1 ms a message (some 10 us on these machines).
    assert logging_s < count / 50 * PAUSE_S + count * 1e-3, logging_s
    assert client.statuses == []
    assert [s['message'] for s in stalled.statuses] == [
        'Disconnected because the message backlog on the server is full. The backlog size is '
        'configurable in the server setup.']
    stamps = [stamp for stamp, _ in stalled.received('/clock')]
    assert stamps == list(range(len(stamps))) and len(stamps) < count     # a gapless start
    assert [stamp for stamp, _ in client.received('/clock')] == list(range(count))


def test_a_taken_port_is_refused_naming_it():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        with pytest.raises(ValueError, match=f'--live {port}: port {port} on 127.0.0.1 is '
                           'already in use'):
            check_port('127.0.0.1', port)
        with pytest.raises(ValueError, match=f'live server on 127.0.0.1:{port}'):
            LiveServer('127.0.0.1', port)


@pytest.mark.parametrize('port', [-1, 65536, True])
def test_a_port_out_of_range_is_refused(port):
    with pytest.raises(ValueError, match='a TCP port is 0 to 65535'):
        check_port('127.0.0.1', port)


def _parse(*argv):
    parser = argparse.ArgumentParser(exit_on_error=False)
    parser.add_argument('file')
    add_live_arguments(parser, 'it')
    return parser.parse_args(argv)


def test_live_binds_this_machine_alone_unless_a_host_is_named():
    port = free_port()
    assert live_target(_parse('x.yaml')) is None
    assert live_target(_parse('x.yaml', '--live', str(port))) == (DEFAULT_HOST, port)
    assert DEFAULT_HOST == '127.0.0.1' and _parse('x.yaml', '--live').live == DEFAULT_PORT
    with pytest.raises(ValueError, match='--live-host: give --live too'):
        live_target(_parse('x.yaml', '--live-host', '0.0.0.0'))
    with pytest.raises(ValueError, match="--live-host 'no.such.host.invalid': cannot be"):
        live_target(_parse('x.yaml', '--live', str(port), '--live-host', 'no.such.host.invalid'))


def test_live_before_the_file_says_where_it_goes():
    with pytest.raises(argparse.ArgumentError, match="'x.yaml' is not a port: put --live after"):
        _parse('--live', 'x.yaml')
