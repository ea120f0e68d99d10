"""The compiled tree dynamics (fes_sim.body.tree) against Pinocchio; the Body's choice of step."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from fes_sim.body.dynamics import Body, BodyConfig, HINGE_STEP
from fes_sim.body.passive import PassiveConfig
from fes_sim.body.tree import (tree_aba, tree_integrate, tree_kinematics, tree_point_kinematics,
                               TREE_STEP, tree_workspace)
from fes_sim.body.urdf import JOINT_NAMES

LEG = ('hip_flexion', 'hip_rotation', 'hip_adduction', 'knee', 'ankle_dorsiflexion',
       'ankle_inversion')
JOINT_SETS = {
    'one_leg': tuple(f'right_{j}' for j in LEG),
    'both_legs': tuple(f'{s}_{j}' for s in ('right', 'left') for j in LEG),
    'legs_and_trunk': (tuple(f'{s}_{j}' for s in ('right', 'left') for j in LEG)
                       + ('trunk_flexion', 'trunk_rotation', 'trunk_lateral_bending')),
}


def random_state(model, rng):
    """Return a random (q, v, tau) of ``model``: joints within +-1.5 rad, a random base pose."""
    q = rng.uniform(-1.5, 1.5, model.nq)
    if model.joints[1].shortname() == 'JointModelFreeFlyer':
        q[:3] = rng.normal(0.0, 1.0, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
    return q, rng.normal(0.0, 3.0, model.nv), rng.normal(0.0, 30.0, model.nv)


def tree_body(joints, free_flyer, passive=None):
    return Body(BodyConfig(free_joints=joints, free_flyer=free_flyer,
                           passive=PassiveConfig.off() if passive is None else passive))


@pytest.mark.parametrize('free_flyer', [False, True])
@pytest.mark.parametrize('name', sorted(JOINT_SETS))
def test_accelerations_equal_pinocchio_aba(name, free_flyer):
    body = tree_body(JOINT_SETS[name], free_flyer)
    assert body.compiled_dynamics.step is TREE_STEP
    model = body.model
    data = model.createData()
    params = body.tree_parameters()
    rng = np.random.default_rng(7)
    no_force = np.zeros((model.njoints - 1, 6))
    for _ in range(30):
        q, v, tau = random_state(model, rng)
        expected = pin.aba(model, data, q, v, tau)
        got = tree_aba(q, v, tau, no_force, params)
        np.testing.assert_allclose(got, expected, rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(expected)))


@pytest.mark.parametrize('free_flyer', [False, True])
def test_external_forces_equal_pinocchio_aba_with_fext(free_flyer):
    """f_ext: world frame, about the world origin; Pinocchio's: each joint's frame and origin."""
    body = tree_body(JOINT_SETS['both_legs'], free_flyer)
    model = body.model
    data = model.createData()
    params = body.tree_parameters()
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, v, tau = random_state(model, rng)
        f_world = rng.normal(0.0, 50.0, (model.njoints - 1, 6))
        pin.forwardKinematics(model, data, q)
        fext = [pin.Force.Zero()] + [data.oMi[j + 1].actInv(pin.Force(f_world[j]))
                                     for j in range(model.njoints - 1)]
        expected = pin.aba(model, data, q, v, tau, fext)
        got = tree_aba(q, v, tau, f_world, params)
        np.testing.assert_allclose(got, expected, rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(expected)))


def test_points_fixed_in_a_foot_move_as_pinocchio_says():
    body = tree_body(JOINT_SETS['one_leg'], True)
    model = body.model
    data = model.createData()
    params = body.tree_parameters()
    point = np.array([0.12, -0.03, -0.07])
    b, local = body.body_point('right_foot', point)
    rng = np.random.default_rng(5)
    q, v, _ = random_state(model, rng)
    work = tree_workspace(params)
    tree_kinematics(q, v, params, work)
    position, velocity = np.empty((1, 3)), np.empty((1, 3))
    tree_point_kinematics(work, np.array([b]), local[None, :], position, velocity)
    frame = model.getFrameId('right_foot')
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    placement = data.oMf[frame]
    np.testing.assert_allclose(position[0], placement.act(point), atol=1e-12)
    # The point's velocity: the frame's (world-aligned axes) moved to the point.
    frame_velocity = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    expected = frame_velocity.linear + np.cross(frame_velocity.angular,
                                                placement.rotation @ point)
    np.testing.assert_allclose(velocity[0], expected, atol=1e-12)


def test_the_base_integrates_as_pinocchio_integrate():
    body = tree_body(JOINT_SETS['one_leg'], True)
    params = body.tree_parameters()
    rng = np.random.default_rng(11)
    for scale in (1e-4, 1e-1, 1.0):       # both branches of the exponential map
        q, _, _ = random_state(body.model, rng)
        dv = rng.normal(0.0, scale, body.nv)
        out = np.empty(body.nq)
        tree_integrate(q, dv, params, out)
        np.testing.assert_allclose(out, pin.integrate(body.model, q, dv), atol=1e-14)


@pytest.mark.parametrize('config', [
    BodyConfig(posture='seated',
               free_joints=('right_hip_flexion', 'right_knee', 'right_ankle_dorsiflexion'),
               passive=PassiveConfig(damping_n_m_s_per_rad=0.3, seat=True, riener_edrich=True)),
    BodyConfig(free_flyer=True, free_joints=JOINT_SETS['both_legs'],
               passive=PassiveConfig(riener_edrich=True)),
    replace(BodyConfig(free_flyer=True, free_joints=JOINT_SETS['one_leg']),
            integrator='semi_implicit_euler', substeps=3),
], ids=['kick_body', 'floating_legs', 'semi_implicit_euler'])
def test_the_compiled_step_follows_the_python_reference(config):
    """Passive moments (ligament, Riener-Edrich with free hip and ankle, seat) included."""
    compiled, reference = Body(config), Body(replace(config, compiled=False))
    assert compiled.compiled_dynamics.step is TREE_STEP
    assert reference.compiled_dynamics is None
    q, v = compiled.initial_state()
    qr, vr = q.copy(), v.copy()
    rng = np.random.default_rng(2)
    tau = rng.normal(0.0, 0.5, compiled.n_free)
    for _ in range(200):
        q, v = compiled.step(q, v, tau)
        qr, vr = reference.step(qr, vr, tau)
    assert np.max(np.abs(v)) > 0.1          # it moved
    np.testing.assert_allclose(q, qr, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(v, vr, rtol=0.0, atol=1e-9)


def test_the_body_picks_its_step_once_from_its_joints():
    knees = BodyConfig(free_joints=('right_knee', 'left_knee'))
    assert Body(knees).compiled_dynamics.step is HINGE_STEP
    assert Body(replace(knees, hinge_fast_path=False)).compiled_dynamics.step is TREE_STEP
    assert Body(replace(knees, free_flyer=True)).compiled_dynamics.step is TREE_STEP
    chain = Body(BodyConfig(free_joints=('right_hip_flexion', 'right_knee')))
    assert chain.compiled_dynamics.step is TREE_STEP
    python = Body(replace(knees, compiled=False))
    assert python.compiled_dynamics is None and not python.uses_hinge_fast_path
    assert python.step == python.reference_step


def test_a_non_finite_input_is_named_by_the_tree_step():
    body = tree_body(JOINT_SETS['one_leg'], False)
    q, v = body.initial_state()
    with pytest.raises(ValueError, match='tau_muscle'):
        body.step(q, v, np.full(body.n_free, np.nan))
    with pytest.raises(ValueError, match='v is not finite'):
        body.step(q, np.full(body.nv, np.inf), np.zeros(body.n_free))


def test_every_joint_free_on_a_floating_base_stays_finite_and_close_to_pinocchio():
    body = tree_body(tuple(JOINT_NAMES), True)
    reference = Body(replace(body.config, compiled=False))
    q, v = body.initial_state()
    qr, vr = q.copy(), v.copy()
    for _ in range(50):
        q, v = body.step(q, v, np.zeros(body.n_free))
        qr, vr = reference.step(qr, vr, np.zeros(body.n_free))
    np.testing.assert_allclose(q, qr, atol=1e-9)
