"""The ROS 2 co-simulation against the in-process engine, its services and external controllers.

Each test runs `fes-sim run` (or the nodes by hand) as a user would, records
the run, and reads the recording back with fes_sim.recording. The in-process
engine (fes_sim.sim.engine.run) is the reference: the nodes call its step
functions in its order, so co-simulated signals must equal it to 1e-12
relative (in practice they are bit-identical).
"""
from pathlib import Path
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from fes_sim.recording import Recording
from fes_sim.scenario import from_mapping, load
from fes_sim.sim import engine
from fes_sim.wire.fields import MUSCLE_SIGNALS
from process_helpers import (EXTERNAL, fes_sim, in_process, REPO, start,  # noqa: I100
                             SWING_UP, SWING_UP_S)
from ros_helpers import last_guard_counts, private_node, wait_for

LIB = Path(sys.prefix) / 'lib' / 'fes_sim'
RUN_TIMEOUT_S = 120
DURATION_S = 0.25
RTOL = 1e-12

pytestmark = pytest.mark.slow


def relative_error(got: np.ndarray, want: np.ndarray) -> float:
    scale = max(float(np.max(np.abs(want))), 1e-300)
    return float(np.max(np.abs(got - want))) / scale


def assert_equals_engine(path: Path, scenario_path: Path = SWING_UP,
                         duration_s: float = DURATION_S, swing_up: bool = True) -> None:
    """Check every joint and muscle signal of the recording against the engine's run.

    The fatigue and the muscles' own states included; with ``swing_up``, the
    run moved as the swing-up does.
    """
    scenario = load(scenario_path)
    reference = engine.run(scenario, duration_s=duration_s)
    with Recording.open(path) as rec:
        assert rec.complete
        joints = rec.joint_states()
        muscles = rec.muscle_states()
    n = reference.t.shape[0]
    assert len(joints) == n, f'{len(joints)} joint states, engine has {n} samples'
    np.testing.assert_allclose(joints.t, reference.t, rtol=0, atol=1e-9)
    ride = scenario.cycling is not None
    # A ride's joint state has the crank after the 36 joints (docs/cycling.md).
    assert joints.names == reference.joint_names + (('crank',) if ride else ())
    for name in ('position', 'velocity', 'effort'):
        error = relative_error(getattr(joints, name)[:, :len(reference.joint_names)],
                               getattr(reference, name))
        assert error <= RTOL, f'joint_states {name}: relative error {error:g}'
    if ride:
        crank = joints.index('crank')
        for got, want in ((joints.position[:, crank], reference.crank_angle),
                          (joints.velocity[:, crank] * (60.0 / (2.0 * np.pi)),
                           reference.cadence_rpm),
                          (joints.effort[:, crank], reference.crank_torque_muscles)):
            assert np.array_equal(got, want)
    # Several muscle nodes each publish their own muscles: gather them per step.
    assert len(muscles) % n == 0
    got = {s: np.full((n, len(reference.muscle_names)), np.nan) for s in MUSCLE_SIGNALS}
    rows = np.rint(muscles.t / scenario.step_s).astype(int)
    for column, name in enumerate(muscles.names):
        present = ~np.isnan(muscles.force[:, column])
        target = reference.muscle_names.index(name)
        for s in MUSCLE_SIGNALS:
            got[s][rows[present], target] = muscles.signal(s)[present, column]
    for s in MUSCLE_SIGNALS:
        assert not np.isnan(got[s]).any(), f'muscle signal {s}: a step is missing'
        error = relative_error(got[s], reference.muscle[s])
        assert error <= RTOL, f'muscle_states {s}: relative error {error:g}'
    # The muscles' own states, by name and unit, whichever node sent them.
    assert muscles.fatigue_recorded
    labels = [f'{m}/{state}' for m, state, _ in reference.model_state_labels]
    assert sorted(muscles.state_names) == sorted(labels)
    for j, (muscle, state, unit) in enumerate(reference.model_state_labels):
        values, got_unit = muscles.model_state(muscle, state)
        assert got_unit == unit
        present = ~np.isnan(values)
        series = np.full(n, np.nan)
        series[rows[present]] = values[present]
        assert not np.isnan(series).any(), f'model state {muscle}/{state}: a step is missing'
        error = relative_error(series, reference.model_states[:, j])
        assert error <= RTOL, f'model state {muscle}/{state}: relative error {error:g}'
    if not swing_up:
        return
    # The swing-up really moves: a comparison of two resting states proves little.
    # The right knee flexes; the held left knee stays put, under muscle torque.
    right = joints.position[:, joints.index('right_knee')]
    left = joints.position[:, joints.index('left_knee')]
    assert right.max() > 1e-2              # flexes within the first 0.25 s
    assert np.all(left == left[0])
    assert np.max(np.abs(joints.effort[:, joints.index('left_knee')])) > 0.1


@pytest.mark.parametrize('mode', ['separate-processes', 'single-process', 'two-muscle-nodes'])
def test_cosimulation_equals_the_in_process_engine(tmp_path, request, mode):
    if mode == 'two-muscle-nodes':
        out = tmp_path / 'run.mcap'
        run = fes_sim('run', SWING_UP, '--duration', DURATION_S, '--output', out, '--quiet',
                      '--muscle-nodes', '2', timeout_s=RUN_TIMEOUT_S)
        assert run.returncode == 0, run.stderr
        assert_equals_engine(out)
    else:       # the session's recordings (conftest.py)
        out = request.getfixturevalue({'separate-processes': 'swing_up_processes',
                                       'single-process': 'swing_up_single'}[mode])
        assert_equals_engine(out, duration_s=SWING_UP_S)


# One muscle per model family, fatigue on: stimulated hard enough for the fatigue
# states to move within the run.
MIXED_FAMILIES = {'right_quadriceps': {'type': 'quadriceps', 'model': 'demar', 'fatigue': True},
                  'right_hamstrings': {'type': 'hamstrings', 'model': 'ding2003',
                                       'fatigue': True},
                  'left_quadriceps': {'type': 'quadriceps', 'model': 'ding2007',
                                      'fatigue': True},
                  'left_hamstrings': {'type': 'hamstrings', 'model': 'hmed2018',
                                      'fatigue': True}}


RIDE = REPO / 'config' / 'cycling.yaml'
RIDE_S = 1.0


@pytest.mark.parametrize('mode', ['separate-processes', 'single-process', 'two-muscle-nodes'])
def test_a_ride_cosimulated_equals_the_engine(tmp_path, mode):
    """A ride (config/cycling.yaml) over the nodes: the crank, joints and muscles bit for bit.

    The stimulator closes the crank-angle loop inside the lockstep (it reads the
    crank of each joint state), so the stimulation matches the engine's too.
    """
    out = tmp_path / 'ride.mcap'
    extra = {'single-process': ('--single-process',),
             'two-muscle-nodes': ('--single-process', '--muscle-nodes', '2')}.get(mode, ())
    run = fes_sim('run', RIDE, '--duration', RIDE_S, '--output', out, '--quiet', *extra,
                  timeout_s=RUN_TIMEOUT_S)
    assert run.returncode == 0, run.stderr
    assert_equals_engine(out, RIDE, RIDE_S, swing_up=False)
    reference = engine.run(load(RIDE), duration_s=RIDE_S)
    with Recording.open(out) as rec:
        stimulation = rec.stimulation()
        crank = rec.joint_states().position[:, -1]
    # One Stimulation of every muscle per step (stamped t_k: held over step k, the
    # engine's row k + 1); the windows switch channels on and off.
    assert len(stimulation) == len(reference.t)
    assert set(stimulation.channels) == {tuple(reference.muscle_names)}
    assert np.array_equal(np.array(stimulation.intensity)[:-1],
                          reference.stimulation['intensity'][1:])
    assert np.ptp(reference.stimulation['intensity']) > 0.01
    assert crank[-1] - crank[0] > 4.0      # most of a turn at 50 rpm in 1 s
    assert_ride_topics_equal_the_engine(out, reference)
    if mode == 'single-process':
        assert_ride_recording_reads_and_plots(tmp_path, out)


def assert_ride_topics_equal_the_engine(out: Path, reference) -> None:
    """Check the Cycling topic against the engine's ride signals, and a standard reader."""
    from mcap_ros2.reader import read_ros2_messages
    with Recording.open(out) as rec:
        ride = rec.cycling('/fes/cycling')
    assert ride.names == reference.muscle_names and ride.frame_id == 'body'
    for got, want in ((ride.crank_angle, reference.crank_angle),
                      (ride.cadence, reference.cadence_rpm),
                      (ride.muscle_torque, reference.crank_torque_muscles),
                      (ride.load_torque, reference.crank_torque_load),
                      (ride.power, reference.power_w), (ride.distance, reference.distance_m),
                      (ride.crank_torque, reference.muscle_crank_torque)):
        assert np.array_equal(got, want)
    assert np.allclose(ride.crank_torque.sum(axis=1), ride.muscle_torque, rtol=1e-12,
                       atol=1e-12)
    # mcap-ros2 decodes it from the schema the file holds (the .msg definition).
    first = next(iter(read_ros2_messages(str(out), topics=['/fes/cycling'])))
    assert first.ros_msg.cadence == reference.cadence_rpm[0]
    assert list(first.ros_msg.name) == list(reference.muscle_names)
    # The pedal IMU: every step, the crank's rate about its y axis.
    imu = [m.ros_msg for m in read_ros2_messages(str(out), topics=['/fes/pedal_imu'])]
    assert len(imu) == len(reference.t) and imu[0].header.frame_id == 'right_pedal'
    rate = np.array([m.angular_velocity.y for m in imu])
    assert np.array_equal(rate * (60.0 / (2.0 * np.pi)), reference.cadence_rpm)
    assert all(m.orientation_covariance[0] == 0.0 for m in imu)
    force = np.array([[m.linear_acceleration.x, m.linear_acceleration.z] for m in imu])
    assert np.all(np.abs(np.linalg.norm(force, axis=1) - 9.81) < 5.0)
    # /tf turns the crank with the crank angle; /tf_static carries the pedals on it.
    stamps, angles = [], []
    for m in read_ros2_messages(str(out), topics=['/tf']):
        crank = [t for t in m.ros_msg.transforms if t.child_frame_id == 'crank']
        assert len(crank) == 1 and crank[0].header.frame_id == 'pelvis'
        r = crank[0].transform.rotation
        stamps.append(crank[0].header.stamp.sec + crank[0].header.stamp.nanosec * 1e-9)
        angles.append(2.0 * np.arctan2(r.y, r.w))
    rows = np.rint(np.array(stamps) / 1e-3).astype(int)
    assert len(rows) >= 40
    turned = np.unwrap(angles) - angles[0]
    assert np.allclose(turned, reference.crank_angle[rows] - reference.crank_angle[rows[0]],
                       atol=1e-9)
    static = next(iter(read_ros2_messages(str(out), topics=['/tf_static']))).ros_msg
    pedals = {t.child_frame_id: t.header.frame_id for t in static.transforms}
    assert pedals['right_pedal'] == pedals['left_pedal'] == 'crank'


def assert_ride_recording_reads_and_plots(tmp_path: Path, out: Path) -> None:
    """fes-sim info lists the ride's topics, export writes them, plot draws the ride."""
    info = fes_sim('info', out)
    assert info.returncode == 0, info.stderr
    assert re.search(r'/fes/cycling\s+fes_sim_msgs/msg/Cycling\s+1001 ', info.stdout), \
        info.stdout
    csv = tmp_path / 'ride.csv'
    export = fes_sim('export', out, '-o', csv)
    assert export.returncode == 0, export.stderr
    header = (tmp_path / 'ride.fes.cycling.csv').read_text().splitlines()[0].split(',')
    assert {'t', 'cadence', 'power', 'distance', 'crank_torque.right_vasti'} <= set(header)
    figure = tmp_path / 'ride.png'
    plot = fes_sim('plot', out, '-o', figure)
    assert plot.returncode == 0, plot.stderr
    assert figure.stat().st_size > 10_000


@pytest.mark.parametrize('mode', ['separate-processes', 'two-muscle-nodes'])
def test_a_run_mixing_the_families_with_fatigue_equals_the_engine(tmp_path, mode):
    data = yaml.safe_load(SWING_UP.read_text())
    data['muscles'] = MIXED_FAMILIES
    data['stimulation'] = [{'type': 'train', 'channels': list(MIXED_FAMILIES),
                            'start': 0.0, 'duration': 1.0, 'pulse_width': 3.0e-4,
                            'intensity': 0.08, 'frequency': 33.0}]
    path = tmp_path / 'mixed.yaml'
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / 'run.mcap'
    extra = {'separate-processes': [], 'two-muscle-nodes': ['--muscle-nodes', '2']}[mode]
    run = fes_sim('run', path, '--duration', '0.3', '--output', out, '--quiet', *extra,
                  timeout_s=RUN_TIMEOUT_S)
    assert run.returncode == 0, run.stderr
    assert_equals_engine(out, path, 0.3, swing_up=False)
    # Fatigue moved in every family (a Ding muscle's may first rise above 1, tau1
    # growing before A falls), and each family's own states are there.
    with Recording.open(out) as rec:
        muscles = rec.muscle_states()
        for name, spec in MIXED_FAMILIES.items():
            fatigue = muscles.fatigue[:, muscles.index(name)]
            fatigue = fatigue[~np.isnan(fatigue)]
            assert fatigue[0] == 1.0 and fatigue[-1] != 1.0, spec['model']
            state = 'phi' if spec['model'] == 'demar' else 'c_n'
            values, unit = rec.model_state(name, state)
            assert unit == '1' and np.nanmax(np.abs(values)) > 0.0


def test_nodes_started_by_hand_from_a_parameter_file(tmp_path, capsys):
    """`fes-sim params` + each executable with --params-file: what ros2 run would start.

    Topic names are relative: a namespace moves the whole simulation (but /clock).
    """
    namespace = '/sim1'
    params = tmp_path / 'params.yaml'
    out = tmp_path / 'run.mcap'
    code, err = in_process(capsys, 'params', SWING_UP, '--duration', DURATION_S, '-o', params,
                           '--recording', out)
    assert code == 0, err
    document = yaml.safe_load(params.read_text())
    assert document['/**']['ros__parameters']['scenario'] == str(SWING_UP)
    names = ['stimulator', 'muscles', 'body', 'recorder', 'coordinator']
    children = {}
    try:
        for name in names:
            children[name] = subprocess.Popen(
                [str(LIB / name), '--ros-args', '-r', f'__node:={name}', '--params-file',
                 str(params), '-r', f'__ns:={namespace}'],
                cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        codes = {name: child.wait(timeout=RUN_TIMEOUT_S) for name, child in children.items()}
    finally:
        for child in children.values():
            if child.poll() is None:
                child.kill()
                child.wait()
    output = {name: child.stdout.read() for name, child in children.items()}
    for name, code in codes.items():
        if code != 0:       # the whole output (the assertion's report cuts it)
            print(f'{name} exited {code}:\n{output[name]}')
    assert codes == dict.fromkeys(names, 0), output
    assert_equals_engine(out)
    with Recording.open(out) as rec:
        topics = set(rec.topics)
    assert {f'{namespace}/joint_states', f'{namespace}/fes/muscle_states',
            f'{namespace}/fes/stimulation', '/clock'} <= topics


def test_parameter_file_of_params_command_has_no_recorder_unless_asked(tmp_path, capsys):
    params = tmp_path / 'params.yaml'
    code, err = in_process(capsys, 'params', SWING_UP, '-o', params)
    assert code == 0, err
    document = yaml.safe_load(params.read_text())
    assert '/**/recorder' not in document
    coordinator = document['/**/coordinator']['ros__parameters']
    assert coordinator['participants'] == ['stimulator', 'muscles', 'body']


# ---------------------------------------------------------------- services

@pytest.fixture
def client_node():
    with private_node('cosim_test_client') as (node, executor):
        yield node, executor


def call(node, executor, name: str) -> str:
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, name)
    assert client.wait_for_service(timeout_sec=60.0), f'service {name} did not appear'
    future = client.call_async(Trigger.Request())
    executor.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done(), f'{name}: no answer'
    response = future.result()
    assert response.success, f'{name}: {response.message}'
    node.destroy_client(client)
    return response.message


def spin_for(executor, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)


def test_pause_step_reset_resume_services(tmp_path, client_node):
    """Pause, step, reset and resume services: no step without a permit, reset to t_0.

    The run starts paused, steps three times, resets, steps, resumes. No step
    is taken without a permit, and after the reset the run starts again from
    t_0 and runs to its end.
    """
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    node, executor = client_node
    stamps: list[int] = []
    node.create_subscription(
        JointState, 'joint_states',
        lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    run = start('run', SWING_UP, '--duration', DURATION_S, '--single-process', '--quiet',
                '--set', 'coordinator.start_paused=true')
    try:
        call(node, executor, 'fes/pause')        # waits for the coordinator to be up
        # The body re-sends its t_0 state until its first permit: once one is here,
        # its writer has matched this subscription (however long discovery took).
        assert wait_for(lambda: bool(stamps), 60.0, executor), 'no initial state'
        spin_for(executor, 0.5)
        assert max(stamps) == 0, 'a step was taken while paused'
        for _ in range(3):
            call(node, executor, 'fes/step')
        assert wait_for(lambda: max(stamps) >= 3_000_000, 30.0, executor), \
            f'after 3 steps the body is at {max(stamps)} ns'
        spin_for(executor, 0.5)
        assert max(stamps) == 3_000_000, f'after 3 steps the body is at {max(stamps)} ns'
        assert 'reset to t = 0' in call(node, executor, 'fes/reset')
        assert wait_for(lambda: stamps[-1] == 0, 30.0, executor), \
            'no initial state after the reset'
        call(node, executor, 'fes/step')
        assert wait_for(lambda: stamps[-1] == 1_000_000, 30.0, executor), \
            'no step after the reset'
        call(node, executor, 'fes/resume')
        _, err = run.communicate(timeout=RUN_TIMEOUT_S)
        # Take what arrived meanwhile, up to the last step's state.
        n = int(round(DURATION_S / 1e-3))
        wait_for(lambda: max(stamps) >= n * 1_000_000, 10.0, executor)
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate()
    assert run.returncode == 0, err
    # After the reset the body went through every step of the run once, in order.
    restart = len(stamps) - 1 - stamps[::-1].index(0)
    second = np.array(stamps[restart:])
    assert np.array_equal(np.unique(second), np.arange(n + 1) * 1_000_000)
    assert np.all(np.diff(second) >= 0), 'a step went backwards after the reset'


# ---------------------------------------------------------------- external controllers

def external_scenario(tmp_path: Path, mode: str, duration_s: float) -> Path:
    data = yaml.safe_load(EXTERNAL.read_text())
    data['duration'] = duration_s
    data['external']['mode'] = mode
    data['geometry'] = str(REPO / 'config' / 'muscles.yaml')
    from_mapping(data)                                   # a valid scenario
    path = tmp_path / f'external_{mode}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def knee(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with Recording.open(path) as rec:
        joints = rec.joint_states()
    return joints.t, joints.position[:, joints.index('right_knee')]


def test_lockstep_controller_is_deterministic_and_tracks_its_target(tmp_path, capfd):
    """A lockstep PID controller gives the same closed loop in any process layout.

    The muscles wait for its command at every step, so separate processes and
    one process give the same closed loop, bit for bit.
    """
    scenario = external_scenario(tmp_path, 'lockstep', 1.5)
    outputs = [tmp_path / 'run0.mcap', tmp_path / 'run1.mcap']
    run = fes_sim('run', scenario, '--controller', '--output', outputs[0], '--quiet',
                  timeout_s=RUN_TIMEOUT_S)
    assert run.returncode == 0, run.stderr
    code, err = in_process(capfd, 'run', scenario, '--controller', '--output', outputs[1],
                           '--quiet', '--single-process')
    assert code == 0, err
    payloads = []
    for out in outputs:
        with Recording.open(out) as rec:
            payloads.append([m.payload for m in rec.iter_raw_messages(['/joint_states'])])
            stimulation = rec.stimulation()
        assert len(stimulation) == 1501       # one command per step, t_0 .. t_end
        assert all(set(c) == {'right_hamstrings', 'right_quadriceps'}
                   for c in stimulation.channels)
    assert len(payloads[0]) == 1501
    assert payloads[0] == payloads[1]
    t, angle = knee(outputs[0])
    # The PID (fes_sim.stimulation.pid defaults) drives the knee from straight towards 0.3 rad.
    assert abs(angle[0]) < 1e-9
    assert np.max(angle) > 0.15
    assert abs(angle[-1] - 0.3) < 0.1


@pytest.mark.realtime
def test_free_running_controller_and_stale_command_timeout(tmp_path):
    """A free-running controller's commands are held until the stale-command timeout.

    The controller runs at wall-clock pace: its commands are held, and once it
    falls silent every channel is switched off after the scenario's 0.2 s
    timeout.
    """
    scenario = external_scenario(tmp_path, 'free_running', 1.6)
    out = tmp_path / 'run.mcap'
    run = fes_sim('run', scenario, '--controller', '--realtime-factor', '1',
                  '--set', 'controller.stop_after=0.8', '--output', out, '--quiet',
                  timeout_s=RUN_TIMEOUT_S)
    assert run.returncode == 0, run.stderr
    with Recording.open(out) as rec:
        stimulation = rec.stimulation()
        muscles = rec.muscle_states()
        guard = last_guard_counts(rec)
    sent = stimulation.t
    assert len(sent) > 10, 'the controller sent (almost) nothing'
    assert sent.max() < 0.8 + 1e-9
    alpha = muscles.alpha
    assert np.max(alpha[muscles.t < 0.8]) > 0.0, 'the commands never recruited a muscle'
    # Once the latest command is older than the timeout (0.2 s), the channels are off:
    # no more pulses, so after one contraction time (< 10 ms) every command u is the
    # relaxation command (< 0) and the contractile forces decay. The muscles apply a
    # free-running command at their step when it arrives, which a paced run that lags
    # the wall clock (and catches up in bursts) may put well after its stamp: the
    # muscles' diagnostics say when they switched the channels off.
    off = re.fullmatch(r'.* at t = ([0-9.]+) s', guard['last_stale'])
    assert off is not None, guard
    t_off = float(off.group(1))
    assert sent.max() + 0.2 - 1e-9 <= t_off <= sent.max() + 0.2 + 0.5
    stale = muscles.t > t_off + 0.02
    assert stale.sum() > 100
    assert np.all(muscles.u[stale] < 0.0)
    f_c = muscles.f_c[stale]
    assert np.all(np.diff(f_c, axis=0) <= 1e-12)
    live = muscles.u[(muscles.t > 0.1) & (muscles.t < 0.7)]
    assert np.any(live > 0.0), 'no contraction while the controller was sending'
