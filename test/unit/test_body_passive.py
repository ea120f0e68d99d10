"""Passive knee moments against hand-computed values; each term switches off."""

from dataclasses import replace
import math

import numpy as np
import pytest

from fes_sim.body.dynamics import Body, BodyConfig
from fes_sim.body.passive import (andersen_knee_ligament_moment, PassiveConfig,
                                  riener_edrich_knee_moment, SEAT_DAMPING_N_M_S_PER_RAD,
                                  seat_moment, SEAT_STIFFNESS_N_M_PER_RAD)


def test_andersen_values():
    # q = 0: 6.09 exp(-33.94 * 0.13) = 6.09 * 0.0121285 = 0.0738624; the deep-flexion
    # term, 11.03 exp(-27.19), is below 1e-10.
    assert andersen_knee_ligament_moment(0.0) == pytest.approx(0.0738624, rel=1e-5)
    # q = 2.40: -11.03 + 6.09 exp(-85.87) -> -11.03 exactly (flexion-limiting, negative).
    assert andersen_knee_ligament_moment(2.40) == pytest.approx(-11.03, rel=1e-12)
    # Hyperextension pushes back into flexion, hard.
    assert andersen_knee_ligament_moment(-0.2) > 50.0


def test_riener_edrich_values():
    # All angles 0: exp(1.8) - exp(-3.971) - 4.82 + exp(2.22)
    # = 6.049647 - 0.018855 - 4.82 + 9.207331 = 10.418124.
    assert riener_edrich_knee_moment(0.0, 0.0, 0.0) == pytest.approx(10.418124, rel=1e-6)
    # Seated, knee 90 deg: exp(0.585) - exp(-0.668) - 4.82 + exp(2.22 - 135)
    # = 1.794991 - 0.512733 - 4.82 = -3.537742 (an extension moment).
    seated = riener_edrich_knee_moment(math.pi / 2, math.pi / 2, 0.0)
    assert seated == pytest.approx(-3.537742, rel=1e-6)
    # The c ambiguity: with c = 0.150 / deg the last term is still exp(-0.78) at 20 deg.
    k20 = math.radians(20.0)
    diff = (riener_edrich_knee_moment(0.0, k20, 0.0, 0.150)
            - riener_edrich_knee_moment(0.0, k20, 0.0, 1.50))
    assert diff == pytest.approx(math.exp(2.22 - 3.0) - math.exp(2.22 - 30.0), rel=1e-9)


@pytest.mark.parametrize('passive, expected', [
    (PassiveConfig.off(), lambda q, v: 0.0),
    (PassiveConfig(damping_n_m_s_per_rad=0.5, knee_ligament=False), lambda q, v: -0.5 * v),
    (PassiveConfig(damping_n_m_s_per_rad=0.0),
     lambda q, v: andersen_knee_ligament_moment(q)),
    (PassiveConfig(damping_n_m_s_per_rad=0.0, knee_ligament=False, riener_edrich=True),
     lambda q, v: riener_edrich_knee_moment(math.pi / 2, q, 0.0)),
    (PassiveConfig(damping_n_m_s_per_rad=0.0, knee_ligament_scale=0.25),
     lambda q, v: 0.25 * andersen_knee_ligament_moment(q)),
    (PassiveConfig(damping_n_m_s_per_rad=0.0, knee_ligament=False, knee_ligament_scale=0.25),
     lambda q, v: 0.0),
])
def test_each_passive_term_switches(passive, expected):
    for fast in (True, False):
        body = Body(BodyConfig(posture='seated', passive=passive, hinge_fast_path=fast))
        q, v = np.array([0.3]), np.array([2.0])
        assert body.passive_torque(q, v)[0] == pytest.approx(expected(0.3, 2.0), abs=1e-15)
        # The compiled step uses the same moments as Pinocchio's path.
        if fast:
            slow = Body(BodyConfig(posture='seated', passive=passive, hinge_fast_path=False))
            assert body.hinge_acceleration(q, v, np.zeros(1)) == pytest.approx(
                slow.acceleration(q, v, np.zeros(1)), rel=1e-12)


def test_riener_edrich_uses_the_held_hip_and_ankle():
    passive = PassiveConfig(damping_n_m_s_per_rad=0.0, knee_ligament=False, riener_edrich=True)
    body = Body(BodyConfig(posture='standing', passive=passive,
                           joint_angles_rad={'right_hip_flexion': 0.4,
                                             'right_ankle_dorsiflexion': -0.2}))
    q = np.array([0.5])
    assert body.passive_torque(q, np.zeros(1))[0] == pytest.approx(
        riener_edrich_knee_moment(0.4, 0.5, -0.2))


def test_the_seat_pushes_the_thigh_up_below_its_angle_and_never_pulls():
    seat = math.pi / 2
    assert seat_moment(seat + 0.1, -5.0, seat) == 0.0              # above the seat: off
    assert seat_moment(seat - 0.01, 0.0, seat) == pytest.approx(
        SEAT_STIFFNESS_N_M_PER_RAD * 0.01, rel=1e-12)
    # Sinking (v < 0) adds damping; lifting off fast is never held back.
    assert seat_moment(seat - 0.01, -0.1, seat) == pytest.approx(
        SEAT_STIFFNESS_N_M_PER_RAD * 0.01 + SEAT_DAMPING_N_M_S_PER_RAD * 0.1, rel=1e-12)
    assert seat_moment(seat - 0.01, 10.0, seat) == 0.0


@pytest.mark.parametrize('fast', [True, False])
def test_a_free_hip_rests_on_the_seat_and_sinks_by_about_a_degree(fast):
    cfg = BodyConfig(posture='seated', free_joints=('right_hip_flexion',),
                     passive=PassiveConfig(seat=True), hinge_fast_path=fast)
    body = Body(cfg)
    assert body.uses_hinge_fast_path == fast
    q, v = body.initial_state()
    for _ in range(3000):                   # 3 s
        q, v = body.step(q, v, np.zeros(1))
    sink = math.degrees(math.pi / 2 - q[0])
    assert 0.8 < sink < 1.2 and abs(v[0]) < 1e-3
    # Without the seat the leg falls.
    free = Body(replace(cfg, passive=PassiveConfig()))
    q, v = free.initial_state()
    for _ in range(300):
        q, v = free.step(q, v, np.zeros(1))
    assert math.degrees(math.pi / 2 - q[0]) > 20.0


def test_a_seat_needs_the_seated_posture():
    with pytest.raises(ValueError, match='passive.seat'):
        BodyConfig(posture='standing', passive=PassiveConfig(seat=True)).validated()


@pytest.mark.parametrize('value', [-0.1, math.inf, math.nan, True, 'one'])
def test_a_bad_ligament_scale_is_refused_naming_it(value):
    with pytest.raises(ValueError, match='passive.knee_ligament_scale must be a finite number'):
        PassiveConfig.from_mapping({'knee_ligament_scale': value})


def test_the_ligament_scale_is_a_scenario_key():
    from fes_sim import scenario
    from fes_sim.files import config_dir
    data = scenario.read_yaml(config_dir() / 'pendulum.yaml')
    data['body'].setdefault('passive', {})['knee_ligament_scale'] = 0.5
    body = Body(scenario.from_mapping(data, config_dir()).body)
    q = np.array([2.4])
    assert body.passive_torque(q, np.zeros(1))[0] == pytest.approx(
        0.5 * andersen_knee_ligament_moment(2.4), rel=1e-12)
