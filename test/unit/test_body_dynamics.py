"""Body dynamics: pendulum period, passive decay, energy, held joints, both step paths."""

from dataclasses import replace
import math

import numpy as np
import pinocchio as pin
import pytest

from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.dynamics import (Body, BodyConfig, ENERGY_DRIFT_BOUND_10S, Integrator,
                                   knee_pendulum, Posture, posture_angles)
from fes_sim.body.passive import PassiveConfig
from fes_sim.body.urdf import JOINT_NAMES


def seated_pendulum(knee0=0.0, passive=None, **kwargs):
    """Seated (thigh horizontal), right knee free from knee0 rad, everything else held."""
    return Body(BodyConfig(posture=Posture.SEATED, joint_angles_rad={'right_knee': knee0},
                           free_joints=('right_knee',),
                           passive=passive if passive is not None else PassiveConfig.off(),
                           **kwargs))


def simulate(body, duration_s, tau=None, q=None, v=None):
    q0, v0 = body.initial_state()
    q = q0 if q is None else q
    v = v0 if v is None else v
    tau = np.zeros(body.n_free) if tau is None else tau
    n = int(round(duration_s / body.config.dt_s))
    qs, vs = np.empty((n + 1, body.nq)), np.empty((n + 1, body.nv))
    qs[0], vs[0] = q, v
    for i in range(n):
        q, v = body.step(q, v, tau)
        qs[i + 1], vs[i + 1] = q, v
    return qs, vs


def velocity_zero_crossings(v, dt):
    """Return the times (s) where v changes sign, linearly interpolated."""
    idx = np.nonzero(np.sign(v[1:]) != np.sign(v[:-1]))[0]
    idx = idx[v[idx] != 0.0]
    return (idx + v[idx] / (v[idx] - v[idx + 1])) * dt


def test_pendulum_matches_anthropometry_and_pinocchio():
    body = seated_pendulum()
    from_model = body.pendulum_parameters('right_knee')
    from_table = knee_pendulum(body.anthropometry, 'right')
    assert from_model.inertia_kg_m2 == pytest.approx(from_table.inertia_kg_m2, rel=1e-12)
    assert from_model.gravity_moment_n_m == pytest.approx(from_table.gravity_moment_n_m,
                                                          rel=1e-12)
    assert from_model.equilibrium_rad == pytest.approx(from_table.equilibrium_rad, abs=1e-12)
    # de Leva 1996 segment data: 1.18 s for shank + foot of a 1.741 m subject.
    assert from_table.small_amplitude_period_s() == pytest.approx(1.18, abs=0.01)


def test_large_amplitude_period_is_the_elliptic_period():
    body = seated_pendulum(knee0=0.0)   # shank released from horizontal
    pend = knee_pendulum(body.anthropometry, 'right')
    _, vs = simulate(body, 6.0)
    crossings = velocity_zero_crossings(vs[1:, 0], body.config.dt_s) + body.config.dt_s
    periods = crossings[2:] - crossings[:-2]   # every second crossing is a full period
    assert len(periods) >= 6
    expected = pend.period_s(amplitude_rad=pend.equilibrium_rad)   # released from q = 0
    assert abs(np.mean(periods) - expected) / expected < 0.03
    assert np.max(np.abs(periods - expected)) / expected < 1e-3   # what RK4 really achieves


def test_small_amplitude_period():
    pend = knee_pendulum(Anthropometry.from_subject(), 'right')
    body = seated_pendulum(knee0=pend.equilibrium_rad - 0.02)
    _, vs = simulate(body, 5.0)
    crossings = velocity_zero_crossings(vs[1:, 0], body.config.dt_s)
    periods = crossings[2:] - crossings[:-2]
    t0 = pend.small_amplitude_period_s()
    assert np.mean(periods) == pytest.approx(t0, rel=1e-3)


def test_passive_moments_bring_the_shank_to_rest_hanging():
    body = seated_pendulum(knee0=0.0, passive=PassiveConfig())
    qs, vs = simulate(body, 40.0)
    pend = knee_pendulum(body.anthropometry, 'right')
    assert abs(vs[-1, 0]) < 1e-3
    # Near the vertical: knee about pi/2 in the seated posture; exactly the COM-below-
    # knee equilibrium up to the tiny Andersen moment there.
    assert abs(qs[-1, 0] - math.pi / 2) < 0.1
    assert qs[-1, 0] == pytest.approx(pend.equilibrium_rad, abs=2e-3)
    # The first flexion peaks decay (published trace, docs/validation.md: 0.94, 0.60, 0.38 rad).
    crossings = np.nonzero((vs[1:-1, 0] > 0) & (vs[2:, 0] <= 0))[0] + 1
    peaks = qs[crossings, 0] - pend.equilibrium_rad
    assert np.all(np.diff(peaks[:4]) < 0)
    # The default damping was calibrated to that trace's ratio of about 0.65 per
    # period (passive.DEFAULT_DAMPING_N_M_S_PER_RAD); the first swing is steeper
    # here because it reaches the Andersen deep-flexion limit (q > 2.4 rad).
    ratios = peaks[2:5] / peaks[1:4]
    assert np.all((ratios > 0.55) & (ratios < 0.75))


@pytest.mark.parametrize('integrator', list(Integrator))
def test_energy_drift_within_stated_bound(integrator):
    body = seated_pendulum(knee0=0.0, integrator=integrator)
    pend = body.pendulum_parameters('right_knee')
    e_rest = body.potential_energy(np.array([pend.equilibrium_rad]))
    qs, vs = simulate(body, 10.0)
    e0 = body.energy(qs[0], vs[0])
    drift = max(abs(body.energy(q, v) - e0) for q, v in zip(qs[::7], vs[::7]))
    assert drift / (e0 - e_rest) < ENERGY_DRIFT_BOUND_10S[integrator.value]


def test_rk4_accuracy_against_finer_step():
    coarse = seated_pendulum(knee0=0.0)
    fine = seated_pendulum(knee0=0.0, substeps=10)
    qc, _ = simulate(coarse, 3.0)
    qf, _ = simulate(fine, 3.0)
    assert np.max(np.abs(qc - qf)) < 1e-9


def test_hinge_fast_path_equals_pinocchio_aba():
    cfg = BodyConfig(posture='seated',
                     free_joints=('right_knee', 'left_knee', 'left_elbow_flexion'),
                     joint_angles_rad={'right_knee': 0.2, 'left_knee': 1.0},
                     passive=PassiveConfig(riener_edrich=True))
    fast = Body(cfg)
    slow = Body(replace(cfg, hinge_fast_path=False))
    assert fast.uses_hinge_fast_path and not slow.uses_hinge_fast_path
    assert fast.free_joint_names == slow.free_joint_names
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(-0.1, 2.0, 3)
        v = rng.normal(0.0, 3.0, 3)
        tau = rng.normal(0.0, 20.0, 3)
        assert np.allclose(fast.hinge_acceleration(q, v, tau), slow.acceleration(q, v, tau),
                           rtol=1e-12, atol=1e-9)
    tau = np.array([5.0, -3.0, 1.0])
    qa, va = simulate(fast, 1.0, tau)
    qb, vb = simulate(slow, 1.0, tau)
    assert np.max(np.abs(qa - qb)) < 1e-10 and np.max(np.abs(va - vb)) < 1e-9


def test_coupled_joints_use_pinocchio_and_conserve_energy():
    body = Body(BodyConfig(posture='standing', free_joints=('right_hip_flexion', 'right_knee'),
                           joint_angles_rad={'right_hip_flexion': 0.8},
                           passive=PassiveConfig.off()))
    assert not body.uses_hinge_fast_path
    qs, vs = simulate(body, 2.0)
    energies = [body.energy(q, v) for q, v in zip(qs, vs)]
    assert np.ptp(energies) < 1e-8 * abs(energies[0] - body.potential_energy(np.zeros(2)))
    assert np.ptp(qs[:, 1]) > 0.1   # the knee is thrown around by the hip swing


def test_held_knee_keeps_its_angle_under_torque():
    # Seed scenario: standing, right knee free, left knee held (isometric).
    body = Body(BodyConfig(free_joints=('right_knee', 'right_hip_flexion')))
    assert 'left_knee' in body.held_joint_names
    left = JOINT_NAMES.index('left_knee')
    q, v = body.initial_state()
    tau = np.array([30.0, -40.0])   # large muscle torques on the free joints
    angles = []
    for _ in range(500):
        q, v = body.step(q, v, tau)
        angles.append(body.joint_positions(q)[left])
    assert np.max(np.abs(np.array(angles) - 0.0)) < 1e-9
    assert abs(q[body.free_joint_names.index('right_knee')]) > 0.05   # the free one moved
    # The held angle is exposed for the geometry, in held_joint_names order.
    held = dict(zip(body.held_joint_names, body.held_positions_rad))
    assert held['left_knee'] == 0.0


def test_held_knee_angle_is_the_configured_posture():
    body = Body(BodyConfig(posture='seated', seated_knee_flexion_rad=1.2))
    full = body.joint_positions(body.initial_state()[0])
    assert full[JOINT_NAMES.index('left_knee')] == pytest.approx(1.2)
    assert full[JOINT_NAMES.index('right_hip_flexion')] == pytest.approx(math.pi / 2)
    assert posture_angles(body.config)['left_hip_flexion'] == pytest.approx(math.pi / 2)


def test_reduced_model_kinematics_match_full_model():
    body = Body(BodyConfig(posture='seated',
                           free_joints=('right_knee', 'left_ankle_dorsiflexion')))
    q = np.array([0.7, -0.2])
    full = body.full_model
    data_full, data_red = full.createData(), body.model.createData()
    q_full = np.zeros(full.nq)
    angles = body.joint_positions(q)
    for k, name in enumerate(JOINT_NAMES):
        q_full[full.joints[full.getJointId(name)].idx_q] = angles[k]
    pin.framesForwardKinematics(full, data_full, q_full)
    pin.framesForwardKinematics(body.model, data_red, q)
    for frame in ('right_foot', 'left_foot', 'head', 'right_hand'):
        a = data_full.oMf[full.getFrameId(frame)].translation
        b = data_red.oMf[body.model.getFrameId(frame)].translation
        assert np.allclose(a, b, atol=1e-12)


def test_free_flyer_falls_freely():
    body = Body(BodyConfig(free_flyer=True, free_joints=('right_knee',),
                           passive=PassiveConfig.off()))
    assert body.nq == 8 and body.nv == 7
    q, v = body.initial_state()
    z0 = q[2]
    assert z0 == pytest.approx(body.anthropometry.leg_length_m)
    qs, _ = simulate(body, 0.5)
    assert qs[-1, 2] == pytest.approx(z0 - 0.5 * 9.81 * 0.25, abs=1e-9)
    assert np.allclose(qs[-1, 3:7], [0.0, 0.0, 0.0, 1.0], atol=1e-9)
    assert abs(qs[-1, 7]) < 1e-9   # no relative motion in uniform gravity


def test_no_free_joint_is_allowed_and_static():
    body = Body(BodyConfig(free_joints=()))
    q, v = body.initial_state()
    assert body.nv == 0
    q2, v2 = body.step(q, v, np.zeros(0))
    assert q2.shape == (0,) and v2.shape == (0,)


@pytest.mark.parametrize('fast', [True, False])
def test_non_finite_input_is_named(fast):
    body = seated_pendulum(hinge_fast_path=fast)
    q, v = body.initial_state()
    with pytest.raises(ValueError, match='tau_muscle'):
        body.step(q, v, np.array([math.nan]))
    with pytest.raises(ValueError, match='v'):
        body.step(q, np.array([math.inf]), np.zeros(1))


@pytest.mark.parametrize('data, field', [
    ({'free_joints': ['right_kneee']}, 'right_kneee'),
    ({'joint_angles_rad': {'elbow': 0.1}}, 'elbow'),
    ({'joint_angles_rad': {'right_knee': math.nan}}, 'joint_angles_rad.right_knee'),
    ({'mass_kg': -70.0}, 'mass_kg'),
    ({'height_m': math.inf}, 'height_m'),
    ({'dt_s': 0.0}, 'dt_s'),
    ({'substeps': 0}, 'substeps'),
    ({'posture': 'lying'}, 'posture'),
    ({'integrator': 'euler'}, 'integrator'),
    ({'passive': {'damping_n_m_s_per_rad': -1.0}}, 'damping_n_m_s_per_rad'),
    ({'passive': {'stiffness': 1.0}}, 'stiffness'),
    ({'colour': 'red'}, 'colour'),
    ({'free_joints': ['right_knee', 'right_knee']}, 'twice'),
])
def test_invalid_configuration_names_the_field(data, field):
    with pytest.raises(ValueError, match=field):
        Body(BodyConfig.from_mapping(data))


def test_configuration_from_mapping():
    cfg = BodyConfig.from_mapping({'posture': 'seated', 'free_joints': ['left_knee'],
                                   'integrator': 'semi_implicit_euler', 'substeps': 4,
                                   'passive': {'riener_edrich': True}})
    assert cfg.posture is Posture.SEATED and cfg.integrator is Integrator.SEMI_IMPLICIT_EULER
    assert cfg.free_joints == ('left_knee',) and cfg.passive.riener_edrich
    assert cfg.passive.knee_ligament   # defaults kept
    assert Body(cfg).free_joint_names == ('left_knee',)


@pytest.mark.parametrize('free_flyer', [False, True])
def test_joint_state_into_is_positions_velocities_and_torques(free_flyer):
    """The body node's one-call JointState fill equals the separate accessors."""
    body = Body(BodyConfig(free_joints=('right_knee', 'left_hip_flexion'), free_flyer=free_flyer))
    q, v = body.initial_state()
    q[-2:] += [0.3, -0.2]
    v[-2:] = [1.5, -0.5]
    tau_free = np.array([2.0, -3.0])
    tau_held = np.arange(len(body.held_joint_index), dtype=float)
    dst = np.full((3, len(JOINT_NAMES)), np.nan)
    body.joint_state_into(q, v, tau_free, tau_held, dst)
    np.testing.assert_array_equal(dst[0], body.joint_positions(q))
    np.testing.assert_array_equal(dst[1], body.joint_velocities(v))
    np.testing.assert_array_equal(dst[2, body.free_joint_index], tau_free)
    np.testing.assert_array_equal(dst[2, body.held_joint_index], tau_held)
