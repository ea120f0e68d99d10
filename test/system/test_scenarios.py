"""Every shipped scenario runs as a co-simulation, and its nodes take its parameter file.

A scenario file is a ``config/*.yaml`` with the top-level keys of a scenario
(``duration`` and ``muscles``); the others there (the muscle geometry
``muscles.yaml``) are not run. Each runs a few steps only, every node in
this process (``--single-process``): what is checked is that every node
starts, steps and ends cleanly, and that the recording equals the in-process
engine. What a process per node adds for a scenario is its parameter file
(fes_sim.ros.run_plan.write_parameter_file, read by rcl): every node of
every scenario is built from it, as its process would be, and must hold the
run plan's parameters. Runs with a process per node: the kick over two
muscle nodes below, and test_cosim.py, test_determinism.py, test_faults.py.
"""
import csv
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from fes_sim import cli, scenario
from fes_sim.recording import Recording
from fes_sim.recording.provenance import read_count_check
from fes_sim.sim import engine
from fes_sim.wire.fields import MUSCLE_SIGNALS
from process_helpers import fes_sim, in_process, REPO, SWING_UP  # noqa: I100

DURATION_S = 0.02


def is_scenario(path: Path) -> bool:
    """Whether ``path`` is a scenario the co-simulation runs against the engine.

    Rides included; a scenario whose EMG comes from a topic needs its amplifier,
    and the engine has no topic (test_emg_topic.py runs it).
    """
    data = yaml.safe_load(path.read_text())
    return isinstance(data, dict) and {'duration', 'muscles'} <= set(data) and not any(
        'topic' in (entry or {}).get('voluntary', {}) for entry in data['muscles'].values())


SCENARIOS = sorted(p for p in (REPO / 'config').glob('*.yaml') if is_scenario(p))


def test_the_shipped_scenarios_are_found():
    assert {p.stem for p in SCENARIOS} >= {'swing_up', 'isometric', 'pendulum',
                                           'external_control', 'knee_extension', 'ankle',
                                           'kick', 'cycling', 'cycling_isokinetic'}
    assert not {'muscles', 'lower_limb'} & {p.stem for p in SCENARIOS}


@pytest.mark.parametrize('path', SCENARIOS, ids=lambda p: p.stem)
def test_every_shipped_scenario_runs_as_a_cosimulation(tmp_path, capfd, path):
    out = tmp_path / 'run.mcap'
    code, err = in_process(capfd, 'run', path, '--duration', DURATION_S, '--output', out, '-q',
                           '--single-process')
    assert code == 0, err
    assert 'error' not in err, err
    reference = engine.run(scenario.load(path), duration_s=DURATION_S)
    contact_topics = [f'/fes/contact/{side}_foot' for side in ('right', 'left')]
    with Recording.open(out) as rec:
        assert rec.complete
        assert read_count_check(rec)['status'] == 'ok'
        joints = rec.joint_states()
        muscles = rec.muscle_states()
        wrenches = ({side: rec.wrenches(topic) for side, topic in zip(('right', 'left'),
                                                                      contact_topics)}
                    if reference.contact_foot else {})
        topics = set(rec.topics)
    if reference.scenario.cycling is not None:
        # A ride: the 36 joints, then the crank (angle rad, speed rad/s, muscle torque N m).
        assert joints.names == reference.joint_names + ('crank',)
        assert np.array_equal(joints.position[:, -1], reference.crank_angle)
        assert np.array_equal(joints.velocity[:, -1] * (60.0 / (2.0 * np.pi)),
                              reference.cadence_rpm)
        assert np.array_equal(joints.effort[:, -1], reference.crank_torque_muscles)
        assert np.array_equal(joints.effort[:, :-1], reference.effort)
    assert np.array_equal(joints.position[:, :len(reference.joint_names)], reference.position)
    assert_muscles_equal(muscles, reference)
    # A body on a floor: each foot's wrench, in the foot's frame, equals the engine's.
    assert bool(set(contact_topics) & topics) == bool(reference.contact_foot)
    for side, wrench in wrenches.items():
        assert wrench.frame_id == f'{side}_foot'
        assert np.array_equal(np.hstack([wrench.force, wrench.torque]),
                              reference.contact_foot[side])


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


@pytest.mark.parametrize('path', SCENARIOS, ids=lambda p: p.stem)
def test_every_node_of_every_shipped_scenario_takes_its_parameter_file(tmp_path, path):
    """Each node built from the run's parameter file, as ``fes-sim run`` starts its process.

    The same arguments (``--ros-args --params-file``), parsed by rcl, give the
    node every parameter of the run plan; external_control.yaml's with the
    built-in controller (the PID on its four channels) too.
    """
    import rclpy
    from fes_sim.ros.launcher import build_specs
    from fes_sim.ros.single_process import node_class
    from fes_sim.ros.run_plan import write_parameter_file
    sc = scenario.load(path)
    specs = build_specs(sc, output=str(tmp_path / 'run.mcap'), duration_s=DURATION_S,
                        controller=path.stem == 'external_control')
    params = write_parameter_file(tmp_path / 'params.yaml', str(path), specs)
    assert {s.name for s in specs} >= {'coordinator', 'muscles', 'body', 'recorder'}
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        for spec in specs:
            node = node_class(spec)(spec.name, context=context,
                                    cli_args=['--ros-args', '--params-file', str(params)])
            try:
                assert node.get_parameter('scenario').value == str(path)
                for name, value in spec.parameters.items():
                    got = node.get_parameter(name).value
                    if isinstance(value, list):
                        got = list(got)
                    assert got == value, (spec.name, name)
            finally:
                node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


# Three of Bickel's trains: the fatigue states move from train to train.
FATIGUE_DURATION_S = 2.5


def test_the_fatigue_scenario_cosimulated_equals_the_engine(tmp_path, capfd):
    path = REPO / 'config' / 'fatigue.yaml'
    out = tmp_path / 'run.mcap'
    code, err = in_process(capfd, 'run', path, '--duration', FATIGUE_DURATION_S, '--output', out,
                           '-q', '--single-process')
    assert code == 0, err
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
    code = cli.main(['run', str(SWING_UP), '--single-process', '--duration', str(DURATION_S),
                     '-q', '--output', str(tmp_path / 'r.mcap')])
    err = capfd.readouterr().err
    assert code == 1, err
    assert 'Traceback' not in err, err
    lines = [line for line in err.splitlines() if line.startswith('fes-sim run:')]
    assert len(lines) == 1, err
    assert lines[0].startswith("fes-sim run: error: node 'body': unexpected ZeroDivisionError: "
                               'float division by zero ('), err
    assert lines[0].endswith('test_scenarios.py:' + str(broken.__code__.co_firstlineno + 1)
                             + ' in broken)'), err


@pytest.mark.slow
def test_the_progress_line_shows_the_start_once(tmp_path):
    # An empty numba cache: the nodes compile their kernels (some 15 s) while the
    # coordinator waits for them, as in a first run.
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path / 'numba')}
    run = fes_sim('run', SWING_UP, '--duration', '0.2', env=env)
    assert run.returncode == 0, run.stderr
    assert 'compiling the muscle and body kernels' in run.stderr, run.stderr
    assert run.stderr.count('t = 0.000 / 0.200 s, starting') == 1, run.stderr
    assert 't = 0.200 / 0.200 s, ' in run.stderr, run.stderr


@pytest.mark.slow
def test_the_kick_cosimulated_over_two_muscle_nodes_equals_the_engine_and_plots(tmp_path):
    """The free multi-joint lower-limb scenario co-simulated equals the engine, and plots.

    Joints, torques and muscle forces of the co-simulation (a process per
    node) equal the engine's bit for bit.
    """
    path = REPO / 'config' / 'kick.yaml'
    out = tmp_path / 'kick.mcap'
    duration = 0.3
    run = fes_sim('run', path, '--duration', duration, '--muscle-nodes', '2', '--output', out,
                  '-q')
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


def test_a_run_on_the_floor_exports_and_plots_each_foot_wrench(tmp_path, capfd):
    path = REPO / 'config' / 'standing.yaml'
    out = tmp_path / 'run.mcap'
    code, err = in_process(capfd, 'run', path, '--duration', DURATION_S, '--output', out, '-q',
                           '--single-process')
    assert code == 0, err
    code, err = in_process(capfd, 'export', out, '-o', tmp_path / 'run.csv')
    assert code == 0, err
    with open(tmp_path / 'run.fes.contact.right_foot.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ['t', 'log_time_ns', 'publish_time_ns', 'force.x', 'force.y',
                             'force.z', 'torque.x', 'torque.y', 'torque.z']
    assert len(rows) == int(round(DURATION_S / 1e-3)) + 1
    from fes_sim.cli.plot import plot_recording
    with Recording.open(out) as rec:
        titles = plot_recording(rec, tmp_path / 'fig.png')
    assert 'floor force on each sole (foot frame z, normal to the sole)' in titles


@pytest.mark.slow
def test_standing_cosimulated_across_processes_equals_the_engine(tmp_path):
    """Standing on the floor, a process per node: joints, torques and feet as the engine's."""
    path = REPO / 'config' / 'standing.yaml'
    out = tmp_path / 'standing.mcap'
    duration = 0.3
    run = fes_sim('run', path, '--duration', duration, '--output', out, '-q')
    assert run.returncode == 0, run.stderr
    reference = engine.run(scenario.load(path), duration_s=duration)
    with Recording.open(out) as rec:
        assert rec.complete and read_count_check(rec)['status'] == 'ok'
        joints = rec.joint_states()
        wrenches = {side: rec.wrenches(f'/fes/contact/{side}_foot') for side in ('right', 'left')}
    assert np.array_equal(joints.position, reference.position)
    assert np.array_equal(joints.effort, reference.effort)
    for side, wrench in wrenches.items():
        assert np.array_equal(np.hstack([wrench.force, wrench.torque]),
                              reference.contact_foot[side])
