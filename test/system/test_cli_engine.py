"""The fes-sim command line as a user runs it: the in-process tools."""

import os
import subprocess

import pytest

from process_helpers import FES_SIM, fes_sim, REPO


def test_simulate_writes_the_figure(tmp_path):
    out = tmp_path / 'fig.png'
    run = fes_sim('simulate', 'config/swing_up.yaml', '--duration', '0.3', '--plot', str(out))
    assert run.returncode == 0, run.stderr
    assert 'real time' in run.stdout
    assert out.stat().st_size > 10_000


@pytest.mark.slow
def test_demo_records_the_cosimulation_and_writes_both_figures(tmp_path):
    """The whole demo, over the outputs of an earlier one: it replaces them, whole."""
    for name in ('swing_up.mcap', 'swing_up.png', 'muscle_demo.png'):
        (tmp_path / name).write_text('old')
    run = fes_sim('demo', '--output', tmp_path)
    assert run.returncode == 0, run.stderr
    for name in ('swing_up.png', 'muscle_demo.png'):
        assert (tmp_path / name).stat().st_size > 10_000
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'largest relative difference from the co-simulation (joint angles, muscle ' \
        'forces): 0' in run.stdout
    from fes_sim.recording import Recording
    with Recording.open(tmp_path / 'swing_up.mcap') as rec:
        assert rec.complete
        assert len(rec.joint_states()) == 2001
    left = [p.name for p in tmp_path.iterdir() if '.tmp' in p.name or p.name.endswith('.part')]
    assert not left, left


@pytest.mark.parametrize('content, message', [
    ('name: x\nduration: [1\n', 'malformed YAML at line'),
    ('name: x\nduraton: 1.0\nmuscles: {}\n', "did you mean 'duration'"),
])
def test_bad_scenario_exits_2_with_a_message_and_no_traceback(tmp_path, content, message):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(content)
    run = fes_sim('simulate', str(bad))
    assert run.returncode == 2
    assert message in run.stderr
    assert 'Traceback' not in run.stderr


def test_urdf_is_written_atomically(tmp_path):
    out = tmp_path / 'human36.urdf'
    run = fes_sim('urdf', '-o', str(out))
    assert run.returncode == 0, run.stderr
    text = out.read_text()
    assert text.count('<joint ') >= 36 and 'right_knee' in text
    assert not list(tmp_path.glob('*.part'))


def test_info_into_a_closed_pipe_stops_quietly(tmp_path):
    """`fes-sim info RUN.mcap | head -1`: the reader is gone; exit 141, no error message."""
    from fes_sim.recording import McapWriter
    path = tmp_path / 'run.mcap'
    with McapWriter(path) as writer:
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    read_end, write_end = os.pipe()
    os.close(read_end)                      # every write of the child fails with EPIPE
    try:
        run = subprocess.run([*FES_SIM, 'info', str(path)], cwd=REPO, stdout=write_end,
                             stderr=subprocess.PIPE, text=True, timeout=60)
    finally:
        os.close(write_end)
    assert run.returncode == 141
    assert run.stderr == ''
