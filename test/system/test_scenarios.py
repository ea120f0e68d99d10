"""Every shipped scenario runs as a co-simulation, with a process per node and in one.

A scenario file is a ``config/*.yaml`` with the top-level keys of a scenario
(``duration`` and ``muscles``); the others there (the muscle geometry
``muscles.yaml``) are not run. Each runs a few steps only: what is checked is
that every node starts, steps and ends cleanly, and that the recording equals
the in-process engine.
"""
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
import yaml

from fes_sim import cli, scenario
from fes_sim.recording import Recording
from fes_sim.recording.provenance import read_count_check
from fes_sim.sim import engine
from fes_sim.wire.fields import MUSCLE_SIGNALS

REPO = Path(__file__).resolve().parents[2]
DURATION_S = 0.02


def is_scenario(path: Path) -> bool:
    data = yaml.safe_load(path.read_text())
    return isinstance(data, dict) and {'duration', 'muscles'} <= set(data)


SCENARIOS = sorted(p for p in (REPO / 'config').glob('*.yaml') if is_scenario(p))


def test_the_shipped_scenarios_are_found():
    assert {p.stem for p in SCENARIOS} >= {'swing_up', 'isometric', 'pendulum',
                                           'external_control', 'knee_extension', 'ankle',
                                           'kick'}
    assert not {'muscles', 'lower_limb'} & {p.stem for p in SCENARIOS}


@pytest.mark.parametrize('mode', ['separate-processes', 'single-process'])
@pytest.mark.parametrize('path', SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_as_a_cosimulation(tmp_path, path, mode):
    out = tmp_path / 'run.mcap'
    run = subprocess.run(
        [sys.executable, '-m', 'fes_sim.cli', 'run', str(path), '--duration', str(DURATION_S),
         '--output', str(out), '-q'] + (['--single-process'] if mode == 'single-process' else []),
        cwd=REPO, capture_output=True, text=True, timeout=180, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    assert 'Traceback' not in run.stderr and 'error' not in run.stderr, run.stderr
    reference = engine.run(scenario.load(path), duration_s=DURATION_S)
    with Recording.open(out) as rec:
        assert rec.complete
        assert read_count_check(rec)['status'] == 'ok'
        joints = rec.joint_states()
        muscles = rec.muscle_states()
    assert np.array_equal(joints.position, reference.position)
    assert_muscles_equal(muscles, reference)


def assert_muscles_equal(muscles, reference) -> None:
    """Check every muscle signal, fatigue and own state against the engine's, bit for bit.

    One muscle node: the recording's columns are the engine's.
    """
    assert muscles.names == reference.muscle_names
    for signal in MUSCLE_SIGNALS:
        assert np.array_equal(muscles.signal(signal), reference.muscle[signal]), signal
    assert muscles.state_names == tuple(f'{m}/{s}' for m, s, _ in reference.model_state_labels)
    assert muscles.state_units == tuple(u for _, _, u in reference.model_state_labels)
    assert np.array_equal(muscles.state_values, reference.model_states)


# Three of Bickel's trains: the fatigue states move from train to train.
FATIGUE_DURATION_S = 2.5


def test_the_fatigue_scenario_cosimulated_equals_the_engine(tmp_path):
    path = REPO / 'config' / 'fatigue.yaml'
    out = tmp_path / 'run.mcap'
    run = subprocess.run(
        [sys.executable, '-m', 'fes_sim.cli', 'run', str(path), '--duration',
         str(FATIGUE_DURATION_S), '--output', str(out), '-q'],
        cwd=REPO, capture_output=True, text=True, timeout=180, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    reference = engine.run(scenario.load(path), duration_s=FATIGUE_DURATION_S)
    with Recording.open(out) as rec:
        assert rec.complete
        muscles = rec.muscle_states()
    assert_muscles_equal(muscles, reference)
    # Fatigue moves (Ding's first rises above 1 as tau1 grows, then falls with A).
    fatigue = muscles.fatigue[:, 0]
    assert fatigue[0] == 1.0 and np.ptp(fatigue) > 1e-3


def test_an_unexpected_exception_in_a_node_ends_a_single_process_run_in_one_line(
        tmp_path, capfd, monkeypatch):
    from fes_sim.ros.nodes.body import BodyNode

    def broken(self, data):
        raise ZeroDivisionError('float division by zero')
    monkeypatch.setattr(BodyNode, '_on_muscle_states', broken)
    code = cli.main(['run', str(REPO / 'config' / 'swing_up.yaml'), '--single-process',
                     '--duration', str(DURATION_S), '-q', '--output', str(tmp_path / 'r.mcap')])
    err = capfd.readouterr().err
    assert code == 1, err
    assert 'Traceback' not in err, err
    lines = [line for line in err.splitlines() if line.startswith('fes-sim run:')]
    assert len(lines) == 1, err
    assert lines[0].startswith("fes-sim run: error: node 'body': unexpected ZeroDivisionError: "
                               'float division by zero ('), err
    assert lines[0].endswith('test_scenarios.py:' + str(broken.__code__.co_firstlineno + 1)
                             + ' in broken)'), err


def test_the_progress_line_shows_the_start_once(tmp_path):
    # An empty numba cache: the nodes compile their kernels (some 15 s) while the
    # coordinator waits for them, as in a first run.
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path / 'numba')}
    run = subprocess.run(
        [sys.executable, '-m', 'fes_sim.cli', 'run', str(REPO / 'config' / 'swing_up.yaml'),
         '--duration', '0.2'],
        cwd=REPO, capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stderr
    assert 'compiling the muscle and body kernels' in run.stderr, run.stderr
    assert run.stderr.count('t = 0.000 / 0.200 s, starting') == 1, run.stderr
    assert 't = 0.200 / 0.200 s, ' in run.stderr, run.stderr


def test_the_kick_cosimulated_over_two_muscle_nodes_equals_the_engine_and_plots(tmp_path):
    """The free multi-joint lower-limb scenario co-simulated equals the engine, and plots.

    Joints, torques and muscle forces of the co-simulation (a process per
    node) equal the engine's bit for bit.
    """
    path = REPO / 'config' / 'kick.yaml'
    out = tmp_path / 'kick.mcap'
    duration = 0.3
    run = subprocess.run(
        [sys.executable, '-m', 'fes_sim.cli', 'run', str(path), '--duration', str(duration),
         '--muscle-nodes', '2', '--output', str(out), '-q'],
        cwd=REPO, capture_output=True, text=True, timeout=180, env=dict(os.environ))
    assert run.returncode == 0, run.stderr
    reference = engine.run(scenario.load(path), duration_s=duration)
    with Recording.open(out) as rec:
        joints = rec.joint_states()
        muscles = rec.muscle_states()
    assert np.ptp(reference.joint('right_knee')) > 0.3     # the leg moves (28 deg)
    assert np.array_equal(joints.position, reference.position)
    assert np.array_equal(joints.effort, reference.effort)
    # Each muscle node publishes its own muscles: gather them per step.
    got = np.full_like(reference.muscle['force'], np.nan)
    rows = np.rint(muscles.t / 1e-3).astype(int)
    for column, name in enumerate(muscles.names):
        present = ~np.isnan(muscles.force[:, column])
        got[rows[present], reference.muscle_names.index(name)] = muscles.force[present, column]
    assert np.array_equal(got, reference.muscle['force'])
    assert cli.main(['plot', str(out), '-o', str(tmp_path / 'kick.png')]) == 0
    assert (tmp_path / 'kick.png').stat().st_size > 10000
