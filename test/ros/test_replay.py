"""fes-sim play over DDS: a subscriber in this process gets the recorded bytes and /clock.

The player runs in a thread with an rclpy Context of its own; the test's
subscriber has another Context and an explicit executor. Signals are tested
on a child process running the command line.
"""
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from fes_sim import cli
from fes_sim.recording import QosProfile as RecordedQos, Recording
from fes_sim.recording.replay_plan import plan_replay
from fes_sim.ros.player import Player

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'unit'))
from recording_samples import TOPICS, write_sample  # noqa: E402, I202
from ros_helpers import wait_for  # noqa: E402, I100

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
TIMEOUT_S = 10.0
N_STEPS = 150
URDF = '<robot name="human36"/>'
# Deep enough to keep every message of the sample until the executor takes it.
KEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def make_context() -> rclpy.Context:
    context = rclpy.Context()
    rclpy.init(context=context)
    return context


@pytest.fixture
def subscriber():
    context = make_context()
    node = rclpy.create_node('replay_test_subscriber', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)


@pytest.fixture
def player_context():
    context = make_context()
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def sample(tmp_path_factory):
    """Write the sample run plus /robot_description, last in the file with log time 0."""
    path = tmp_path_factory.mktemp('replay') / 'run.mcap'
    payloads, log_times, writer = write_sample(path, n_steps=N_STEPS, close=False)
    writer.add_topic('/robot_description', 'std_msgs/msg/String',
                     RecordedQos(durability='transient_local', depth=1))
    urdf = serialize_message(String(data=URDF))
    writer.write('/robot_description', urdf, 0)
    writer.close()
    payloads['/robot_description'] = [urdf]
    log_times['/robot_description'] = [0]
    return path, payloads, log_times


def subscribe_all(node, received: dict) -> None:
    """Raw subscriptions to every recorded topic; /clock decoded."""
    for topic, type_name in {**TOPICS, '/robot_description': 'std_msgs/msg/String'}.items():
        if topic == '/clock':
            continue
        package, name = type_name.split('/msg/')
        cls = getattr(__import__(f'{package}.msg', fromlist=[name]), name)
        received[topic] = []
        qos = KEEP
        if topic == '/robot_description':
            qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(cls, topic, received[topic].append, qos, raw=True)
    received['/clock'] = []
    node.create_subscription(
        Clock, '/clock',
        lambda m: received['/clock'].append(m.clock.sec * 10**9 + m.clock.nanosec), KEEP)


def start_player(path, context, rate, loop=False, topics=None):
    recording = Recording.open(path)
    plan = plan_replay(recording, topics, rate, loop)
    player = Player(plan, context=context)
    stop = threading.Event()
    result = {}

    def run():
        assert player.wait_for_subscribers(TIMEOUT_S, stop)
        result['stats'] = player.run(recording, stop)
    thread = threading.Thread(target=run, daemon=True)
    return player, recording, stop, thread, result


def test_replay_delivers_the_recorded_bytes_and_log_times_on_clock(sample, subscriber,
                                                                   player_context):
    path, payloads, log_times = sample
    node, executor = subscriber
    received: dict = {}
    subscribe_all(node, received)
    player, recording, stop, thread, result = start_player(path, player_context, rate=0.5)
    try:
        started = time.monotonic()
        thread.start()
        expected = {t: len(p) for t, p in payloads.items() if t != '/clock'}
        ticks = sorted({t for times in log_times.values() for t in times})
        assert wait_for(lambda: all(len(received[t]) >= n for t, n in expected.items())
                        and len(received['/clock']) >= len(ticks), TIMEOUT_S, executor), \
            {t: len(r) for t, r in received.items()}
        thread.join(TIMEOUT_S)
        wall = time.monotonic() - started
        for topic, data in payloads.items():
            if topic != '/clock':
                assert received[topic] == data, topic
        assert received['/clock'] == ticks
        stats = result['stats']
        assert (stats.messages, stats.ticks) == (sum(expected.values()), len(ticks))
        # 0.149 s of log time at half speed, plus discovery and the final flush.
        assert 2 * ticks[-1] * 1e-9 <= wall < 2 * ticks[-1] * 1e-9 + 3.0
        assert stats.max_lag_s < 0.25

        # Latched: a subscriber that joins after the replay still gets the description.
        info, = node.get_publishers_info_by_topic('/robot_description')
        assert info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        late = []
        node.create_subscription(String, '/robot_description', late.append,
                                 QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        assert wait_for(lambda: late, TIMEOUT_S, executor)
        assert late[0].data == URDF
    finally:
        stop.set()
        thread.join(TIMEOUT_S)
        player.destroy()
        recording.close()


def test_loop_replays_again_until_stopped(sample, subscriber, player_context):
    path, payloads, log_times = sample
    node, executor = subscriber
    received: dict = {}
    subscribe_all(node, received)
    player, recording, stop, thread, result = start_player(
        path, player_context, rate=4.0, loop=True, topics=['/stimulation'])
    try:
        thread.start()
        n = len(payloads['/stimulation'])

        def jumped_back() -> bool:
            clock = received['/clock']
            return any(clock[i] < clock[i - 1] for i in range(1, len(clock)))

        def two_whole_passes() -> bool:
            # On a loaded machine the very first message can go out before DDS has
            # matched both ends: look for two consecutive whole passes anywhere.
            # More than two passes' worth: the second pass has ended (stats.passes >= 2).
            got, twice = received['/stimulation'], 2 * payloads['/stimulation']
            return len(got) > 2 * n and any(got[i:i + 2 * n] == twice
                                            for i in range(len(got) - 2 * n + 1))
        # Both, since the executor may take the /clock messages later than the others.
        assert wait_for(lambda: two_whole_passes() and jumped_back(), TIMEOUT_S, executor)
        stop.set()
        thread.join(TIMEOUT_S)
        assert not thread.is_alive()
        stats = result['stats']
        assert stats.stopped and stats.passes >= 2
        assert not received['/joint_states']
        clock = received['/clock']
        back = [i for i in range(1, len(clock)) if clock[i] < clock[i - 1]]
        assert back and clock[back[0]] == 0
    finally:
        stop.set()
        thread.join(TIMEOUT_S)
        player.destroy()
        recording.close()


def test_cut_file_plays_its_complete_chunks_with_a_warning(tmp_path, capsys):
    path = tmp_path / 'cut.mcap'
    _, _, writer = write_sample(path, n_steps=100, flush_interval_ms=20.0, close=False)
    with Recording.open(path) as rec:
        readable = sum(t.count for t in rec.topics.values() if t.name != '/clock')
    assert 0 < readable
    # Also cut inside a chunk: the last, partial record is left out.
    with open(path, 'ab') as stream:
        stream.write(b'\x06' + (10**6).to_bytes(8, 'little') + b'\x00' * 40)
    assert cli.main(['play', str(path), '--rate', '0', '--wait-subscribers', '0',
                     '--quiet']) == 0
    out, err = capsys.readouterr()
    assert 'warning:' in err and 'not finalised' in err and 'Traceback' not in err
    assert out.startswith(f'played {readable} messages')
    writer.close()


def play_process(*args: str) -> subprocess.Popen:
    """``fes-sim play`` in a child process (its own signal handlers, as from a shell)."""
    env = {**os.environ, 'PYTHONPATH': str(REPO_ROOT)}
    code = ('import sys; from fes_sim.cli import main; '
            "sys.exit(main(['play', *sys.argv[1:]]))")
    return subprocess.Popen([sys.executable, '-c', code, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=REPO_ROOT)


def test_a_subscriber_running_before_play_starts_gets_every_message(sample, subscriber):
    path, payloads, log_times = sample
    node, executor = subscriber
    received: dict = {}
    subscribe_all(node, received)
    # Default options: the player waits for this node's subscriptions to match; a
    # plain rclpy node counts, so it does not wait out --wait-timeout.
    child = play_process(str(path), '--quiet', '--wait-timeout', '60')
    try:
        expected = {t: len(p) for t, p in payloads.items() if t != '/clock'}
        assert wait_for(lambda: child.poll() is not None, 50.0, executor)
        out, err = child.communicate(timeout=TIMEOUT_S)
        assert wait_for(lambda: all(len(received[t]) >= n for t, n in expected.items()),
                        TIMEOUT_S, executor), {t: len(r) for t, r in received.items()}
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 0, err
    assert 'warning' not in err, err
    for topic, data in payloads.items():
        if topic != '/clock':
            assert received[topic] == data, topic
    assert received['/clock'] == sorted({t for times in log_times.values() for t in times})


def test_as_fast_as_possible_a_subscriber_in_another_process_gets_every_message(
        tmp_path, subscriber):
    # Thousands of messages a topic, published faster than a plain rclpy subscriber
    # (reliable, depth 1000) takes them: a player that does not wait for the
    # acknowledgements overwrites what is not delivered, and one that lets more
    # than the subscriber's depth go unread loses the oldest.
    path = tmp_path / 'long.mcap'
    payloads, log_times, _ = write_sample(path, n_steps=3000)
    node, executor = subscriber
    received: dict = {}
    for topic, type_name in TOPICS.items():
        package, name = type_name.split('/msg/')
        cls = getattr(__import__(f'{package}.msg', fromlist=[name]), name)
        received[topic] = []
        node.create_subscription(cls, topic, received[topic].append, KEEP, raw=True)
    started = time.monotonic()
    child = play_process(str(path), '--rate', '0', '--quiet', '--wait-timeout', '60')
    expected = {topic: len(data) for topic, data in payloads.items() if topic != '/clock'}
    ticks = sorted({t for times in log_times.values() for t in times})
    try:
        # Spinning all along: the player waits for this node's acknowledgements.
        assert wait_for(lambda: child.poll() is not None, 90.0, executor)
        wall = time.monotonic() - started
        out, err = child.communicate(timeout=TIMEOUT_S)
        assert child.returncode == 0, err
        # The player ends once everything is acknowledged: in this process's queue.
        assert wait_for(lambda: all(len(received[t]) >= n for t, n in expected.items())
                        and len(received['/clock']) >= len(ticks), TIMEOUT_S, executor), \
            {t: len(r) for t, r in received.items()}
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    # It counted this node at once (no warning after --wait-timeout).
    assert 'warning' not in err, err
    assert wall < 60.0
    assert out.startswith(f'played {sum(expected.values())} messages and {len(ticks)} /clock')
    for topic, data in payloads.items():
        if topic != '/clock':
            assert received[topic] == data, topic
    assert len(received['/clock']) == len(ticks)


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_signal_stops_a_looping_replay_cleanly(sample, signum):
    path, _, _ = sample
    child = play_process(str(path), '--loop', '--rate', '1', '--wait-subscribers', '0')
    try:
        # The first line on stderr comes once the recording is planned.
        first = child.stderr.readline()
        assert first.startswith('fes-sim play: '), first
        time.sleep(0.5)
        child.send_signal(signum)
        out, err = child.communicate(timeout=TIMEOUT_S)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 128 + signum, err      # 130 Ctrl-C, 143 SIGTERM
    assert out.startswith('stopped after ') and 'Traceback' not in err


def test_signal_while_waiting_for_subscribers_stops_with_its_exit_code(sample):
    path, _, _ = sample
    child = play_process(str(path), '--wait-timeout', '60')
    try:
        first = child.stderr.readline()
        assert first.startswith('fes-sim play: '), first
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=TIMEOUT_S)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130, err
    assert out.startswith('stopped after 0 messages') and 'Traceback' not in err
