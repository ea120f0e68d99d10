"""``fes-sim run --live`` and ``fes-sim play --live``: a Foxglove client watches a run as it goes.

The client (test/foxglove_client.py) speaks Foxglove's WebSocket protocol: it
gets the channel advertisements with their schemas, subscribes to
``/joint_states`` and ``/fes/muscle_states``, decodes the CDR it receives
(fes_sim.wire) and finds the values the recording holds at the same stamps.
Bad clients during the run get the protocol's errors and the run goes on; a
taken port is refused before anything runs.
"""

import json
import socket
import threading
import time

import pytest

from fes_sim.recording import Recording
from fes_sim.wire.layout import decode_message
from fes_sim.wire.messages import MESSAGE_FIELDS
from foxglove_client import FoxgloveClient, free_port
from process_helpers import finish, in_process, start, SWING_UP, SWING_UP_S, TIMEOUT_S

WATCHED = {'/joint_states': 'sensor_msgs/msg/JointState',
           '/fes/muscle_states': 'fes_sim_msgs/msg/MuscleStates'}
# Every topic a run serves, and its type.
SERVED = {**WATCHED, '/fes/stimulation': 'fes_sim_msgs/msg/Stimulation',
          '/clock': 'rosgraph_msgs/msg/Clock',
          '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
          '/robot_description': 'std_msgs/msg/String', '/tf': 'tf2_msgs/msg/TFMessage',
          '/tf_static': 'tf2_msgs/msg/TFMessage', '/fes/run_state': 'fes_sim_msgs/msg/RunState'}
NS = 1_000_000_000


def _recorded(path, topic):
    with Recording.open(path) as rec:
        raw = rec.raw_messages(topic)
        return list(zip(raw.log_time_ns.tolist(), raw.payloads))


def _values(topic, payload, what):
    values = decode_message(payload, MESSAGE_FIELDS[WATCHED[topic]], what)
    return values['position' if topic == '/joint_states' else 'force'].tolist()


def _bad_clients(url, statuses):
    """Connect and disconnect in a loop, then send malformed frames and an unknown channel."""
    for _ in range(10):
        FoxgloveClient(url).close()
    bad = FoxgloveClient(url)
    try:
        bad.wait_for(lambda: bad.channels)
        bad.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': 7, 'channelId': 999}]}))
        bad.send(b'\xff\x00 unknown opcode')
        bad.send('{not json')
        bad.wait_for(lambda: len(bad.statuses) >= 3, 10)
        statuses.extend(bad.statuses)
    finally:
        bad.close()


def _watch(port, topics, *argv, during=None, timeout_s=TIMEOUT_S):
    """Run ``fes-sim ARGV`` with a Foxglove client on ``port`` subscribed to ``topics``.

    during(url): what else goes on once the client has subscribed (in a thread).
    Returns (exit code, stderr, the client), the client's connection closed by the
    server at the end.
    """
    process = start(*argv)
    try:
        url = f'ws://127.0.0.1:{port}'
        client = FoxgloveClient(url, timeout_s=120)
        client.subscribe(list(topics), timeout_s=60)
        other = threading.Thread(target=during, args=(url,)) if during is not None else None
        if other is not None:
            other.start()
        code, _, stderr = finish(process, timeout_s)
        if other is not None:
            other.join(30)
        client.wait_for(client.closed.is_set, 10)
    finally:
        if process.poll() is None:
            process.kill()
    return code, stderr, client


@pytest.mark.slow
def test_a_live_run_serves_what_the_recording_holds_and_bad_clients_get_errors(tmp_path):
    port = free_port()
    output = tmp_path / 'run.mcap'
    # Paced, so that the client has subscribed long before the run is over.
    statuses: list = []
    code, stderr, client = _watch(
        port, WATCHED, 'run', SWING_UP, '--duration', SWING_UP_S, '--single-process', '-q',
        '--realtime-factor', '0.5', '--output', output, '--live', port,
        during=lambda url: _bad_clients(url, statuses))
    assert code == 0, stderr
    assert f'Foxglove WebSocket server on ws://127.0.0.1:{port}: 9 topics' in stderr
    assert {t: c['schemaName'] for t, c in client.channels.items()} == SERVED
    assert all(c['encoding'] == 'cdr' and c['schemaEncoding'] == 'ros2msg' and c['schema']
               for c in client.channels.values())
    with Recording.open(output) as rec:
        assert {t: rec.topics[t].schema_text for t in SERVED} == \
            {t: c['schema'] for t, c in client.channels.items()}
    for topic in WATCHED:
        received = client.received(topic)
        recorded = _recorded(output, topic)
        assert received, topic
        first = [stamp for stamp, _ in recorded].index(received[0][0])
        # Everything from the first message received on, in order, at the same stamps.
        assert [stamp for stamp, _ in received] == [stamp for stamp, _ in recorded[first:]]
        assert received[0][0] <= SWING_UP_S / 2 * NS, received[0][0]
        assert received[-1][0] == round(SWING_UP_S * NS)
        for (stamp, got), (_, want) in zip(received, recorded[first:]):
            assert _values(topic, got, f'{topic} at {stamp} ns received') == \
                _values(topic, want, f'{topic} at {stamp} ns recorded')
    messages = [s['message'] for s in statuses]
    assert len(statuses) == 3 and all(s['level'] == 2 for s in statuses), statuses
    assert 'Unknown channel ID: 999' in messages[0] and 'opcode' in messages[1], messages


@pytest.mark.slow
@pytest.mark.realtime
def test_play_live_serves_a_recording_at_its_rate_and_ends_cleanly(swing_up_single):
    port = free_port()
    code, stderr, client = _watch(port, [*WATCHED, '/clock'], 'play', swing_up_single,
                                  '--live', port)
    assert code == 0, stderr
    assert f'fes-sim play: Foxglove WebSocket server on ws://127.0.0.1:{port}' in stderr
    assert 'warning' not in stderr, stderr
    for topic in WATCHED:
        assert client.received(topic) == _recorded(swing_up_single, topic), topic
    assert client.times and client.times == sorted(client.times)
    # At its rate (1): the messages spread over the recording's span of wall time.
    with Recording.open(swing_up_single) as rec:
        span_s = rec.duration_s
    assert client.arrivals[-1] - client.arrivals[0] >= 0.8 * span_s


@pytest.mark.parametrize('command', [('run', SWING_UP), ('play', 'no_such_run.mcap')])
def test_a_taken_port_is_refused_before_anything_runs(capsys, command):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        start_s = time.monotonic()
        code, stderr = in_process(capsys, *command, '--live', port)
    assert code == 2
    assert f'error: --live {port}: port {port} on 127.0.0.1 is already in use' in stderr
    assert 'swing_up' not in stderr and 'no_such_run' not in stderr, stderr
    assert time.monotonic() - start_s < 10
