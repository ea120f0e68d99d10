"""Bad input through the command line and into a running co-simulation (docs/bad_input.md).

Each test checks one row of the catalogue (the stimulation guard's rows
are in test/unit/test_guard.py; rows that other tests already cover name
those tests in the table). A row checks the exit code, that the message
names the field, that there is no traceback, and that nothing is left
half-written.
"""

import math
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from fes_sim import cli, scenario
from fes_sim.recording import Recording
from fes_sim.ros import launcher
from fes_sim.sim import engine

from process_helpers import EXTERNAL, in_process, REPO, start, SWING_UP  # noqa: I100
sys.path.insert(0, str(REPO / 'test' / 'unit'))
import recording_samples as samples  # noqa: E402  (the unit tests' synthetic recordings)
from ros_helpers import last_guard_counts, wait_for  # noqa: E402, I100


def write_scenario(tmp_path: Path, change) -> Path:
    data = yaml.safe_load(SWING_UP.read_text())
    change(data)
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def assert_no_temporary_files(directory: Path) -> None:
    left = [p.name for p in directory.iterdir() if '.tmp' in p.name or p.name.endswith('.part')]
    assert not left, left


# ------------------------------------------------------------- into a running run

def _publisher_node(name: str):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from fes_sim_msgs.msg import Stimulation
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(name, context=context)
    pub = node.create_publisher(Stimulation, 'fes/stimulation', QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    return context, node, pub


def _stimulation(frame_id, stamp_s, channels, pw, i, f):
    from fes_sim_msgs.msg import Stimulation
    msg = Stimulation()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, nanosec = divmod(int(round(stamp_s * 1e9)), 10**9)
    msg.header.stamp.nanosec = nanosec
    msg.channel = list(channels)
    msg.pulse_width, msg.intensity, msg.frequency = list(pw), list(i), list(f)
    return msg


def _run_with_messages(tmp_path, scenario_path, duration, messages, subscribers=2,
                       after_one_step=()):
    """Publish ``messages`` into a ``fes-sim run`` before its first step; wait for its end.

    The run (every node in one process: what is checked is what the nodes do
    with the messages) starts paused. This node publishes once its writer has matched the
    run's ``subscribers`` subscriptions (muscles and recorder) and waits until every
    one has acknowledged every message. With ``after_one_step``, it then lets the
    run take one step (fes/step), waits until the recorder reports that step on
    fes/ack, and publishes those the same way. Only then does it resume the run
    (fes/resume): what reaches the run, and when, does not depend on how long
    discovery takes.
    """
    from fes_sim_msgs.msg import StepAck
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_srvs.srv import Trigger
    out = tmp_path / 'run.mcap'
    proc = start('run', scenario_path, '--duration', duration, '--output', out, '-q',
                 '--single-process', '--set', 'coordinator.start_paused=true',
                 stdout=subprocess.DEVNULL)
    context, node, pub = _publisher_node(messages[0].header.frame_id)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    services = {name: node.create_client(Trigger, f'fes/{name}') for name in ('step', 'resume')}
    # The recorder repeats its latest progress every 0.25 s while it waits for a permit.
    recorded_step = []
    node.create_subscription(StepAck, 'fes/ack', lambda ack: recorded_step.append(ack.step)
                             if ack.header.frame_id == 'recorder' and
                             ack.kind == StepAck.PROGRESS else None,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def call(name):
        future = services[name].call_async(Trigger.Request())
        assert wait_for(future.done, 30.0, executor) and future.result().success, name

    def publish(batch):
        for msg in batch:
            pub.publish(msg)
        assert pub.wait_for_all_acked(Duration(seconds=30)), 'messages not acknowledged'
    try:
        assert wait_for(lambda: proc.poll() is not None or (
            pub.get_subscription_count() >= subscribers and
            all(c.service_is_ready() for c in services.values())), 60.0, executor), \
            'the run was not discovered in 60 s'
        assert proc.poll() is None, 'the run ended before it was resumed:\n' + proc.stderr.read()
        publish(messages)
        if after_one_step:
            call('step')
            assert wait_for(lambda: 1 in recorded_step, 30.0, executor), \
                'the recorder did not report the first step'
            publish(after_one_step)
        call('resume')
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    return proc.returncode, err, out


def test_bad_stimulation_into_a_free_running_run_is_rejected_and_counted(tmp_path):
    q, h = 'right_quadriceps', 'right_hamstrings'
    nan, inf = math.nan, math.inf
    bad = 'bad_controller'
    messages = [
        _stimulation(bad, 0.0101, [q], [nan], [0.05], [40.0]),               # non-finite
        _stimulation(bad, 0.0102, [q], [300e-6], [inf], [40.0]),             # non-finite
        _stimulation(bad, 0.0103, [q, h], [300e-6], [0.05] * 2, [40.0] * 2),  # lengths
        _stimulation(bad, 0.0104, ['right_quads'], [300e-6], [0.05], [40.0]),  # unknown
        _stimulation(bad, 0.0105, [q, q], [300e-6] * 2, [0.05] * 2, [40.0] * 2),  # twice
        _stimulation(bad, 0.0106, [], [], [], []),                            # empty
        _stimulation(bad, 0.0107, [h], [-1e-4], [0.05], [1000.0]),            # 2 clamped
        _stimulation(bad, 5000.0, [q], [400e-6], [0.08], [50.0]),             # valid, odd stamp
    ] + [_stimulation(bad, 0.02 + 1e-4 * j, [h], [nan], [0.05], [40.0]) for j in range(50)]
    code, err, out = _run_with_messages(tmp_path, EXTERNAL, 1.0, messages)
    assert code == 0, err
    assert 'Traceback' not in err
    assert "stimulation from 'bad_controller' rejected: pulse_width of 'right_quadriceps' " \
           'is nan s' in err
    with Recording.open(out) as rec:
        assert rec.complete
        counts = last_guard_counts(rec)
        joints = rec.joint_states()
        muscles = rec.muscle_states()
        stimulation = rec.stimulation()
        end_ns = rec.end_ns
    # Every message is recorded as sent, at the simulated time it arrived (t = 0, before
    # the first step), the one stamped 5000 s too: the recording spans the run.
    assert sorted(stimulation.stamp_ns.tolist()) == sorted(
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in messages)
    assert np.all(stimulation.log_time_ns == 0) and end_ns == 10**9
    assert counts['rejected'] == '55'
    assert (counts['rejected_non_finite'], counts['rejected_length_mismatch'],
            counts['rejected_unknown_channel'], counts['rejected_duplicate_channel']) == \
        ('52', '1', '1', '1')
    # A flood is counted whole but logged once per kind and second.
    assert err.count('rejected: pulse_width of') + err.count('rejected: intensity of') <= 3
    assert counts['clamped_values'] == '2' and counts['accepted'] == '3'
    assert len(joints) == 1001                          # the run went on to its end
    for name in ('u', 'alpha', 'k_c', 'f_c', 'eps_c', 'eps', 'length', 'force'):
        assert np.all(np.isfinite(muscles.signal(name))), name
    assert np.all(np.isfinite(joints.position)) and np.all(np.isfinite(joints.velocity))
    # The valid command was applied (and switched off 0.2 s after, as stale).
    assert muscles.f_c[:, muscles.index(q)].max() > 1.0


def test_lockstep_stamp_far_ahead_is_rejected_in_a_run_that_goes_on_untouched(tmp_path):
    spoof = _stimulation('stimulator', 1000.0, ['right_quadriceps'], [500e-6], [0.1], [100.0])
    code, err, out = _run_with_messages(tmp_path, SWING_UP, 1.0, [spoof])
    assert 'Traceback' not in err
    assert "rejected: stamp t = 1000 s of lockstep source 'stimulator' is more than 64 steps " \
           'ahead' in err
    # The recording holds every message that reached the run, the impostor's too: one
    # stimulator message more than the stimulator published, so it is not the run's own.
    assert code == 1, err
    assert 'fes-sim run: error: recording' in err and '/fes/stimulation' in err
    with Recording.open(out) as rec:
        counts = last_guard_counts(rec)
        joints = rec.joint_states()
        stimulation = rec.stimulation()
        end_ns = rec.end_ns
    assert counts['rejected_stamp_ahead'] == counts['rejected'] == '1'
    # Logged when it arrived (before the first step), its stamp kept as sent.
    spoofed = np.flatnonzero(stimulation.stamp_ns == 1000 * 10**9)
    assert spoofed.size == 1 and stimulation.log_time_ns[spoofed[0]] == 0
    assert end_ns == 10**9
    reference = engine.run(scenario.load(SWING_UP), duration_s=1.0)
    assert np.array_equal(joints.position, reference.position)   # the run is untouched


def test_free_running_commands_stamped_zero_or_by_the_wall_clock_are_all_recorded(
        tmp_path, capsys):
    """Every command of a controller stamping 0 or the wall clock is used and recorded.

    The controller leaves its stamps at 0, or stamps with the wall clock. The
    muscles use every command; the recording holds every one, each at the
    simulated time it arrived, and spans the run (info's duration, the plot's
    shading).
    """
    h = 'right_hamstrings'
    # A burst of 100: within the depth of the subscriptions' queues (128), so that
    # every message is taken whatever the scheduling.
    zero = [_stimulation('my_controller', 0.0, [h], [1e-6 * (1 + j)], [0.05], [0.0])
            for j in range(100)]
    wall = [_stimulation('my_controller', time.time(), [h], [300e-6], [0.05], [40.0])
            for _ in range(20)]
    code, err, out = _run_with_messages(tmp_path, EXTERNAL, 0.3, zero, after_one_step=wall)
    assert code == 0, err
    with Recording.open(out) as rec:
        stimulation = rec.stimulation()
        muscles = rec.muscle_states()
        counts = last_guard_counts(rec)
        duration_s = rec.duration_s
    assert counts['accepted'] == '120' and counts['rejected'] == '0'
    assert len(stimulation) == 120
    assert stimulation.log_time_ns.tolist() == [0] * 100 + [1_000_000] * 20
    assert np.array_equal(stimulation.stamp_ns[:100], np.zeros(100))    # as sent
    assert np.all(stimulation.stamp_ns[100:] > 10**18)
    assert duration_s == pytest.approx(0.3)
    assert cli.main(['info', str(out)]) == 0
    assert 'duration 0.300 s' in capsys.readouterr().out
    # The stimulation the plot shades: 0 Hz from t = 0, 40 Hz from t = 1 ms on.
    held = stimulation.held(h, muscles.t)
    assert np.array_equal(held, np.where(muscles.t < 1e-3 - 1e-9, 0.0, 40.0))
    code, err = in_process(capsys, 'plot', out, '-o', tmp_path / 'run.png')
    assert code == 0, err


# ------------------------------------------------------------- scenario files

def _deleted(key):
    return lambda data: data.pop(key)


@pytest.mark.parametrize('change, message', [
    (_deleted('duration'), "scenario: missing key 'duration'"),
    (lambda d: d.update(duraton=d.pop('duration')),
     "scenario: unknown key 'duraton' (did you mean 'duration'?)"),
    (lambda d: d.update(duration='long'),
     "scenario.duration: must be a positive number, got 'long'"),
    (lambda d: d.update(step=0.5), 'scenario.step: must be <= 0.01 s, got 0.5'),
    (lambda d: d.update(external={'mode': 'lock'}), 'scenario.external.mode: must be one '
     "of ['free_running', 'lockstep'], got 'lock'"),
    (lambda d: d['stimulation'][0].update(first=['right_hamstring']), 'right_hamstring'),
], ids=['missing-key', 'misspelt-key', 'wrong-type', 'out-of-range',
        'bad-external', 'unknown-channel-in-protocol'])
def test_bad_scenario_file_exits_2_naming_the_key(tmp_path, capsys, change, message):
    path = write_scenario(tmp_path, change)
    out = tmp_path / 'run.mcap'
    code, err = in_process(capsys, 'run', path, '--output', out)
    assert code == 2
    assert message in err and err.startswith('fes-sim run: error: ')
    assert not out.exists()                   # refused before any node started


def test_malformed_yaml_exits_2_with_line_and_column(tmp_path, capsys):
    path = tmp_path / 'bad.yaml'
    path.write_text('name: x\nduration: [1.0\nmuscles: {}\n')
    code, err = in_process(capsys, 'run', path)
    assert code == 2
    assert 'malformed YAML at line 3, column' in err and str(path) in err


def test_missing_scenario_file_exits_2(tmp_path, capsys):
    code, err = in_process(capsys, 'run', tmp_path / 'nowhere.yaml')
    assert code == 2
    assert 'cannot read' in err and 'nowhere.yaml' in err


# ------------------------------------------------------------- command-line options

@pytest.mark.parametrize('value', ['0', '-1', 'nan'])
def test_bad_duration_exits_2(capsys, value):
    code, err = in_process(capsys, 'run', SWING_UP, '--duration', value)
    assert code == 2
    assert '--duration: must be > 0 s' in err


def test_set_for_an_unknown_node_exits_2(capsys):
    code, err = in_process(capsys, 'run', SWING_UP, '--set', 'controler.target=0.4')
    assert code == 2
    assert "--set controler.target: no node 'controler' in this run" in err


# ------------------------------------------------------------- output paths

def test_run_output_that_exists_is_refused_and_left_alone(tmp_path, capsys):
    out = tmp_path / 'run.mcap'
    out.write_bytes(b'precious')
    code, err = in_process(capsys, 'run', SWING_UP, '--output', out)
    assert code == 2
    assert f'--output {out}: already exists (--overwrite replaces it)' in err
    assert out.read_bytes() == b'precious'


def test_run_output_that_exists_is_accepted_with_overwrite(tmp_path):
    out = tmp_path / 'run.mcap'
    out.write_bytes(b'old')
    target, bag = launcher._recording_target(str(out), None, overwrite=True)
    assert (target, bag) == (str(out.resolve()), False)


@pytest.mark.parametrize('where', ['missing-dir', 'under-a-file'])
def test_run_output_in_an_unusable_directory_exits_2(tmp_path, capsys, where):
    (tmp_path / 'afile').write_text('x')
    parent = tmp_path / ('missing' if where == 'missing-dir' else 'afile')
    code, err = in_process(capsys, 'run', SWING_UP, '--output', parent / 'run.mcap')
    assert code == 2
    assert f'--output {parent / "run.mcap"}: directory {parent} ' + (
        'does not exist' if where == 'missing-dir' else 'is not a directory') in err


def test_run_output_that_is_a_directory_exits_2(tmp_path, capsys):
    (tmp_path / 'runs.mcap').mkdir()
    code, err = in_process(capsys, 'run', SWING_UP, '--output', tmp_path / 'runs.mcap')
    assert code == 2
    assert f'--output {tmp_path / "runs.mcap"}: is a directory; give a file name' in err


@pytest.fixture
def sample(tmp_path):
    path = tmp_path / 'sample.mcap'
    samples.write_sample(path, n_steps=300)
    return path


def test_export_over_an_existing_file_replaces_it_whole(sample, tmp_path, capsys):
    out = tmp_path / 'js.csv'
    out.write_text('old\n')
    code, err = in_process(capsys, 'export', sample, '-o', out, '--topic', '/joint_states')
    assert code == 0, err
    assert out.read_text().startswith('t,') and len(out.read_text().splitlines()) == 301
    assert_no_temporary_files(tmp_path)


def test_export_to_an_unwritable_place_exits_2(sample, tmp_path, capsys):
    (tmp_path / 'afile').write_text('x')
    out = tmp_path / 'afile' / 'js.csv'
    code, err = in_process(capsys, 'export', sample, '-o', out)
    assert code == 2
    assert f'-o {out}: directory {tmp_path / "afile"} is not a directory' in err
    assert (tmp_path / 'afile').read_text() == 'x'


def test_plot_over_an_existing_file_replaces_it_whole(sample, tmp_path, capsys):
    out = tmp_path / 'fig.png'
    out.write_text('old')
    code, err = in_process(capsys, 'plot', sample, '-o', out)
    assert code == 0, err
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert_no_temporary_files(tmp_path)


def test_plot_to_an_unwritable_place_exits_2(sample, tmp_path, capsys):
    (tmp_path / 'afile').write_text('x')
    out = tmp_path / 'afile' / 'fig.png'
    code, err = in_process(capsys, 'plot', sample, '-o', out)
    assert code == 2
    assert f'-o {out}: directory {tmp_path / "afile"} is not a directory' in err


def test_demo_output_that_is_a_file_exits_2(tmp_path, capsys):
    (tmp_path / 'afile').write_text('x')
    code, err = in_process(capsys, 'demo', '--output', tmp_path / 'afile')
    assert code == 2
    assert f'--output {tmp_path / "afile"}: is not a directory' in err


# ------------------------------------------------------------- recordings

@pytest.fixture
def cut(sample, tmp_path):
    """Return the sample cut in its middle, as a killed recorder leaves it."""
    path = tmp_path / 'cut.mcap'
    data = sample.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    return path


def test_info_of_a_cut_recording_summarises_it_warns_and_exits_2(cut, capsys):
    code = cli.main(['info', str(cut)])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert 'NOT finalised (writer killed?): read up to its last complete chunk' in out
    assert '/joint_states' in out
    assert err.strip() == (f'fes-sim info: warning: {cut} is not finalised (writer killed?): '
                           'only its complete chunks were read')


def test_plot_of_a_cut_recording_draws_its_complete_chunks(cut, tmp_path, capsys):
    code, err = in_process(capsys, 'plot', cut, '-o', tmp_path / 'cut.png')
    assert code == 2
    assert 'warning: ' in err and 'is not finalised' in err
    assert (tmp_path / 'cut.png').stat().st_size > 10_000


def test_export_of_a_cut_recording_has_its_complete_chunks(cut, sample, tmp_path,
                                                           capsys):
    out = tmp_path / 'cut.csv'
    code, err = in_process(capsys, 'export', cut, '-o', out, '--topic', '/joint_states')
    assert code == 2
    assert 'warning: ' in err and 'is not finalised' in err
    rows = len(out.read_text().splitlines()) - 1
    assert 0 < rows < 300


def test_recording_cut_before_its_first_chunk_plot_and_export_exit_2(sample, tmp_path, capsys):
    path = tmp_path / 'head.mcap'
    path.write_bytes(sample.read_bytes()[:200])
    code, err = in_process(capsys, 'plot', path, '-o', tmp_path / 'x.png')
    assert code == 2
    assert 'no sensor_msgs/msg/JointState topic' in err
    code, err = in_process(capsys, 'export', path, '-o', tmp_path / 'x.csv')
    assert code == 2
    assert not (tmp_path / 'x.png').exists() and not (tmp_path / 'x.csv').exists()
