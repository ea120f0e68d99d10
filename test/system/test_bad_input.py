"""Bad input through the command line and into a running co-simulation (docs/bad_input.md).

Each test is one row of the catalogue; its name carries the row number
(rows 1-16, the stimulation guard, are in test/unit/test_guard.py; rows
that existing tests already cover name those tests in the table). A row
checks the exit code, that the message names the field, that there is no
traceback, and that nothing is left half-written.
"""

import math
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from fes_sim import cli, engine, launcher, scenario
from fes_sim.recording import Recording

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config'
SWING_UP = CONFIG / 'swing_up.yaml'
EXTERNAL = CONFIG / 'external_control.yaml'
sys.path.insert(0, str(REPO / 'test' / 'unit'))
import recording_samples as samples  # noqa: E402  (the unit tests' synthetic recordings)
from ros_helpers import last_guard_counts  # noqa: E402, I100


def fes_sim(capsys, *argv: str) -> tuple[int, str]:
    """Exit code and stderr of the fes-sim command line, run in this process."""
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    return code, err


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
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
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
                       repeat_s=None):
    """Start fes-sim run, publish ``messages`` once the run's subscribers match, wait for it.

    This node sees a subscription before that subscription has matched this
    node's writer (discovery is not symmetric), and a volatile reader that
    matches late never gets what was sent before: with ``repeat_s`` the
    messages go out again every repeat_s (s, wall) until the run ends.
    """
    from rclpy.duration import Duration
    out = tmp_path / 'run.mcap'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'fes_sim.cli', 'run', str(scenario_path), '--duration',
         str(duration), '--realtime-factor', '1', '--output', str(out), '-q'],
        cwd=REPO, env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True)
    context, node, pub = _publisher_node(messages[0].header.frame_id)
    try:
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() < subscribers:      # muscles and recorder
            if proc.poll() is not None:
                raise AssertionError('the run ended before this node was discovered:\n'
                                     + proc.stderr.read())
            assert time.monotonic() < deadline, 'the run was not discovered in 60 s'
            time.sleep(0.05)
        for msg in messages:
            pub.publish(msg)
        while repeat_s is not None and proc.poll() is None:
            time.sleep(repeat_s)
            for msg in messages:
                pub.publish(msg)
        pub.wait_for_all_acked(Duration(seconds=2))   # what arrived is checked by the caller
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        node.destroy_node()
        context.try_shutdown()
    return proc.returncode, err, out


def test_row_17_bad_stimulation_into_a_free_running_run(tmp_path):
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
    code, err, out = _run_with_messages(tmp_path, EXTERNAL, 2.0, messages)
    assert code == 0, err
    assert 'Traceback' not in err
    assert "stimulation from 'bad_controller' rejected: pulse_width of 'right_quadriceps' " \
           'is nan s' in err
    with Recording.open(out) as rec:
        assert rec.complete
        counts = last_guard_counts(rec)
        joints = rec.joint_states()
        muscles = rec.muscle_states()
    assert counts['rejected'] == '55'
    assert (counts['rejected_non_finite'], counts['rejected_length_mismatch'],
            counts['rejected_unknown_channel'], counts['rejected_duplicate_channel']) == \
        ('52', '1', '1', '1')
    # A flood is counted whole but logged once per kind and second.
    assert err.count('rejected: pulse_width of') + err.count('rejected: intensity of') <= 3
    assert counts['clamped_values'] == '2' and counts['accepted'] == '3'
    assert len(joints) == 2001                          # the run went on to its end
    for name in ('u', 'alpha', 'k_c', 'f_c', 'eps_c', 'eps', 'length', 'force'):
        assert np.all(np.isfinite(muscles.signal(name))), name
    assert np.all(np.isfinite(joints.position)) and np.all(np.isfinite(joints.velocity))
    # The valid command was applied (and switched off 0.2 s after, as stale).
    assert muscles.f_c[:, muscles.index(q)].max() > 1.0


def test_row_18_lockstep_stamp_far_ahead_rejected_in_a_run(tmp_path):
    spoof = _stimulation('stimulator', 1000.0, ['right_quadriceps'], [500e-6], [0.1], [100.0])
    # 4 s at wall-clock pace: time for the muscles' reader to match this node's writer
    # under load (a fresh-clone test run saw no spoof in a 2 s run).
    code, err, out = _run_with_messages(tmp_path, SWING_UP, 4.0, [spoof], repeat_s=0.1)
    assert 'Traceback' not in err
    assert "rejected: stamp t = 1000 s of lockstep source 'stimulator' is more than 64 steps " \
           'ahead' in err
    # If the recorder got the spoof too (its subscription may match the test's
    # publisher later than the muscles' did), it holds more stimulator messages than
    # the stimulator published, and the exit code says the recording is not the run's own.
    if code == 1:
        assert 'fes-sim run: error: recording' in err and '/fes/stimulation' in err
    else:
        assert code == 0, err
    with Recording.open(out) as rec:
        counts = last_guard_counts(rec)
        joints = rec.joint_states()
    # Every spoof that reached the muscles was rejected, none applied.
    assert int(counts['rejected_stamp_ahead']) >= 1
    assert int(counts['rejected']) == int(counts['rejected_stamp_ahead'])
    reference = engine.run(scenario.load(SWING_UP), duration_s=4.0)
    assert np.array_equal(joints.position, reference.position)   # the run is untouched


# ------------------------------------------------------------- scenario files

def _deleted(key):
    return lambda data: data.pop(key)


@pytest.mark.parametrize('row, change, message', [
    (19, _deleted('duration'), "scenario: missing key 'duration'"),
    (20, lambda d: d.update(duraton=d.pop('duration')),
     "scenario: unknown key 'duraton' (did you mean 'duration'?)"),
    (21, lambda d: d.update(duration='long'),
     "scenario.duration: must be a positive number, got 'long'"),
    (22, lambda d: d.update(step=0.5), 'scenario.step: must be <= 0.01 s, got 0.5'),
    (25, lambda d: d.update(external={'mode': 'lock'}), 'scenario.external.mode: must be one '
     "of ['free_running', 'lockstep'], got 'lock'"),
    (26, lambda d: d['stimulation'][0].update(first=['right_hamstring']), 'right_hamstring'),
], ids=['row19-missing-key', 'row20-misspelt-key', 'row21-wrong-type', 'row22-out-of-range',
        'row25-bad-external', 'row26-unknown-channel-in-protocol'])
def test_rows_19_26_bad_scenario_file_exits_2_naming_the_key(tmp_path, capsys, row, change,
                                                               message):
    path = write_scenario(tmp_path, change)
    out = tmp_path / 'run.mcap'
    code, err = fes_sim(capsys, 'run', path, '--output', out)
    assert code == 2
    assert message in err and err.startswith('fes-sim run: error: ')
    assert not out.exists()                   # refused before any node started


def test_row_23_malformed_yaml_exits_2_with_line_and_column(tmp_path, capsys):
    path = tmp_path / 'bad.yaml'
    path.write_text('name: x\nduration: [1.0\nmuscles: {}\n')
    code, err = fes_sim(capsys, 'run', path)
    assert code == 2
    assert 'malformed YAML at line 3, column' in err and str(path) in err


def test_row_24_missing_scenario_file_exits_2(tmp_path, capsys):
    code, err = fes_sim(capsys, 'run', tmp_path / 'nowhere.yaml')
    assert code == 2
    assert 'cannot read' in err and 'nowhere.yaml' in err


# ------------------------------------------------------------- command-line options

@pytest.mark.parametrize('value', ['0', '-1', 'nan'])
def test_row_27_bad_duration_exits_2(capsys, value):
    code, err = fes_sim(capsys, 'run', SWING_UP, '--duration', value)
    assert code == 2
    assert '--duration: must be > 0 s' in err


def test_row_28_set_for_an_unknown_node_exits_2(capsys):
    code, err = fes_sim(capsys, 'run', SWING_UP, '--set', 'controler.target=0.4')
    assert code == 2
    assert "--set controler.target: no node 'controler' in this run" in err


# ------------------------------------------------------------- output paths

def test_row_29_run_output_exists_is_refused_and_left_alone(tmp_path, capsys):
    out = tmp_path / 'run.mcap'
    out.write_bytes(b'precious')
    code, err = fes_sim(capsys, 'run', SWING_UP, '--output', out)
    assert code == 2
    assert f'--output {out}: already exists (--overwrite replaces it)' in err
    assert out.read_bytes() == b'precious'


def test_row_30_run_output_exists_with_overwrite_is_accepted(tmp_path):
    out = tmp_path / 'run.mcap'
    out.write_bytes(b'old')
    target, bag = launcher._recording_target(str(out), None, overwrite=True)
    assert (target, bag) == (str(out.resolve()), False)


@pytest.mark.parametrize('where', ['missing-dir', 'under-a-file'])
def test_row_31_run_output_directory_unusable_exits_2(tmp_path, capsys, where):
    (tmp_path / 'afile').write_text('x')
    parent = tmp_path / ('missing' if where == 'missing-dir' else 'afile')
    code, err = fes_sim(capsys, 'run', SWING_UP, '--output', parent / 'run.mcap')
    assert code == 2
    assert f'--output {parent / "run.mcap"}: directory {parent} ' + (
        'does not exist' if where == 'missing-dir' else 'is not a directory') in err


def test_row_32_run_output_is_a_directory_exits_2(tmp_path, capsys):
    (tmp_path / 'runs.mcap').mkdir()
    code, err = fes_sim(capsys, 'run', SWING_UP, '--output', tmp_path / 'runs.mcap')
    assert code == 2
    assert f'--output {tmp_path / "runs.mcap"}: is a directory; give a file name' in err


@pytest.fixture
def sample(tmp_path):
    path = tmp_path / 'sample.mcap'
    samples.write_sample(path, n_steps=300)
    return path


def test_row_33_export_over_an_existing_file_replaces_it_whole(sample, tmp_path, capsys):
    out = tmp_path / 'js.csv'
    out.write_text('old\n')
    code, err = fes_sim(capsys, 'export', sample, '-o', out, '--topic', '/joint_states')
    assert code == 0, err
    assert out.read_text().startswith('t,') and len(out.read_text().splitlines()) == 301
    assert_no_temporary_files(tmp_path)


def test_row_34_export_to_an_unwritable_place_exits_2(sample, tmp_path, capsys):
    (tmp_path / 'afile').write_text('x')
    out = tmp_path / 'afile' / 'js.csv'
    code, err = fes_sim(capsys, 'export', sample, '-o', out)
    assert code == 2
    assert f'-o {out}: directory {tmp_path / "afile"} is not a directory' in err
    assert (tmp_path / 'afile').read_text() == 'x'


def test_row_35_plot_over_an_existing_file_replaces_it_whole(sample, tmp_path, capsys):
    out = tmp_path / 'fig.png'
    out.write_text('old')
    code, err = fes_sim(capsys, 'plot', sample, '-o', out)
    assert code == 0, err
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert_no_temporary_files(tmp_path)


def test_row_36_plot_to_an_unwritable_place_exits_2(sample, tmp_path, capsys):
    (tmp_path / 'afile').write_text('x')
    out = tmp_path / 'afile' / 'fig.png'
    code, err = fes_sim(capsys, 'plot', sample, '-o', out)
    assert code == 2
    assert f'-o {out}: directory {tmp_path / "afile"} is not a directory' in err


def test_row_37_demo_output_is_a_file_exits_2(tmp_path, capsys):
    (tmp_path / 'afile').write_text('x')
    code, err = fes_sim(capsys, 'demo', '--output', tmp_path / 'afile')
    assert code == 2
    assert f'--output {tmp_path / "afile"}: is not a directory' in err


def test_row_38_demo_replaces_existing_figures_whole(tmp_path, capsys):
    (tmp_path / 'swing_up.png').write_text('old')
    code, err = fes_sim(capsys, 'demo', '--output', tmp_path)
    assert code == 0, err
    for name in ('swing_up.png', 'muscle_demo.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert_no_temporary_files(tmp_path)


# ------------------------------------------------------------- recordings

@pytest.fixture
def cut(sample, tmp_path):
    """The sample cut in its middle, as a killed recorder leaves it."""
    path = tmp_path / 'cut.mcap'
    data = sample.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    return path


def test_row_42_info_of_a_cut_recording_summarises_it_warns_and_exits_2(cut, capsys):
    code = cli.main(['info', str(cut)])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert 'NOT finalised (writer killed?): read up to its last complete chunk' in out
    assert '/joint_states' in out
    assert err.strip() == (f'fes-sim info: warning: {cut} is not finalised (writer killed?): '
                           'only its complete chunks were read')


def test_row_43_plot_of_a_cut_recording_draws_its_complete_chunks(cut, tmp_path, capsys):
    code, err = fes_sim(capsys, 'plot', cut, '-o', tmp_path / 'cut.png')
    assert code == 2
    assert 'warning: ' in err and 'is not finalised' in err
    assert (tmp_path / 'cut.png').stat().st_size > 10_000


def test_row_44_export_of_a_cut_recording_has_its_complete_chunks(cut, sample, tmp_path,
                                                                  capsys):
    out = tmp_path / 'cut.csv'
    code, err = fes_sim(capsys, 'export', cut, '-o', out, '--topic', '/joint_states')
    assert code == 2
    assert 'warning: ' in err and 'is not finalised' in err
    rows = len(out.read_text().splitlines()) - 1
    assert 0 < rows < 300


def test_row_46_cut_before_its_first_chunk_plot_and_export_exit_2(sample, tmp_path, capsys):
    path = tmp_path / 'head.mcap'
    path.write_bytes(sample.read_bytes()[:200])
    code, err = fes_sim(capsys, 'plot', path, '-o', tmp_path / 'x.png')
    assert code == 2
    assert 'no sensor_msgs/msg/JointState topic' in err
    code, err = fes_sim(capsys, 'export', path, '-o', tmp_path / 'x.csv')
    assert code == 2
    assert not (tmp_path / 'x.png').exists() and not (tmp_path / 'x.csv').exists()
