"""Muscle geometry: lengths, strains, strain rates and joint torques."""

import math
from pathlib import Path

import numpy as np
import pytest

from fes_sim.body.dynamics import Body, BodyConfig
from fes_sim.body.geometry import JointCrossing, MuscleGeometry, MusclePath, parse_muscle
from fes_sim.body.urdf import JOINT_NAMES

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'muscles.yaml'
KNEE = {side: JOINT_NAMES.index(f'{side}_knee') for side in ('right', 'left')}
HIP = {side: JOINT_NAMES.index(f'{side}_hip_flexion') for side in ('right', 'left')}


@pytest.fixture
def geometry():
    return MuscleGeometry.from_yaml(CONFIG)


def angles(**by_name):
    q = np.zeros(len(JOINT_NAMES))
    for name, value in by_name.items():
        q[JOINT_NAMES.index(name)] = value
    return q


def test_config_has_the_seed_muscles(geometry):
    assert set(geometry.muscle_names) == {'right_quadriceps', 'right_hamstrings',
                                          'left_quadriceps', 'left_hamstrings'}
    assert np.all(geometry.rest_length_m == 0.492)   # seed Table 1
    assert geometry.constant_moment_arms


def test_eps_is_zero_at_the_reference_posture(geometry):
    q = np.zeros(len(JOINT_NAMES))   # standing, the reference of muscles.yaml
    assert np.all(geometry.strains(q) == 0.0)
    assert np.allclose(geometry.lengths(q), 0.492)


def test_quadriceps_lengthen_and_hamstrings_shorten_with_knee_flexion(geometry):
    names = geometry.muscle_names
    straight = geometry.lengths(angles())
    flexed = geometry.lengths(angles(right_knee=1.0, left_knee=1.0))
    for side in ('right', 'left'):
        quad, ham = names.index(f'{side}_quadriceps'), names.index(f'{side}_hamstrings')
        assert flexed[quad] > straight[quad]
        assert flexed[ham] < straight[ham]
        # Constant 4.5 cm moment arm: 1 rad of flexion lengthens by 4.5 cm.
        assert flexed[quad] - straight[quad] == pytest.approx(0.045)
    ham = names.index('right_hamstrings')
    assert geometry.lengths(angles(right_hip_flexion=0.5))[ham] > straight[ham]


def test_torque_signs(geometry):
    names = geometry.muscle_names
    force = np.zeros(len(names))
    force[names.index('right_quadriceps')] = 100.0
    tau = geometry.joint_torques(force)
    assert tau[KNEE['right']] == pytest.approx(-4.5)   # extension = negative
    assert np.count_nonzero(tau) == 1
    force[:] = 0.0
    force[names.index('left_hamstrings')] = 100.0
    tau = geometry.joint_torques(force)
    assert tau[KNEE['left']] == pytest.approx(3.5)     # flexion = positive
    assert tau[HIP['left']] == pytest.approx(-6.0)     # hip extension


def test_torque_is_virtual_work_of_length_change(geometry):
    # tau = -(dL/dq)^T F: power balance F . dL/dt + tau . v = 0.
    rng = np.random.default_rng(2)
    q = rng.uniform(0.0, 1.5, len(JOINT_NAMES))
    v = rng.normal(size=len(JOINT_NAMES))
    f = rng.uniform(0.0, 500.0, len(geometry.muscle_names))
    dl_dt = geometry.rest_length_m * geometry.strain_rates(q, v)
    assert f @ dl_dt + geometry.joint_torques(f, q) @ v == pytest.approx(0.0, abs=1e-9)


def _finite_difference_check(geom, q, v, h=1e-6):
    numeric = (geom.strains(q + h * v) - geom.strains(q - h * v)) / (2 * h)
    assert np.allclose(geom.strain_rates(q, v), numeric, rtol=1e-7, atol=1e-10)


def test_strain_rate_is_the_derivative_of_strain(geometry):
    rng = np.random.default_rng(3)
    for _ in range(5):
        _finite_difference_check(geometry, rng.uniform(0.0, 2.0, len(JOINT_NAMES)),
                                 rng.normal(size=len(JOINT_NAMES)))


def test_polynomial_moment_arms():
    # A quadriceps whose arm grows with flexion, crossing the knee only, and a
    # two-joint muscle with one constant and one quadratic arm.
    quad = MusclePath('quad', 0.5, (JointCrossing('right_knee', (-0.03, -0.02), 0.3),))
    two = MusclePath('two', 0.4, (JointCrossing('right_knee', (0.035,), 0.0),
                                  JointCrossing('right_hip_flexion', (-0.05, 0.0, 0.01), 0.1)))
    geom = MuscleGeometry([quad, two])
    assert not geom.constant_moment_arms
    assert geom.strains(angles(right_knee=0.3))[0] == pytest.approx(0.0, abs=1e-15)
    assert geom.strains(angles(right_hip_flexion=0.1))[1] == pytest.approx(0.0, abs=1e-15)
    # Hand-computed: knee 1 rad, hip 0.5 rad for 'two': L = 0.4 - 0.035 * 1
    # - (-0.05 (0.5 - 0.1) + 0.01 / 3 (0.5^3 - 0.1^3)).
    length = 0.4 - 0.035 - (-0.05 * 0.4 + 0.01 / 3 * (0.125 - 0.001))
    assert geom.lengths(angles(right_knee=1.0, right_hip_flexion=0.5))[1] == \
        pytest.approx(length, rel=1e-12)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q = rng.uniform(-0.2, 2.0, len(JOINT_NAMES))
        _finite_difference_check(geom, q, rng.normal(size=len(JOINT_NAMES)))
        # dL/dq = -r(q) at each joint, and the torque uses r(q).
        h = 1e-6
        dq = np.zeros(len(JOINT_NAMES))
        dq[KNEE['right']] = h
        dl = (geom.lengths(q + dq) - geom.lengths(q - dq)) / (2 * h)
        r = geom.moment_arms(q)[:, KNEE['right']]
        assert np.allclose(dl, -r, rtol=1e-7)
        assert r[0] == pytest.approx(-0.03 - 0.02 * q[KNEE['right']])
        tau = geom.joint_torques(np.array([200.0, 0.0]), q)
        assert tau[KNEE['right']] == pytest.approx(200.0 * r[0])
    with pytest.raises(ValueError, match='q is needed'):
        geom.joint_torques(np.ones(2))


def test_geometry_on_a_body_with_held_joints(geometry):
    # Seed scenario: right knee free, left knee held. The torque on the held knee
    # is computed (and reported by the caller) from the held angle.
    body = Body(BodyConfig())
    q, v = body.initial_state()
    q = q + 0.4
    eps, deps = geometry.kinematics(body.joint_positions(q), body.joint_velocities(v + 1.0))
    names = geometry.muscle_names
    assert eps[names.index('right_quadriceps')] == pytest.approx(0.045 * 0.4 / 0.492)
    assert eps[names.index('left_quadriceps')] == 0.0
    assert deps[names.index('right_quadriceps')] == pytest.approx(0.045 / 0.492)
    tau = geometry.joint_torques(np.full(4, 100.0))
    assert tau[body.held_joint_index][list(body.held_joint_names).index('left_knee')] == \
        pytest.approx(100.0 * (0.035 - 0.045))
    assert tau[body.free_joint_index] == pytest.approx([100.0 * (0.035 - 0.045)])


def test_geometry_over_a_joint_subset():
    config = {'muscles': {'q': {'rest_length_m': 0.492,
                                'joints': {'right_knee': {'moment_arm_m': -0.045,
                                                          'reference_angle_rad': 0.2}}}}}
    geom = MuscleGeometry.from_config(config, joint_names=('right_knee',))
    assert geom.strains(np.array([0.2])) == pytest.approx([0.0])
    assert geom.joint_torques(np.array([10.0])) == pytest.approx([-0.45])
    with pytest.raises(ValueError, match='not in the geometry joint list'):
        MuscleGeometry.from_config(config, joint_names=('left_knee',))


@pytest.mark.parametrize('data, field', [
    ({'rest_length_m': -0.4, 'joints': {'right_knee': {'moment_arm_m': 0.04,
                                                       'reference_angle_rad': 0.0}}},
     'rest_length_m'),
    ({'rest_length_m': 0.4, 'joints': {'right_kne': {'moment_arm_m': 0.04,
                                                     'reference_angle_rad': 0.0}}},
     'right_kne'),
    ({'rest_length_m': 0.4, 'joints': {'right_knee': {'moment_arm_m': math.nan,
                                                      'reference_angle_rad': 0.0}}},
     'moment_arm_m'),
    ({'rest_length_m': 0.4, 'joints': {'right_knee': {'moment_arm_m': 0.04}}},
     'reference_angle_rad'),
    ({'rest_length_m': 0.4, 'joints': {}}, 'joints'),
    ({'rest_length_m': 0.4, 'joints': {'right_knee': {'moment_arm_m': 0.04,
                                                      'reference_angle_rad': 0.0}},
      'pennation': 0.1}, 'pennation'),
])
def test_invalid_muscle_configuration_names_the_field(data, field):
    with pytest.raises(ValueError, match=field):
        parse_muscle('m', data)


def test_invalid_muscle_paths_rejected():
    path = MusclePath('a', 0.4, (JointCrossing('right_knee', (0.04,), 0.0),))
    with pytest.raises(ValueError, match='repeated'):
        MuscleGeometry([path, path])
    with pytest.raises(ValueError, match='b.rest_length_m'):
        MuscleGeometry([MusclePath('b', -0.4, path.crossings)])
    with pytest.raises(ValueError, match='crosses no joint'):
        MuscleGeometry([MusclePath('c', 0.4, ())])


@pytest.mark.parametrize('config', [
    BodyConfig(),
    BodyConfig(posture='seated', free_joints=('right_knee', 'left_knee')),
    BodyConfig(free_flyer=True, free_joints=('right_knee', 'right_hip_flexion')),
])
@pytest.mark.parametrize('polynomial', [False, True])
def test_body_geometry_equals_full_vector_geometry(config, polynomial):
    geometry = MuscleGeometry.from_yaml(CONFIG)
    if polynomial:
        geometry = MuscleGeometry([
            MusclePath(m.name, m.rest_length_m,
                       tuple(JointCrossing(c.joint, c.moment_arm_m + (0.01,),
                                           c.reference_angle_rad) for c in m.crossings))
            for m in geometry.muscles])
    body = Body(config)
    bound = geometry.for_body(body)
    q, v = body.initial_state()
    rng = np.random.default_rng(5)
    q[-body.n_free:] += rng.uniform(0.0, 1.0, body.n_free)
    v[-body.n_free:] = rng.normal(size=body.n_free)
    eps, deps = bound.kinematics(q, v)
    eps_full, deps_full = geometry.kinematics(body.joint_positions(q), body.joint_velocities(v))
    assert np.allclose(eps, eps_full, atol=1e-15) and np.allclose(deps, deps_full, atol=1e-15)
    forces = rng.uniform(0.0, 500.0, 4)
    tau_free, tau_held = bound.torques(forces, q)
    tau_full = geometry.joint_torques(forces, body.joint_positions(q))
    assert np.allclose(tau_free, tau_full[body.free_joint_index], atol=1e-12)
    assert np.allclose(tau_held, tau_full[body.held_joint_index], atol=1e-12)
