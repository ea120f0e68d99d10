"""Foot-floor contact: the force law, the foot's points and wrench, statics, the sub-step rule."""

from dataclasses import replace
import math

import numpy as np
import pytest

from fes_sim.body.anthropometry import Anthropometry, FOOT_HEIGHT, FOOT_LENGTH, HEEL
from fes_sim.body.contact import (contact_force, contact_force_components,
                                  contact_substeps, contact_time_scales, ContactConfig,
                                  ContactPoint, DECAY_STEP_LIMIT, foot_link,
                                  foot_rotation_effective_mass_kg, foot_wrench,
                                  foot_wrench_from_pose_into, foot_wrench_into,
                                  GRAVITY_M_S2, N_PARAMS, PARAM_DAMPING, PARAM_EXPONENT,
                                  PARAM_FRICTION, PARAM_STIFFNESS, PARAM_TRANSITION_SPEED,
                                  PEAK_LOAD_FACTOR, rigid_foot_loads,
                                  STANDING_PENETRATION_BAND_M, static_penetration_m,
                                  STEPS_PER_PERIOD, wrench_in_frame)

CONFIG = ContactConfig().validated()
PARAMS = CONFIG.params()
MASS_KG = 73.0                       # the default subject
POINT_MASS_KG = MASS_KG / 8.0        # its share on each of the 8 points of two feet


def force(z, vz=0.0, vx=0.0, vy=0.0, params=PARAMS):
    return contact_force(np.array([0.3, -0.1, z]), np.array([vx, vy, vz]), params)


def test_the_params_array_has_the_documented_layout():
    cfg = ContactConfig(stiffness_n_per_m_exponent=1.0, exponent=2.0, damping_s_per_m=3.0,
                        friction_coefficient=0.4, transition_speed_m_s=0.5)
    p = cfg.params()
    assert p.shape == (N_PARAMS,) and p.dtype == np.float64
    assert (p[PARAM_STIFFNESS], p[PARAM_EXPONENT], p[PARAM_DAMPING], p[PARAM_FRICTION],
            p[PARAM_TRANSITION_SPEED]) == (1.0, 2.0, 3.0, 0.4, 0.5)


def test_no_force_above_the_floor():
    for z in (1e-12, 1e-3, 0.5):
        assert np.array_equal(force(z, vz=-3.0, vx=2.0), np.zeros(3))
    assert np.array_equal(force(0.0, vz=-3.0, vx=2.0), np.zeros(3))


def test_the_force_is_continuous_where_the_point_touches_the_floor():
    # Approaching z = 0 from below, normal and friction force fall to 0 like d^1.5.
    for d in (1e-6, 1e-9, 1e-12):
        f = force(-d, vz=-1.0, vx=1.0)
        bound = PARAMS[PARAM_STIFFNESS] * d ** 1.5 * (1.0 + 1.5 * 2.0 * 1.0)
        assert 0.0 < f[2] <= bound * (1.0 + 1e-12)
        assert abs(f[0]) <= CONFIG.friction_coefficient * f[2]
    assert force(-1e-12, vz=-1.0, vx=1.0)[2] < 1e-11


def test_hunt_crossley_value_by_hand():
    # d = 2 mm, d' = 0.1 m/s: k d^1.5 = 5e5 * 0.002 * sqrt(0.002) = 5e5 * 8.944272e-5
    # = 44.72136 N; times (1 + 1.5 * 2.0 * 0.1) = 1.3: 58.13777 N.
    assert force(-0.002, vz=-0.1)[2] == pytest.approx(58.13777, rel=1e-6)
    # At rest the elastic part alone; rebounding at 0.1 m/s: times 0.7.
    assert force(-0.002)[2] == pytest.approx(44.72136, rel=1e-6)
    assert force(-0.002, vz=0.1)[2] == pytest.approx(0.7 * 44.72136, rel=1e-6)
    # The cubic spring of gait2d (exponent 3): 5e7 * 0.01^3 = 50 N.
    cubic = ContactConfig(stiffness_n_per_m_exponent=5e7, exponent=3.0).params()
    assert force(-0.01, params=cubic)[2] == pytest.approx(50.0, rel=1e-12)


def test_damping_never_pulls_the_foot_down():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        p = np.array([0.0, 0.0, -rng.uniform(0.0, 0.02)])
        v = rng.normal(0.0, 2.0, 3)
        assert contact_force(p, v, PARAMS)[2] >= 0.0
    # Rebounding faster than 1 / (1.5 c) = 0.333 m/s: the floor lets go entirely.
    assert np.array_equal(force(-0.005, vz=0.34, vx=1.0), np.zeros(3))


@pytest.mark.parametrize('direction', [0.0, 0.7, 2.0, -2.5])
def test_friction_opposes_sliding_and_saturates_at_mu_times_the_normal_force(direction):
    unit = np.array([math.cos(direction), math.sin(direction)])
    v0 = CONFIG.transition_speed_m_s
    for speed in (1e-9, 0.3 * v0, v0, 3.0 * v0, 100.0 * v0):
        f = force(-0.003, vx=speed * unit[0], vy=speed * unit[1])
        tangential = f[:2]
        limit = CONFIG.friction_coefficient * f[2]
        # Antiparallel to the sliding velocity, never above mu F_n.
        assert np.dot(tangential, unit) < 0.0
        assert abs(unit[0] * tangential[1] - unit[1] * tangential[0]) <= 1e-12 * limit
        magnitude = np.linalg.norm(tangential)
        assert magnitude <= limit * (1.0 + 1e-15)
        assert magnitude == pytest.approx(limit * math.tanh(speed / v0), rel=1e-12)
    assert np.linalg.norm(force(-0.003, vx=100.0 * v0)[:2]) == pytest.approx(
        CONFIG.friction_coefficient * force(-0.003)[2], rel=1e-15)
    # No sliding, no friction.
    assert np.array_equal(force(-0.003)[:2], np.zeros(2))


def test_the_scalar_and_array_forms_agree():
    p, v = np.array([0.1, 0.2, -0.004]), np.array([0.02, -0.03, -0.05])
    assert np.array_equal(np.array(contact_force_components(*p, *v, PARAMS)),
                          contact_force(p, v, PARAMS))


def test_a_nan_input_gives_a_nan_force():
    # A NaN position reaches every component that depends on it; so does a NaN velocity.
    assert np.isnan(force(math.nan)[2]) and np.isnan(force(math.nan, vx=0.1)).all()
    assert np.isnan(force(-0.003, vx=math.nan)[:2]).all()
    assert np.isnan(force(-0.003, vz=math.nan)[2])
    assert np.isnan(force(-0.003, vz=math.nan, vy=0.1)).all()


# ---- points and wrench -------------------------------------------------------

def test_the_points_lie_on_the_sole_scaled_with_the_subject():
    for height in (1.5, 1.741, 1.9):
        anthro = Anthropometry.from_subject(height, 60.0)
        right = CONFIG.foot_points_m(anthro, 'right')
        left = CONFIG.foot_points_m(anthro, 'left')
        assert right.shape == (4, 3) and CONFIG.point_names[0] == 'heel'
        assert np.all(right[:, 2] == -FOOT_HEIGHT * height)
        # Heel HEEL behind the ankle, toe tip FOOT_LENGTH ahead of the heel.
        assert right[0, 0] == pytest.approx(-HEEL * height, rel=1e-12)
        assert right[3, 0] == pytest.approx((FOOT_LENGTH - HEEL) * height, rel=1e-12)
        # The left foot mirrors the right; the fifth metatarsal head is lateral (-y right).
        assert np.array_equal(left, right * np.array([1.0, -1.0, 1.0]))
        assert right[2, 1] < 0.0 < right[1, 1]
    assert foot_link('left') == 'left_foot'
    with pytest.raises(ValueError, match='side'):
        CONFIG.foot_points_m(Anthropometry.from_subject(), 'middle')


def test_foot_wrench_sums_forces_and_their_moments():
    rng = np.random.default_rng(3)
    positions = np.column_stack([rng.uniform(-0.1, 0.2, 4), rng.uniform(-0.05, 0.05, 4),
                                 rng.uniform(-0.006, 0.002, 4)])
    velocities = rng.normal(0.0, 0.05, (4, 3))
    reference = np.array([0.02, 0.01, 0.04])
    forces = np.array([contact_force(p, v, PARAMS) for p, v in zip(positions, velocities)])
    expected = np.concatenate([forces.sum(axis=0),
                               np.cross(positions - reference, forces).sum(axis=0)])
    assert foot_wrench(positions, velocities, PARAMS, reference) == pytest.approx(
        expected, rel=1e-12, abs=1e-12)
    out = np.full(6, np.nan)
    foot_wrench_into(positions, velocities, PARAMS, reference, out)
    assert np.array_equal(out, foot_wrench(positions, velocities, PARAMS, reference))


def test_a_level_foot_at_rest_by_hand():
    # All four points 3 mm deep, at rest: F = 4 k d^1.5 up; moment about the ankle
    # (0.0386 m above the sole) M_x = sum y_i F_i, M_y = -sum x_i F_i.
    anthro = Anthropometry.from_subject()
    local = CONFIG.foot_points_m(anthro, 'right')
    ankle = np.array([0.5, 0.2, FOOT_HEIGHT * anthro.height_m - 0.003])
    positions = local + ankle
    each = 5e5 * 0.003 ** 1.5
    wrench = foot_wrench(positions, np.zeros((4, 3)), PARAMS, ankle)
    assert wrench[:3] == pytest.approx([0.0, 0.0, 4 * each], rel=1e-9)
    assert wrench[3:] == pytest.approx([each * local[:, 1].sum(), -each * local[:, 0].sum(),
                                        0.0], rel=1e-9, abs=1e-12)


def test_the_wrench_from_the_foot_pose_equals_the_one_from_its_points():
    rng = np.random.default_rng(11)
    local = CONFIG.foot_points_m(Anthropometry.from_subject(), 'left')
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0.0, 0.3)
        skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                         [-axis[1], axis[0], 0]])
        rotation = np.eye(3) + math.sin(angle) * skew + (1 - math.cos(angle)) * skew @ skew
        origin = np.array([0.1, -0.2, 0.04 + rng.uniform(-0.01, 0.01)])
        linear, angular = rng.normal(0, 0.1, 3), rng.normal(0, 1.0, 3)
        arms = local @ rotation.T
        positions = origin + arms
        velocities = linear + np.cross(angular, arms)
        out = np.empty(6)
        foot_wrench_from_pose_into(rotation, origin, linear, angular, local, PARAMS, out)
        assert out == pytest.approx(foot_wrench(positions, velocities, PARAMS, origin),
                                    rel=1e-12, abs=1e-12)
        # In the foot's own axes: each of force and moment rotated by R^T.
        in_foot = wrench_in_frame(out, rotation)
        assert in_foot[:3] == pytest.approx(rotation.T @ out[:3], rel=1e-12, abs=1e-12)
        assert in_foot[3:] == pytest.approx(rotation.T @ out[3:], rel=1e-12, abs=1e-12)


# ---- statics ----------------------------------------------------------------

def test_standing_penetration_of_half_the_body_weight_per_foot():
    load = MASS_KG * GRAVITY_M_S2 / 2.0
    even = static_penetration_m(CONFIG, load)
    # (358.07 N / 4 / 5e5)^(2/3) = (1.790325e-4)^(2/3) = 3.1765 mm.
    assert even == pytest.approx(3.1765e-3, rel=1e-4)
    low, high = STANDING_PENETRATION_BAND_M
    assert low <= even <= high
    # The rigid foot loaded through the ankle centre tilts onto its heel, in balance.
    points = CONFIG.foot_points_m(Anthropometry.from_subject(), 'right')
    forces, depth = rigid_foot_loads(CONFIG, points, load)
    assert forces.sum() == pytest.approx(load, rel=1e-12)
    assert abs(forces @ points[:, 0]) < 1e-9 * load and abs(forces @ points[:, 1]) < 1e-9 * load
    assert forces == pytest.approx(5e5 * depth ** 1.5, rel=1e-12)
    assert np.argmax(depth) == CONFIG.point_names.index('heel')
    assert low <= depth.max() <= high
    # Load over the centroid of the points: the even share, all four alike.
    forces, depth = rigid_foot_loads(CONFIG, points, load, points[:, :2].mean(axis=0))
    assert depth == pytest.approx(np.full(4, even), rel=1e-9)


def test_a_load_outside_the_foot_finds_no_rest():
    points = CONFIG.foot_points_m(Anthropometry.from_subject(), 'right')
    with pytest.raises(ValueError, match='centre_of_pressure_m'):
        rigid_foot_loads(CONFIG, points, 300.0, (-0.2, 0.0))


def test_gravity_is_the_body_dynamics_gravity():
    from fes_sim.body.dynamics import GRAVITY_M_S2 as BODY_GRAVITY
    assert GRAVITY_M_S2 == BODY_GRAVITY


# ---- the sub-step rule --------------------------------------------------------

@pytest.mark.parametrize('dt, changes, effective', [
    (1e-3, {}, None),
    (1e-3, {'transition_speed_m_s': 0.01}, None),
    (5e-3, {}, None),
    (1e-3, {}, 0.3),
    (1e-3, {'stiffness_n_per_m_exponent': 5e9, 'damping_s_per_m': 0.0}, None),
])
def test_the_sub_step_rule_is_the_fewest_steps_within_its_limits(dt, changes, effective):
    cfg = replace(CONFIG, **changes)
    n = contact_substeps(dt, cfg, MASS_KG, effective)
    period, friction, normal = contact_time_scales(cfg, MASS_KG, effective)

    def within(steps):
        h = dt / steps
        return (h <= period / STEPS_PER_PERIOD and h <= DECAY_STEP_LIMIT * friction
                and h <= DECAY_STEP_LIMIT * normal)

    assert isinstance(n, int) and n >= 1 and within(n)
    assert n == 1 or not within(n - 1)


def test_the_default_contact_needs_one_step_per_millisecond_and_stiffer_friction_more():
    assert contact_substeps(1e-3, CONFIG, MASS_KG) == 1
    # OpenSim's default transition speed, 0.01 m/s: friction decay 0.196 ms at the peak load.
    assert contact_substeps(1e-3, replace(CONFIG, transition_speed_m_s=0.01), MASS_KG) == 3
    # With each point moving its own share, the decay times do not depend on the mass;
    # the period grows with the penetration, as mass^(1/3) for the exponent 1.5.
    light, heavy = contact_time_scales(CONFIG, 40.0), contact_time_scales(CONFIG, 120.0)
    assert light[1:] == pytest.approx(heavy[1:], rel=1e-12)
    assert heavy[0] / light[0] == pytest.approx(3.0 ** (1.0 / 3.0), rel=1e-12)


def test_the_time_scales_by_hand():
    # Static load (factor 1) per point F = 89.5186 N, d = 3.1765 mm, k_lin = 1.5 F / d
    # = 42271 N/m, m = 9.125 kg: period 2 pi sqrt(m / k_lin) = 92.31 ms; friction
    # m v_0 / (mu F) = v_0 / (mu g) = 6.371 ms; normal m / (1.5 c F) = 1 / (3 g) = 33.98 ms.
    period, friction, normal = contact_time_scales(CONFIG, MASS_KG, load_factor=1.0)
    assert period == pytest.approx(0.09232, rel=1e-3)
    assert friction == pytest.approx(0.05 / (0.8 * 9.81), rel=1e-12)
    assert normal == pytest.approx(1.0 / (3.0 * 9.81), rel=1e-12)


def test_a_foot_turning_on_a_free_ankle_moves_its_points_with_little_mass():
    # About y: I = m (r_y^2 + c_x^2 + c_z^2) = 1.0001 (0.063214^2 + 0.070737^2 + 0.019325^2)
    # = 9.3742e-3 kg m^2, over the sole depth 0.038650^2 and 4 points: 1.5688 kg; about x
    # (r_x = 0.031994): 1.3970e-3 kg m^2, 0.2338 kg.
    anthro = Anthropometry.from_subject()
    pitch = foot_rotation_effective_mass_kg(CONFIG, anthro, 'dorsiflexion')
    roll = foot_rotation_effective_mass_kg(CONFIG, anthro, 'inversion')
    assert pitch == pytest.approx(1.5688, rel=1e-4)
    assert roll == pytest.approx(0.2338, rel=1e-3)
    # Standing (load factor 1) at 1 ms: a free dorsiflexion needs one step, a free
    # inversion four (its friction decay, 0.163 ms, is the fastest time scale).
    assert contact_substeps(1e-3, CONFIG, MASS_KG, pitch, load_factor=1.0) == 1
    assert contact_substeps(1e-3, CONFIG, MASS_KG, roll, load_factor=1.0) == 4
    with pytest.raises(ValueError, match='axis'):
        foot_rotation_effective_mass_kg(CONFIG, anthro, 'flexion')


@pytest.mark.parametrize('kwargs, name', [
    ({'dt': 0.0}, 'dt'), ({'dt': math.nan}, 'dt'), ({'mass_kg': -1.0}, 'mass_kg'),
    ({'effective_mass_kg': 0.0}, 'effective_mass_kg'), ({'load_factor': True}, 'load_factor'),
])
def test_the_sub_step_rule_names_a_bad_argument(kwargs, name):
    args = {'dt': 1e-3, 'config': CONFIG, 'mass_kg': MASS_KG, **kwargs}
    with pytest.raises(ValueError, match=name):
        contact_substeps(**args)


def drop(config, mass_kg, height_m, duration_s, step_s, sliding_m_s=0.0):
    """Drop a point mass on one contact point onto the floor; integrate with RK4.

    Return the states (n, 6) and contact forces (n, 3) after each step.
    """
    params = config.params()
    gravity = np.array([0.0, 0.0, -GRAVITY_M_S2])

    def rate(y):
        f = contact_force(y[:3], y[3:], params)
        return np.concatenate([y[3:], f / mass_kg + gravity]), f

    y = np.array([0.0, 0.0, height_m, sliding_m_s, 0.0, 0.0])
    states, forces = [], []
    for _ in range(int(round(duration_s / step_s))):
        k1, _ = rate(y)
        k2, _ = rate(y + 0.5 * step_s * k1)
        k3, _ = rate(y + 0.5 * step_s * k2)
        k4, _ = rate(y + step_s * k3)
        y = y + step_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        states.append(y)
        forces.append(rate(y)[1])
    return np.array(states), np.array(forces)


def test_a_dropped_point_mass_comes_to_rest_on_its_weight():
    dt = 1e-3
    step = dt / contact_substeps(dt, CONFIG, MASS_KG)
    states, forces = drop(CONFIG, POINT_MASS_KG, 0.02, 1.5, step)
    weight = POINT_MASS_KG * GRAVITY_M_S2
    assert forces[-1, 2] == pytest.approx(weight, rel=0.01)
    # At rest it sinks by the penetration of its share (that of a foot carrying
    # half the body on four points), and stays there.
    rest = static_penetration_m(CONFIG, MASS_KG * GRAVITY_M_S2 / 2.0)
    assert -states[-1, 2] == pytest.approx(rest, rel=0.01)
    assert np.abs(states[-200:, 5]).max() < 1e-4
    # The landing peaks below the load the sub-step rule assumes.
    assert 1.0 < forces[:, 2].max() / weight <= PEAK_LOAD_FACTOR


def sliding_gains(config, step_s):
    """Return the largest gain of sliding speed in one step of a landing, sliding point mass."""
    states, forces = drop(config, POINT_MASS_KG, 0.02, 0.3, step_s, sliding_m_s=0.3)
    gains = np.diff(np.abs(states[:, 3]))
    return gains[forces[1:, 2] > 0.0].max(), states


def test_at_the_sub_step_rule_friction_only_ever_slows_the_sliding():
    # Friction takes speed away; a step beyond the rule (OpenSim's 0.01 m/s with one
    # 1 ms step where the rule asks for three) lets it speed the sliding up.
    stiff = replace(CONFIG, transition_speed_m_s=0.01)
    for cfg in (CONFIG, stiff):
        gain, states = sliding_gains(cfg, 1e-3 / contact_substeps(1e-3, cfg, MASS_KG))
        assert gain <= 0.0 and abs(states[-1, 3]) < 1e-9
    gain, _ = sliding_gains(stiff, 1e-3)
    assert gain > 1e-4


# ---- configuration -----------------------------------------------------------

def test_a_scenario_block_sets_constants_and_points():
    cfg = ContactConfig.from_mapping({
        'stiffness_n_per_m_exponent': 1e6, 'exponent': 1, 'damping_s_per_m': 0,
        'friction_coefficient': 1.0, 'transition_speed_m_s': 0.02,
        'points': {'heel': {'forward_fraction': 0.05, 'lateral_fraction': 0.0},
                   'ball': {'forward_fraction': 0.7, 'lateral_fraction': -0.05},
                   'outer': {'forward_fraction': 0.65, 'lateral_fraction': 0.2}}})
    assert cfg.point_names == ('heel', 'ball', 'outer')
    assert cfg.points[1] == ContactPoint('ball', 0.7, -0.05)
    assert cfg.params().tolist() == [1e6, 1.0, 0.0, 1.0, 0.02]
    assert ContactConfig.from_mapping({}) == CONFIG


@pytest.mark.parametrize('block, message', [
    ({'stifness_n_per_m_exponent': 1e5},
     "contact: unknown key 'stifness_n_per_m_exponent' (did you mean "
     "'stiffness_n_per_m_exponent'?)"),
    ({'friction': 0.5}, "contact: unknown key 'friction' (did you mean 'friction_coefficient'?)"),
    ({'stiffness_n_per_m_exponent': -1.0}, 'contact.stiffness_n_per_m_exponent must be > 0'),
    ({'stiffness_n_per_m_exponent': '1e5'},
     'contact.stiffness_n_per_m_exponent must be a number'),
    ({'exponent': 0.5}, 'contact.exponent must be >= 1'),
    ({'damping_s_per_m': math.inf}, 'contact.damping_s_per_m must be finite'),
    ({'friction_coefficient': True}, 'contact.friction_coefficient must be a number'),
    ({'transition_speed_m_s': 0.0}, 'contact.transition_speed_m_s must be > 0'),
    ({'points': ['heel']}, 'contact.points must be a mapping'),
    ({'points': {}}, 'contact.points: a foot needs at least one contact point'),
    ({'points': {'heel': 0.0}}, 'contact.points.heel must be a mapping'),
    ({'points': {'heel': {'forward_fraction': 0.0}}},
     'contact.points.heel.lateral_fraction missing'),
    ({'points': {'heel': {'forward_fraction': 0.0, 'lateral': 0.0}}},
     "contact.points.heel: unknown key 'lateral' (did you mean 'lateral_fraction'?)"),
    ({'points': {'heel': {'forward_fraction': 1.2, 'lateral_fraction': 0.0}}},
     'contact.points.heel.forward_fraction must be in [0, 1]'),
    ({'points': {'toe': {'forward_fraction': 1.0, 'lateral_fraction': None}}},
     'contact.points.toe.lateral_fraction must be a number'),
])
def test_a_bad_contact_key_is_named(block, message):
    with pytest.raises(ValueError) as err:
        ContactConfig.from_mapping(block)
    assert message in str(err.value)


def test_a_contact_block_that_is_not_a_mapping_is_named():
    with pytest.raises(ValueError, match='contact must be a mapping'):
        ContactConfig.from_mapping([1, 2])
    twice = (ContactPoint('heel', 0.0, 0.0), ContactPoint('heel', 0.5, 0.0))
    with pytest.raises(ValueError, match='names a point twice'):
        ContactConfig(points=twice).validated()
