"""The fes-sim command line as a user runs it: the in-process tools."""

import os
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[2]


def fes_sim(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'fes_sim.cli', *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300, env=dict(os.environ))


def test_simulate_writes_the_figure(tmp_path):
    out = tmp_path / 'fig.png'
    run = fes_sim('simulate', 'config/swing_up.yaml', '--duration', '0.3', '--plot', str(out))
    assert run.returncode == 0, run.stderr
    assert 'real time' in run.stdout
    assert out.stat().st_size > 10_000


def test_demo_records_the_cosimulation_and_writes_both_figures(tmp_path):
    run = fes_sim('demo', '--output', str(tmp_path))
    assert run.returncode == 0, run.stderr
    for name in ('swing_up.png', 'muscle_demo.png'):
        assert (tmp_path / name).stat().st_size > 10_000
    assert 'largest relative difference from the co-simulation (joint angles, muscle ' \
        'forces): 0' in run.stdout
    from fes_sim.recording import Recording
    with Recording.open(tmp_path / 'swing_up.mcap') as rec:
        assert rec.complete
        assert len(rec.joint_states()) == 2001
    # Run again: the demo replaces its own outputs.
    again = fes_sim('demo', '--output', str(tmp_path))
    assert again.returncode == 0, again.stderr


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
        run = subprocess.run([sys.executable, '-m', 'fes_sim.cli', 'info', str(path)],
                             cwd=REPO, stdout=write_end, stderr=subprocess.PIPE, text=True,
                             timeout=60, env=dict(os.environ))
    finally:
        os.close(write_end)
    assert run.returncode == 141
    assert run.stderr == ''
