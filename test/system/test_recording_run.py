"""Recordings of real co-simulated runs (``fes-sim run --output``), read back, re-run, replayed.

One run of the swing-up (the session's ``live_run``, test/system/conftest.py:
0.4 s, every node its own process) starts paused so that a subscriber of the
test process is matched first, then is resumed through the coordinator's
``fes/resume`` service: the subscriber's raw bytes of every joint_states,
muscle_states, stimulation, robot_description, /tf and /tf_static message
are compared with the recording's payloads (the other topics' counts with
the publishers' own). The same file is then decoded by mcap-ros2, exported,
plotted, re-run with ``--from`` (in one process, as a bag directory, lz4) and
replayed with ``fes-sim play``. Every child process is killed in a finally.
"""

import csv
import json

from fes_sim_msgs.msg import RunState
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
import yaml

from fes_sim import cli
from fes_sim.cli.plot import plot_recording
from fes_sim.recording import McapWriter, Recording
from fes_sim.recording.provenance import (COUNTS_METADATA, PARAMS_ATTACHMENT, read_count_check,
                                          recorded_run, RUN_METADATA)
from fes_sim.ros.qos import reliable
from process_helpers import finish, in_process, REPO, start, SWING_UP_S  # noqa: I100
from ros_helpers import private_node, wait_for

N_STEPS = int(round(SWING_UP_S / 1e-3))
TIMEOUT_S = 60.0
# Deep enough to keep every message of a replay until the executor takes it.
KEEP = reliable(5000)
RECORDED_TOPICS = {'/joint_states', '/fes/muscle_states', '/fes/stimulation', '/clock',
                   '/diagnostics', '/robot_description', '/tf', '/tf_static',
                   '/fes/run_state'}

pytestmark = pytest.mark.slow


@pytest.fixture
def ros_node():
    with private_node('recording_test_subscriber') as (node, executor):
        yield node, executor


def distinct(payloads: list) -> list:
    """Return the payloads without the repeats of the t_0 output (identical bytes, in order)."""
    seen, out = set(), []
    for data in payloads:
        if data not in seen:
            seen.add(data)
            out.append(data)
    return out


def test_every_published_state_is_recorded_with_identical_bytes(live_run):
    _, path, received, _ = live_run
    with Recording.open(path) as rec:
        assert rec.complete
        for topic in received:
            recorded = rec.raw_messages(topic).payloads
            assert recorded == distinct(received[topic]), topic
        assert rec.topics['/joint_states'].count == rec.topics['/fes/muscle_states'].count \
            == N_STEPS + 1
        assert rec.topics['/fes/stimulation'].count > 0


def test_recorded_counts_equal_published_counts(live_run):
    out, path, _, _ = live_run
    with Recording.open(path) as rec:
        check = read_count_check(rec)
        assert check is not None and check['status'] == 'ok', check
        assert set(check['topics']) == RECORDED_TOPICS
        for topic, counts in check['topics'].items():
            assert counts['published'] == counts['recorded'] == rec.topics[topic].count, topic
        assert rec.topics['/joint_states'].count == N_STEPS + 1
        assert rec.topics['/robot_description'].count == 1
        assert rec.topics['/tf'].count == N_STEPS // 20 + 1     # tf_rate 50 Hz by default
        assert rec.topics['/tf_static'].count == 1
        states = [deserialize_message(bytes(p), RunState)
                  for p in rec.raw_messages('/fes/run_state').payloads]
    # Started paused and resumed by the fixture, whose resume may come before every
    # participant is ready (then the run never is paused); each change at its
    # simulated time.
    names = [s.state for s in states]
    assert names in (['starting', 'paused', 'running', 'finished'],
                     ['starting', 'running', 'finished'])
    stamps = [s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states]
    assert stamps == [0] * (len(states) - 1) + [int(round(SWING_UP_S * 1e9))]
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['recording']['counts'] == 'ok'
    assert summary['recording']['messages'] == sum(
        c['recorded'] for c in check['topics'].values())


def test_the_recording_keeps_scenario_geometry_and_every_node_parameter(live_run):
    _, path, _, _ = live_run
    with Recording.open(path) as rec:
        attachments = rec.attachments
        assert attachments['scenario.yaml'].data == (REPO / 'config/swing_up.yaml').read_bytes()
        assert attachments['geometry/muscles.yaml'].data == \
            (REPO / 'config/muscles.yaml').read_bytes()
        params = yaml.safe_load(attachments[PARAMS_ATTACHMENT].data)
        nodes = json.loads(rec.metadata[RUN_METADATA]['nodes'])
    assert params['/**']['ros__parameters']['scenario'] == 'scenario.yaml'
    assert {n['name'] for n in nodes} == {'coordinator', 'stimulator', 'muscles', 'body',
                                          'recorder'}
    coordinator = next(n for n in nodes if n['name'] == 'coordinator')
    assert coordinator['parameters']['duration'] == SWING_UP_S
    assert params['/**/coordinator']['ros__parameters']['duration'] == SWING_UP_S


def test_every_schema_parses_and_every_message_decodes_with_mcap_ros2(live_run):
    _, path, _, _ = live_run
    with Recording.open(path) as rec:
        counts = {name: info.count for name, info in rec.topics.items()}
    decoded: dict = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
            if channel.topic == '/joint_states':
                assert len(ros_msg.position) == len(ros_msg.name) == 36
                assert message.log_time == ros_msg.header.stamp.sec * 10**9 + \
                    ros_msg.header.stamp.nanosec
    assert decoded == {t: n for t, n in counts.items() if n}


def test_export_has_one_row_per_message(live_run, tmp_path):
    _, path, _, _ = live_run
    assert cli.main(['export', str(path), '-o', str(tmp_path / 'run.csv')]) == 0
    with Recording.open(path) as rec:
        # One row per (message, channel); a message naming no channel is one row.
        channels = sum(max(len(m), 1) for m in rec.stimulation().channels)
        n_stim = rec.topics['/fes/stimulation'].count
        expected = {'joint_states': rec.topics['/joint_states'].count,
                    'fes.muscle_states': rec.topics['/fes/muscle_states'].count,
                    'clock': rec.topics['/clock'].count}
    for name, n in expected.items():
        with open(tmp_path / f'run.{name}.csv', newline='') as f:
            assert sum(1 for _ in csv.DictReader(f)) == n, name
    with open(tmp_path / 'run.fes.stimulation.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == channels and len({r['message'] for r in rows}) == n_stim


def test_plot_of_a_cosimulated_run_has_the_seed_figure_panels(live_run, tmp_path):
    _, path, _, _ = live_run
    out = tmp_path / 'fig.png'
    with Recording.open(path) as rec:
        titles = plot_recording(rec, out)
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 10_000
    # DEMAR muscles: force and fatigue, then the seed's k_c, F_c, eps_c.
    assert titles == ['knee angle Q (flexion positive)',
                      'muscle torque on the knees (flexion positive)', 'total force',
                      'fatigue: fraction of the rested maximal force left',
                      'active stiffness k_c', 'contractile force F_c', 'contractile strain eps_c']


def test_from_reproduces_the_recorded_data_as_a_bag_directory(live_run, capfd):
    out, path, _, _ = live_run
    bag = out / 'again'
    code, err = in_process(capfd, 'run', '--from', path, '--bag-dir', bag, '--compression',
                           'lz4', '--single-process', '--quiet')
    assert code == 0, err
    mcap_file = bag / 'again_0.mcap'
    assert sorted(p.name for p in bag.iterdir()) == ['again_0.mcap', 'metadata.yaml']
    with Recording.open(path) as first, Recording.open(bag) as again:
        for topic in ('/joint_states', '/fes/muscle_states'):
            assert again.raw_messages(topic).payloads == first.raw_messages(topic).payloads
        assert read_count_check(again)['status'] == 'ok'
        assert again.attachments['scenario.yaml'].data == first.attachments['scenario.yaml'].data
        assert COUNTS_METADATA in again.metadata
        n_again = again.message_count
        # Without --realtime-factor, the recorded pace (live_run's 0.25) is kept.
        pace = [s.parameters['realtime_factor'] for s in recorded_run(again).nodes
                if s.name == 'coordinator']
        assert pace == [0.25]
    with open(mcap_file, 'rb') as f:
        summary = make_reader(f).get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {'lz4'}
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())
    info = metadata['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['relative_file_paths'] == ['again_0.mcap']
    assert info['message_count'] == n_again
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        assert reader.message_count == n_again
        assert sum(1 for conn, _, raw in reader.messages()
                   if reader.deserialize(raw, conn.msgtype) is not None) == n_again


def test_play_republishes_the_states_with_clock(live_run, ros_node):
    _, path, _, _ = live_run
    node, executor = ros_node
    got: dict = {'/joint_states': [], '/clock': []}
    node.create_subscription(JointState, '/joint_states', got['/joint_states'].append, KEEP,
                             raw=True)
    node.create_subscription(Clock, '/clock', got['/clock'].append, KEEP)
    with Recording.open(path) as rec:
        recorded = rec.raw_messages('/joint_states').payloads
        ticks = sorted(set(rec.raw_messages('/joint_states').log_time_ns)
                       | set(rec.raw_messages('/fes/muscle_states').log_time_ns))
    # The player waits for this node's subscriptions to match before the first message.
    player = start('play', path, '--rate', '0.5', '--quiet')
    try:
        assert wait_for(lambda: player.poll() is not None, TIMEOUT_S, executor)
        code, stdout, stderr = finish(player, TIMEOUT_S)
        wait_for(lambda: len(got['/joint_states']) >= len(recorded), 2.0, executor)
    finally:
        if player.poll() is None:
            player.kill()
            player.communicate()
    assert code == 0, stderr
    assert got['/joint_states'] == recorded
    clock_ns = [c.clock.sec * 10**9 + c.clock.nanosec for c in got['/clock']]
    # One tick per recorded log time, in order, the first before the first message.
    assert clock_ns == sorted(clock_ns) and set(ticks) <= set(clock_ns)
    assert f'played {len(recorded)}' not in stdout  # every topic is played, not only these
    assert stdout.startswith('played ') and ' /clock ticks' in stdout


def test_play_and_from_reject_a_file_that_is_not_a_recording(tmp_path, capsys):
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(b'not an mcap file at all')
    assert cli.main(['play', str(bad)]) == 2
    assert cli.main(['run', '--from', str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count('not an MCAP file') == 2 and 'Traceback' not in err


def test_play_of_a_cut_file_without_complete_chunk_is_a_clear_error(live_run, tmp_path, capsys):
    _, path, _, _ = live_run
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(path.read_bytes()[:4000])
    assert cli.main(['play', str(cut)]) == 2
    err = capsys.readouterr().err
    assert 'cut off before it was finalised' in err and 'Traceback' not in err


def test_from_needs_the_recorded_parameters(tmp_path, capsys):
    old = tmp_path / 'old.mcap'
    with McapWriter(old) as writer:
        writer.add_scenario('swing_up', (REPO / 'config/swing_up.yaml').read_text())
    assert cli.main(['run', '--from', str(old)]) == 2
    assert cli.main(['run', '--from', str(old), '--duration', '1']) == 2
    err = capsys.readouterr().err
    assert 'no fes_sim_run metadata' in err and 'would change them' in err
    assert 'Traceback' not in err


@pytest.mark.parametrize('layout', [[], ['--single-process']], ids=['processes', 'one-process'])
def test_a_run_recorded_on_a_loaded_machine_loses_no_message(tmp_path, layout):
    """Two busy processes beside the run (as many as the machine's cores): every message held."""
    import subprocess
    import sys
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(2)]
    try:
        out = tmp_path / 'loaded.mcap'
        code, _, err = finish(start('run', 'config/swing_up.yaml', '--duration', SWING_UP_S,
                                    '--output', out, '--quiet', *layout), 120)
    finally:
        for process in busy:
            process.kill()
            process.wait()
    assert code == 0, err
    with Recording.open(out) as rec:
        check = read_count_check(rec)
        assert check is not None and check['status'] == 'ok', check
        for topic, counts in check['topics'].items():
            assert counts['published'] == counts['recorded'] == rec.topics[topic].count, topic
        assert rec.topics['/joint_states'].count == rec.topics['/fes/muscle_states'].count \
            == N_STEPS + 1
