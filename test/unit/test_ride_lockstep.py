"""A ride's lockstep cores, exchanging arrays as the nodes do, equal the engine bit for bit.

The stimulator, muscle and body cores of a ride (fes_sim.sim.lockstep.ride)
stepped here in the order of the messages between them (no ROS): the joint
state of t_k to the stimulator and the muscles, the stimulation of t_k to the
muscles, the muscle forces of t_k to the body.
"""
from pathlib import Path

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.sim import engine
from fes_sim.sim.lockstep.cores import MuscleCore
from fes_sim.sim.lockstep.ride import (CRANK_COLUMN, RIDE_JOINT_NAMES, RideBodyCore,
                                       RideStimulatorCore)
from fes_sim.wire.fields import MUSCLE_SIGNALS

REPO = Path(__file__).resolve().parents[2]
STEPS = 300


def run_cores(sc, n: int, muscle_groups=None):
    """Step the cores n steps; return per step the joint states, forces and ride signals."""
    stim = RideStimulatorCore(sc)
    body = RideBodyCore(sc)
    groups = muscle_groups or [list(sc.muscle_names)]
    muscles = [MuscleCore(sc, names=g, lockstep_sources=['stimulator']) for g in groups]
    joints, forces, signals, crank = [], [], [], []

    def record():
        joints.append(body.joint_state.copy())
        force = np.empty(len(sc.muscle_names))
        for core in muscles:
            force[core.rows] = core.signals[MUSCLE_SIGNALS.index('force')]
        forces.append(force)
        signals.append(body.ride_signals())
        crank.append(body.muscle_crank.copy())

    def deliver(k):
        js = body.joint_state.copy()
        assert stim.put_crank(k, js[0, CRANK_COLUMN], js[1, CRANK_COLUMN]) == (k == 0)
        if k > 0:
            stim.advance()
        out = stim.output
        for core in muscles:
            core.put_joint_state(k, js[:2, :CRANK_COLUMN])
            core.put_stimulation('stimulator', k, out.channels, out.pulse_width,
                                 out.intensity, out.frequency)
            body.put_muscle_states(core.names[0] + '_node', k, core.names,
                                   core.signals[MUSCLE_SIGNALS.index('force')].copy())

    deliver(0)
    record()
    for k in range(n):
        assert body.ready() and all(core.ready() for core in muscles)
        body.advance()
        for core in muscles:
            core.advance()
        deliver(k + 1)
        record()
    return np.array(joints), np.array(forces), signals, np.array(crank)


@pytest.mark.parametrize('name', ['cycling', 'cycling_isokinetic'])
def test_the_ride_cores_equal_the_engine(name):
    sc = scenario.load(REPO / 'config' / f'{name}.yaml')
    reference = engine.run(sc, duration_s=STEPS * sc.step_s)
    joints, forces, signals, crank = run_cores(sc, STEPS)
    assert np.array_equal(joints[:, 0, :CRANK_COLUMN], reference.position)
    assert np.array_equal(joints[:, 1, :CRANK_COLUMN], reference.velocity)
    assert np.array_equal(joints[:, 2, :CRANK_COLUMN], reference.effort)
    assert np.array_equal(joints[:, 0, CRANK_COLUMN], reference.crank_angle)
    assert np.array_equal(joints[:, 2, CRANK_COLUMN], reference.crank_torque_muscles)
    assert np.array_equal(forces, reference.muscle['force'])
    assert np.array_equal(crank, reference.muscle_crank_torque)
    for key, want in (('cadence', reference.cadence_rpm), ('power', reference.power_w),
                      ('load_torque', reference.crank_torque_load),
                      ('muscle_torque', reference.crank_torque_muscles),
                      ('distance', reference.distance_m)):
        assert np.array_equal([s[key] for s in signals], want), key
    # The crank turns and the muscles pull: what is compared moves.
    assert np.ptp(reference.crank_angle) > 0.5
    assert np.max(reference.muscle['force']) > 10.0


def test_the_ride_cores_over_two_muscle_nodes_equal_the_engine():
    sc = scenario.load(REPO / 'config' / 'cycling.yaml')
    names = list(sc.muscle_names)
    reference = engine.run(sc, duration_s=100 * sc.step_s)
    joints, forces, _, _ = run_cores(sc, 100, [names[::2], names[1::2]])
    assert np.array_equal(joints[:, 0, :CRANK_COLUMN], reference.position)
    assert np.array_equal(forces, reference.muscle['force'])


def test_the_ride_joint_state_names_the_crank_last():
    assert RIDE_JOINT_NAMES[CRANK_COLUMN] == 'crank'
    assert len(RIDE_JOINT_NAMES) == 37


def test_the_ride_stimulator_waits_for_the_crank():
    sc = scenario.load(REPO / 'config' / 'cycling.yaml')
    stim = RideStimulatorCore(sc)
    assert not stim.ready_to_start()
    assert stim.missing_inputs() == ['joint state (crank) stamped t = 0 s']
    assert stim.put_crank(0, 0.0, 5.0)
    assert stim.ready_to_start() and not stim.ready()
    assert not stim.put_crank(0, 0.0, 5.0)     # a repeat of t_0 changes nothing
    assert stim.output.channels == tuple(sc.muscle_names)


def rotate_y(quaternion, vector):
    """Rotate ``vector`` by a rotation about y given as a quaternion (x, y, z, w)."""
    _, qy, _, qw = quaternion
    angle = 2.0 * np.arctan2(qy, qw)
    c, s = np.cos(angle), np.sin(angle)
    x, y, z = vector
    return np.array([c * x + s * z, y, -s * x + c * z])


def test_the_crank_frames_put_each_pedal_on_the_legs_pedal_point():
    """The chain pelvis -> crank -> pedal (tf) lands where the legs' kinematics put the pedal."""
    from fes_sim.body.cycling.crank import pedal_of
    from fes_sim.sim.cycling import Ride
    from fes_sim.sim.lockstep.ride import RideFrames
    ride = Ride(scenario.load(REPO / 'config' / 'cycling.yaml'))
    frames = RideFrames(ride)
    centre = np.array(frames.crank_translation)
    (right, right_at), (left, left_at) = frames.pedals
    assert (right, left) == ('right_pedal', 'left_pedal')
    assert right_at[1] < 0.0 < left_at[1]          # REP 103: y to the left
    for theta in np.linspace(0.0, 2.0 * np.pi, 13):
        q = frames.crank_rotation(theta)
        for side, at in ((0, right_at), (1, left_at)):
            want = pedal_of(theta + side * np.pi, ride.rider.crank)
            got = centre + rotate_y(q, at)
            assert np.allclose(got[[0, 2]], want[:2], atol=1e-12)


def test_the_pedal_imu_reads_rate_gravity_and_the_arms_acceleration():
    from fes_sim.body.cycling.crank import C_GX, C_GZ, pedal_of
    from fes_sim.sim.cycling import Ride
    from fes_sim.sim.lockstep.ride import RideFrames
    ride = Ride(scenario.load(REPO / 'config' / 'cycling.yaml'))
    frames = RideFrames(ride)
    crank = ride.rider.crank
    gravity = np.array([crank[C_GX], 0.0, crank[C_GZ]])
    assert np.isclose(np.linalg.norm(gravity), 9.81, rtol=1e-3)
    theta, omega, alpha, h = 1.1, 5.0, -3.0, 1e-4
    out = frames.pedal_imu(theta, omega, alpha)
    rate, force = np.array(out[4:7]), np.array(out[7:])
    q = frames.crank_rotation(theta)      # the pedal frame in the pelvis frame (tf)
    assert np.allclose(rate, [0.0, omega, 0.0])
    # The pedal point's acceleration by finite differences of theta(t), in the pelvis frame.

    def point(t):
        th = theta + omega * t + 0.5 * alpha * t * t
        x, z = pedal_of(th, crank)[:2]
        return np.array([x, 0.0, z])
    accel = (point(h) - 2.0 * point(0.0) + point(-h)) / (h * h)
    want = rotate_y((-q[0], -q[1], -q[2], q[3]), accel - gravity)   # into the pedal frame
    assert np.allclose(force, want, atol=1e-5)
    # At rest it reads gravity's reaction, 1 g straight up in the upright frame its
    # orientation is given in, whatever the crank angle.
    for angle in (0.0, 1.1, 4.0):
        rest = frames.pedal_imu(angle, 0.0, 0.0)
        up = rotate_y(rest[:4], rest[7:])
        assert np.allclose(up, [0.0, 0.0, np.linalg.norm(gravity)], atol=1e-9)


def test_a_ride_with_timed_blocks_beside_the_windows_equals_the_engine():
    """Timed trains on two channels, windows on the others: the stimulator holds both."""
    import yaml
    from fes_sim.scenario import from_mapping
    data = yaml.safe_load((REPO / 'config' / 'cycling.yaml').read_text())
    data['stimulation'] = [
        {'type': 'crank_angle', 'pattern': 'none', 'pulse_width': 5.0e-4, 'intensity': 0.0437,
         'frequency': 30.0, 'windows': {'right_vasti': [40, 140], 'left_vasti': [220, 320]}},
        {'type': 'train', 'channels': ['right_hamstrings', 'left_gluteus_maximus'],
         'start': 0.05, 'duration': 0.1, 'pulse_width': 3.0e-4, 'intensity': 0.03,
         'frequency': 40.0}]
    sc = from_mapping(data, base_dir=REPO / 'config')
    reference = engine.run(sc, duration_s=STEPS * sc.step_s)
    joints, forces, _, _ = run_cores(sc, STEPS)
    assert np.array_equal(joints[:, 0, :CRANK_COLUMN], reference.position)
    assert np.array_equal(forces, reference.muscle['force'])
    trained = reference.stimulation['intensity'][:, sc.muscle_names.index('right_hamstrings')]
    assert np.ptp(trained) > 0.02          # the train came and went
