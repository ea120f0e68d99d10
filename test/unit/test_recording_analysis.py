"""fes-sim info / plot / export on a small recording (no rclpy)."""
import numpy as np
import pandas
import pytest

from fes_sim import cli
from fes_sim.cli.export import export_paths
from fes_sim.cli.plot import plot_recording
from fes_sim.recording import McapWriter, Recording
import recording_samples as samples

# The sample has DEMAR muscles and a Ding 2003 one (recording_samples.MODEL_STATES).
PANELS = ['knee angle Q (flexion positive)', 'muscle torque on the knees (flexion positive)',
          'total force', 'fatigue: fraction of the rested maximal force left',
          'voluntary activation a from EMG',
          'active stiffness k_c', 'contractile force F_c', 'contractile strain eps_c',
          'Ding CN, normalised Ca2+-troponin complex', 'Ding force scaling factor A',
          'Ding sensitivity of the cross-bridges Km', 'Ding force decline time constant tau1']


@pytest.fixture(scope='module')
def sample(tmp_path_factory):
    path = tmp_path_factory.mktemp('analysis') / 'run.mcap'
    payloads, _, _ = samples.write_sample(path, n_steps=300)
    return path, {t: len(p) for t, p in payloads.items()}


def test_info_lists_topics_counts_duration_scenario(sample, capsys):
    path, counts = sample
    assert cli.main(['info', str(path)]) == 0
    out = capsys.readouterr().out
    assert 'scenario:    sample_swing' in out
    assert 'duration 0.299 s' in out and 'complete' in out
    for topic, count in counts.items():
        line = next(line for line in out.splitlines() if line.startswith(topic + ' '))
        assert samples.TOPICS[topic] in line and f' {count} ' in line
    assert 'scenario.yaml (application/yaml' in out


def test_plot_has_the_figure_5_panels(sample, tmp_path):
    path, _ = sample
    with Recording.open(path) as rec:
        titles = plot_recording(rec, tmp_path / 'fig.svg')
    assert titles == PANELS
    svg = (tmp_path / 'fig.svg').read_text()
    assert svg.count('id="axes_') == len(PANELS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['fig.svg']


def test_plot_command_writes_png_beside_the_recording(sample, capsys):
    path, _ = sample
    target = path.with_suffix('.png')
    assert cli.main(['plot', str(path)]) == 0
    assert target.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert target.stat().st_size > 20_000
    assert f'wrote {target}' in capsys.readouterr().out
    target.unlink()


@pytest.mark.parametrize('argv_tail, message', [
    (['-o', 'fig.jpg'], "figure format '.jpg'"),
    (['--muscle-topic', '/clock'], 'is rosgraph_msgs/msg/Clock, not')])
def test_plot_bad_input_exits_2(sample, tmp_path, capsys, argv_tail, message):
    path, _ = sample
    argv_tail = [str(tmp_path / a) if a.endswith('.jpg') else a for a in argv_tail]
    assert cli.main(['plot', str(path), *argv_tail]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_plot_needs_muscle_states(tmp_path, capsys):
    path = tmp_path / 'joints_only.mcap'
    rng = np.random.default_rng(0)
    with McapWriter(path) as writer:
        writer.add_topic('/joint_states', samples.TOPICS['/joint_states'])
        writer.write('/joint_states', samples.joint_state(0, rng), 0)
    assert cli.main(['plot', str(path)]) == 2
    assert 'no fes_sim_msgs/msg/MuscleStates topic' in capsys.readouterr().err


def test_export_csv_one_file_per_topic(sample, tmp_path, capsys):
    path, counts = sample
    out = tmp_path / 'out.csv'
    assert cli.main(['export', str(path), '-o', str(out)]) == 0
    expected = export_paths(out, list(samples.TOPICS))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        p.name for p in expected.values())
    assert expected['/joint_states'].name == 'out.joint_states.csv'
    with Recording.open(path) as rec:
        js = rec.joint_states()
        stim = rec.stimulation()
    frames = {t: pandas.read_csv(p) for t, p in expected.items()}
    for topic in ('/joint_states', '/muscle_states', '/clock'):
        assert len(frames[topic]) == counts[topic]
    assert len(frames['/stimulation']) == sum(len(c) for c in stim.channels)
    joints = frames['/joint_states']
    assert list(joints.columns[:4]) == ['t', 'log_time_ns', 'publish_time_ns',
                                        'position.right_hip_flexion']
    assert np.array_equal(joints['position.right_knee'].to_numpy(),
                          js.position[:, js.index('right_knee')])
    assert np.array_equal(joints['velocity.left_knee'].to_numpy(),
                          js.velocity[:, js.index('left_knee')], equal_nan=True)
    muscles = frames['/muscle_states']
    assert 'k_c.right_quadriceps' in muscles.columns
    with Recording.open(path) as rec:
        ms = rec.muscle_states()
    assert np.array_equal(muscles['fatigue.left_hamstrings'].to_numpy(),
                          ms.fatigue[:, ms.index('left_hamstrings')])
    values, unit = ms.model_state('right_hamstrings', 'a')
    assert unit == 'N/s'
    assert np.array_equal(muscles['right_hamstrings/a [N/s]'].to_numpy(), values)
    assert list(muscles.columns[-len(samples.MODEL_STATES):]) == [
        f'{m}/{s} [{u}]' for m, s, u in samples.MODEL_STATES]
    assert 'wrote' in capsys.readouterr().out


def test_export_parquet_single_topic(sample, tmp_path):
    path, counts = sample
    out = tmp_path / 'muscles.parquet'
    assert cli.main(['export', str(path), '-o', str(out), '--topic', 'muscle_states']) == 0
    frame = pandas.read_parquet(out)
    assert len(frame) == counts['/muscle_states']
    assert [p.name for p in tmp_path.iterdir()] == ['muscles.parquet']


def test_to_frames(sample):
    path, counts = sample
    with Recording.open(path) as rec:
        frames = rec.to_frames()
    assert {t: len(f) for t, f in frames.items() if t != '/stimulation'} == {
        t: c for t, c in counts.items() if t != '/stimulation'}


@pytest.mark.parametrize('argv_tail, code, message', [
    (['-o', 'out.txt'], 2, "export format '.txt'"),
    (['-o', 'out.csv', '--topic', '/nope'], 2, "no topic '/nope'"),
    (['-o', 'missing_dir/out.csv'], 2, 'missing_dir does not exist')])
def test_export_errors(sample, tmp_path, capsys, argv_tail, code, message):
    path, _ = sample
    argv_tail = [str(tmp_path / a) if a.startswith(('out', 'missing')) else a
                 for a in argv_tail]
    assert cli.main(['export', str(path), *argv_tail]) == code
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err
    assert list(tmp_path.iterdir()) == []
