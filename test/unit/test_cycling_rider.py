"""The rider on the crank: planar dynamics equal Pinocchio's, exact kinematics, energy, reach."""

import math

import numpy as np
import pinocchio as pin
import pytest

from fes_sim.body.cycling.config import from_mapping, PRESETS
from fes_sim.body.cycling.crank import (C_CX, C_CZ, C_R, crank_step, MIN_KNEE_BEND_RAD, Rider,
                                        rider_energy)
from fes_sim.body.cycling.legs import (L_G1, L_G2, L_HX, L_HZ, L_L1, L_L2, leg_lengths,
                                       leg_mass_bias, leg_pedal_point, leg_potential_energy,
                                       SIDES)
from fes_sim.body.dynamics import BodyConfig
from fes_sim.body.passive import PassiveConfig


def rider(setup='recumbent_trike', passive=None, **keys):
    config = from_mapping({'setup': setup, **keys})
    return Rider(config, BodyConfig(passive=passive if passive is not None
                                    else PassiveConfig.off()))


@pytest.mark.parametrize('setup,ankle', [('recumbent_trike', 0.0), ('upright_ergometer', 0.0),
                                         ('recumbent_trike', -15.0)])
def test_leg_mass_matrix_and_bias_equal_pinocchio(setup, ankle):
    r = rider(setup, ankle_angle_deg=ankle)
    model = r.body.model
    data = model.createData()
    gx, gz = r.body.model.gravity.linear[[0, 2]]
    rng = np.random.default_rng(7)
    for _ in range(30):
        q = rng.uniform(-2.5, 2.5, model.nq)
        v = rng.uniform(-8.0, 8.0, model.nv)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.rnea(model, data, q, v, np.zeros(model.nv))
        potential = 0.0
        for leg, side in zip(r.legs, SIDES):
            cols = [model.getJointId(f'{side}_hip_flexion') - 1,
                    model.getJointId(f'{side}_knee') - 1]
            m00, m01, m11, h0, h1 = leg_mass_bias(q[cols[0]], q[cols[1]], v[cols[0]],
                                                  v[cols[1]], leg, gx, gz)
            ours_m = np.array([[m00, m01], [m01, m11]])
            ref_m = mass[np.ix_(cols, cols)]
            assert np.abs(ours_m - ref_m).max() <= 1e-10 * np.abs(ref_m).max()
            ref_h = bias[cols]
            assert np.abs(np.array([h0, h1]) - ref_h).max() <= 1e-10 * np.abs(ref_h).max()
            potential += leg_potential_energy(q[cols[0]], q[cols[1]], leg, gx, gz)
        # The legs do not couple (the pelvis is fixed): M is block diagonal.
        right = [model.getJointId(f'right_{j}') - 1 for j in ('hip_flexion', 'knee')]
        left = [model.getJointId(f'left_{j}') - 1 for j in ('hip_flexion', 'knee')]
        assert np.abs(mass[np.ix_(right, left)]).max() == 0.0
        ref_pe = pin.computePotentialEnergy(model, data, q)
        assert abs(potential - ref_pe) <= 1e-10 * abs(ref_pe)


def test_reclined_gravity_points_backwards_and_down_in_the_pelvis_frame():
    r = rider('recumbent_trike')
    g = r.body.model.gravity.linear
    assert g[0] == pytest.approx(-9.81 * math.sin(math.radians(45.0)))
    assert g[2] == pytest.approx(-9.81 * math.cos(math.radians(45.0)))
    assert g[1] == 0.0


@pytest.mark.parametrize('setup', sorted(PRESETS))
def test_pedals_stay_on_the_crank_circle_half_a_turn_apart(setup):
    r = rider(setup)
    cx, cz, radius = r.crank[C_CX], r.crank[C_CZ], r.crank[C_R]
    for theta in np.linspace(-2.0 * math.pi, 4.0 * math.pi, 2001):
        kin = r.kinematics(theta)
        (rx, rz), (lx, lz) = (leg_pedal_point(kin[s, 0], kin[s, 1], r.legs[s]) for s in (0, 1))
        assert abs(math.hypot(rx - cx, rz - cz) - radius) < 1e-9
        assert abs(math.hypot(lx - cx, lz - cz) - radius) < 1e-9
        # Left pedal diametrically opposite the right one.
        assert abs(rx + lx - 2.0 * cx) < 1e-9 and abs(rz + lz - 2.0 * cz) < 1e-9


def test_joint_derivatives_are_the_exact_derivatives_of_the_kinematics():
    r = rider('upright_ergometer', ankle_angle_deg=-10.0)
    h = 1e-5
    for theta in np.linspace(0.0, 2.0 * math.pi, 13):
        kin = r.kinematics(theta)
        plus, minus, mid = r.rider_q(theta + h), r.rider_q(theta - h), r.rider_q(theta)
        first = np.array([kin[0, 2], kin[0, 3], kin[1, 2], kin[1, 3]])
        second = np.array([kin[0, 4], kin[0, 5], kin[1, 4], kin[1, 5]])
        assert np.allclose((plus - minus) / (2.0 * h), first, rtol=0.0, atol=1e-8)
        assert np.allclose((plus - 2.0 * mid + minus) / h ** 2, second, rtol=0.0, atol=2e-4)


def test_crank_angle_convention():
    """Zero at the right hip (knee most flexed), forward at the top, the left at + pi."""
    r = rider('recumbent_trike')
    thetas = np.linspace(0.0, 2.0 * math.pi, 3601)
    knees = np.array([r.rider_q(t)[1] for t in thetas])
    assert min(thetas[np.argmax(knees)], 2.0 * math.pi - thetas[np.argmax(knees)]) < 1e-3
    assert abs(thetas[np.argmin(knees)] - math.pi) < 1e-3
    # The left leg at theta is the right leg at theta + pi.
    assert np.allclose(r.rider_q(0.4)[2:], r.rider_q(0.4 + math.pi)[:2], atol=1e-12)
    # Where the right pedal is highest in the world, it moves forward as theta grows.
    recline = r.config.recline_rad

    def world(theta):
        kin = r.kinematics(theta)
        x, z = leg_pedal_point(kin[0, 0], kin[0, 1], r.legs[0])
        c, s = math.cos(recline), math.sin(recline)
        return c * x - s * z, s * x + c * z
    heights = [world(t)[1] for t in thetas]
    top = thetas[int(np.argmax(heights))]
    assert world(top + 1e-4)[0] > world(top - 1e-4)[0]


def test_leg_lengths_from_the_segment_table_equal_the_pinocchio_model():
    r = rider('recumbent_trike', ankle_angle_deg=-20.0)
    for leg, side in zip(r.legs, SIDES):
        ours = leg_lengths(r.body.anthropometry, side, r.config.ankle_rad,
                           r.config.pedal_offset_m)
        assert np.allclose(ours, leg[[L_HX, L_HZ, L_L1, L_G1, L_L2, L_G2]], rtol=0.0,
                           atol=1e-15)


@pytest.mark.parametrize('setup', sorted(PRESETS))
def test_work_equals_the_change_of_energy(setup):
    """Held joint torques, the trike's load, passive moments on: work balances energy."""
    r = rider(setup, passive=PassiveConfig(), load={'type': 'trike'})
    kin = np.empty((2, 6))
    tau = np.array([4.0, -6.0, 3.0, 2.5])
    theta, omega = 0.3, 5.0
    start = sum(rider_energy(theta, omega, r.legs, r.crank, kin))
    q_prev = r.rider_q(theta)
    muscles = load = passive = 0.0
    for _ in range(5000):
        theta, omega, w_load, w_passive, status = crank_step(theta, omega, tau, r.legs,
                                                             r.crank, 1e-3, 1, kin)
        assert status == 0
        q = r.rider_q(theta)
        muscles += tau @ (q - q_prev)
        q_prev = q
        load += w_load
        passive += w_passive
    change = sum(rider_energy(theta, omega, r.legs, r.crank, kin)) - start
    assert load < 0.0 and passive < 0.0
    assert abs(change - (muscles + load + passive)) <= 1e-9 * (abs(muscles) + abs(load)
                                                               + abs(passive))


def test_an_unreachable_crank_is_refused_naming_the_key():
    with pytest.raises(ValueError, match='cycling.crank_centre_m: the right leg cannot reach'):
        rider('recumbent_trike', crank_centre_m=[0.85, 0.0])
    with pytest.raises(ValueError, match='cycling.crank_centre_m: the right knee would flex'):
        rider('recumbent_trike', crank_centre_m=[0.4, 0.0])
    with pytest.raises(ValueError, match='cycling.crank_centre_m: the crank circle'):
        rider('recumbent_trike', crank_centre_m=[0.1, 0.0])
    with pytest.raises(ValueError, match='cycling.crank_length_m'):
        from_mapping({'crank_length_m': 0.2})
    # A crank the legs just reach (knee bend above MIN_KNEE_BEND_RAD) is accepted.
    assert MIN_KNEE_BEND_RAD > 0.0
    rider('recumbent_trike', crank_centre_m=[0.75, 0.0])


def test_the_loads_follow_their_published_laws():
    from fes_sim.body.cycling.load import load_from_mapping, LoadKind
    trike = load_from_mapping({'type': 'trike'})
    # opty's one-legged time trial: G 2, r_w 0.3 m, m 85 kg, J 0.1524 kg m^2, C_r 0.006,
    # C_D 1.15, A 0.55 m^2, rho 1.204 kg/m^3.
    g, r, m, j = 2.0, 0.3, 85.0, 0.1524
    assert trike.inertia_kg_m2 == pytest.approx((2.0 * j + m * r * r) * g * g)
    assert trike.constant_n_m == pytest.approx(0.006 * m * 9.81 * r * g)
    assert trike.quadratic_n_m_s2 == pytest.approx(0.5 * 1.204 * 1.15 * 0.55 * g ** 3 * r ** 3)
    omega = 5.0
    assert trike.torque(omega) == pytest.approx(
        -trike.constant_n_m * math.tanh(omega / 0.05) - trike.quadratic_n_m_s2 * omega ** 2)
    assert trike.torque(-omega) == pytest.approx(-trike.torque(omega))
    assert trike.distance_per_rad_m == pytest.approx(r * g)
    ergometer = load_from_mapping({'type': 'ergometer', 'resistive_torque_n_m': 2.0,
                                   'viscous_n_m_s_per_rad': 0.5})
    assert ergometer.kind == LoadKind.ERGOMETER
    assert ergometer.torque(4.0) == pytest.approx(-2.0 * math.tanh(80.0) - 2.0)
    motor = load_from_mapping({'type': 'isokinetic', 'cadence_rpm': 45.0})
    assert motor.isokinetic and motor.isokinetic_rad_s == pytest.approx(1.5 * math.pi)
    with pytest.raises(ValueError, match='cycling.load.flywheel_inertia_kg_m2: must be'):
        load_from_mapping({'type': 'ergometer', 'flywheel_inertia_kg_m2': 0.0})


def test_substeps_refine_the_crank_toward_one_solution():
    r = rider('upright_ergometer', load={'type': 'ergometer'})
    kin = np.empty((2, 6))
    tau = np.array([3.0, -8.0, -2.0, 4.0])

    def ride(dt, substeps, steps):
        theta, omega = 0.0, 4.0
        for _ in range(steps):
            theta, omega, _, _, _ = crank_step(theta, omega, tau, r.legs, r.crank, dt,
                                               substeps, kin)
        return theta, omega
    coarse, fine, finest = ride(1e-2, 1, 200), ride(1e-2, 4, 200), ride(1e-3, 10, 2000)
    assert abs(fine[1] - finest[1]) < abs(coarse[1] - finest[1]) / 50.0
    assert abs(fine[0] - finest[0]) < 1e-8
