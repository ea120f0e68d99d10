"""Lower-limb muscle paths: exact moment arms, signs, published magnitudes, symmetry, scaling."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from fes_sim.body import gait2392
from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.geometry import MuscleGeometry
from fes_sim.body.paths.config import read_config
from fes_sim.body.paths.geometry import PathGeometry
from fes_sim.body.paths.kernels import (path_joint_torques, path_kinematics,
                                        path_kinematics_packed)
from fes_sim.body.paths.spline import fmm_spline, spline_at
from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.scenario.path_muscles import (demar_parameters, SEED_F_M_N, SEED_K_M_N_PER_M,
                                           SEED_L_C0_M, TENDON_STRAIN_AT_F_MAX)
from path_reference import reference_kinematics

ROOT = Path(__file__).resolve().parents[2]
# The muscles of the lower-limb file, per side, as ``{side}_{name}``.
MUSCLES = ('vasti', 'rectus_femoris', 'hamstrings', 'biceps_femoris_short',
           'gluteus_maximus', 'iliopsoas', 'gastrocnemius', 'soleus', 'tibialis_anterior')
DEG = math.pi / 180.0
# Ranges of the random postures (rad), within the nominal ranges of motion.
RANGES = {'hip_flexion': (-0.3, 1.8), 'hip_rotation': (-0.5, 0.5), 'hip_adduction': (-0.4, 0.3),
          'knee': (0.0, 2.2), 'ankle_dorsiflexion': (-0.7, 0.3), 'ankle_inversion': (-0.2, 0.5)}


@pytest.fixture(scope='module')
def geometry():
    return PathGeometry.from_yaml()


def j(name):
    return JOINT_NAMES.index(name)


def m(geometry, name):
    return geometry.muscle_names.index(name)


def posture(**angles_deg):
    q = np.zeros(len(JOINT_NAMES))
    for name, value in angles_deg.items():
        q[j(name)] = value * DEG
    return q


def random_postures(n, seed, geometry=None, margin=1e-4):
    """Random leg postures; with a geometry, none within ``margin`` rad of a point's switch."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = np.zeros(len(JOINT_NAMES))
        for side in ('right', 'left'):
            for joint, (low, high) in RANGES.items():
                q[j(f'{side}_{joint}')] = rng.uniform(low, high)
        if geometry is not None and near_switch(geometry, q, margin):
            continue
        out.append(q)
    return out


def near_switch(geometry, q, margin):
    for path in geometry.paths:
        for point in path.points:
            if point.active is not None:
                joint, low, high = point.active
                if min(abs(q[j(joint)] - low), abs(q[j(joint)] - high)) < margin:
                    return True
    return False


def test_the_file_has_nine_muscles_per_leg_with_the_names_checks_use(geometry):
    expected = {f'{side}_{name}' for side in ('right', 'left') for name in MUSCLES}
    assert set(geometry.muscle_names) == expected
    assert len(geometry.muscle_names) == 18


def test_moment_arms_equal_a_central_finite_difference_of_the_length(geometry):
    """Moment arms are -dL/dq exactly: vs (L(q + h) - L(q - h)) / 2h, h = 1e-5 rad, 40 postures.

    Tolerance 1e-7 relative plus 1e-10 m (the difference's truncation error is
    h^2 |d3L/dq3| / 6 ~ 1e-12 m, its rounding error a few ulp(L) / 2h ~ 2e-11 m).
    Postures within 1e-4 rad of a conditional point's switch are skipped
    (L has a kink there).
    """
    h = 1e-5
    legs = [j(f'{side}_{joint}') for side in ('right', 'left') for joint in RANGES]
    worst = 0.0
    for q in random_postures(40, seed=3, geometry=geometry):
        _, _, arms = geometry.kinematics(q)
        for k in legs:
            qp, qm = q.copy(), q.copy()
            qp[k] += h
            qm[k] -= h
            fd = -(geometry.lengths(qp) - geometry.lengths(qm)) / (2.0 * h)
            err = np.abs(arms[:, k] - fd)
            assert np.all(err <= 1e-7 * np.abs(fd) + 1e-10), (JOINT_NAMES[k], err.max())
            worst = max(worst, float(err.max()))
    assert worst < 1e-9


def test_length_rate_is_minus_moment_arms_times_joint_rates(geometry):
    rng = np.random.default_rng(5)
    for q in random_postures(10, seed=4):
        v = rng.uniform(-3.0, 3.0, len(JOINT_NAMES))
        _, rates, arms = geometry.kinematics(q, v)
        np.testing.assert_allclose(rates, -(arms @ v), rtol=1e-12, atol=1e-15)


def test_compiled_kernel_equals_the_python_reference(geometry):
    """The compiled kernel against :func:`reference_kinematics` (homogeneous transforms)."""
    rng = np.random.default_rng(6)
    for q in random_postures(20, seed=7) + [np.zeros(len(JOINT_NAMES))]:
        v = rng.uniform(-2.0, 2.0, len(JOINT_NAMES))
        got = geometry.kinematics(q, v)
        want = reference_kinematics(geometry, q, v)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-14)


def test_muscles_move_only_the_joints_they_cross(geometry):
    crosses = {'vasti': ('knee',), 'rectus_femoris': ('hip', 'knee'),
               'hamstrings': ('hip', 'knee'), 'biceps_femoris_short': ('knee',),
               'gluteus_maximus': ('hip',), 'iliopsoas': ('hip',),
               'gastrocnemius': ('knee', 'ankle'), 'soleus': ('ankle',),
               'tibialis_anterior': ('ankle',)}
    for q in random_postures(5, seed=8):
        _, _, arms = geometry.kinematics(q)
        for side in ('right', 'left'):
            for name, joints in crosses.items():
                row = arms[m(geometry, f'{side}_{name}')]
                for k, joint in enumerate(JOINT_NAMES):
                    crossed = joint.startswith(side) and joint.split('_')[1] in joints
                    if not crossed:
                        assert abs(row[k]) < 1e-12, (side, name, joint, row[k])


@pytest.mark.parametrize('side', ['right', 'left'])
def test_signs_of_the_moment_arms(geometry, side):
    """Flexion-positive hip and knee, dorsiflexion-positive ankle (fes_sim.body.urdf).

    Vasti extend the knee; rectus femoris flexes the hip and extends the
    knee; hamstrings extend the hip and flex the knee; the short head of the
    biceps flexes the knee; gluteus maximus extends the hip; iliopsoas flexes
    it; gastrocnemius flexes the knee and plantar flexes; soleus plantar
    flexes only; tibialis anterior dorsiflexes. Over knee 0-100 deg, hip
    0-60 deg, ankle -30 to +15 deg (the hip range of the iliopsoas and
    gluteus maximus is limited to where their source paths keep their
    action).
    """
    hip, knee, ankle = j(f'{side}_hip_flexion'), j(f'{side}_knee'), j(f'{side}_ankle_dorsiflexion')
    for hip_deg in (0, 30, 60):
        for knee_deg in (0, 20, 45, 70, 100):
            for ankle_deg in (-30, 0, 15):
                q = posture(**{JOINT_NAMES[hip]: hip_deg, JOINT_NAMES[knee]: knee_deg,
                               JOINT_NAMES[ankle]: ankle_deg})
                _, _, r = geometry.kinematics(q)

                def arm(name, joint):
                    return r[m(geometry, f'{side}_{name}'), joint]
                assert arm('vasti', knee) < 0.0
                assert arm('rectus_femoris', hip) > 0.0 and arm('rectus_femoris', knee) < 0.0
                assert arm('hamstrings', hip) < 0.0 and arm('hamstrings', knee) > 0.0
                assert arm('biceps_femoris_short', knee) > 0.0
                assert arm('gluteus_maximus', hip) < 0.0
                assert arm('iliopsoas', hip) > 0.0
                assert arm('gastrocnemius', knee) > 0.0 and arm('gastrocnemius', ankle) < 0.0
                assert arm('soleus', ankle) < 0.0 and abs(arm('soleus', knee)) < 1e-12
                assert arm('tibialis_anterior', ankle) > 0.0


def knee_curve(geometry, name, degrees):
    """Signed knee moment arm r (m) of a right-leg muscle at knee flexion ``degrees``."""
    knee = j('right_knee')
    return np.array([geometry.kinematics(posture(right_knee=d))[2][m(geometry, name), knee]
                     for d in degrees])


def test_vasti_knee_moment_arm_peaks_early_in_flexion_at_about_4_to_5_cm(geometry):
    """Knee-extension moment arm of the vasti vs knee flexion (standing hip).

    Published: the patellar-tendon / quadriceps moment arm peaks near 20-45
    deg flexion [Herzog & Read 1993, J Anat 182:213, as summarised in the
    reference notes] and lies near 4-5 cm; in vivo the effective quadriceps
    moment arm falls from 47.1 mm at 10 deg to 31.5 mm at 50 deg (males,
    dynamic MRI; PMC4662057). Ours (scaled gait2392): peak 48.1 mm at 19
    deg; 45.0 mm at 10 deg (error -2.1 mm), 40.5 mm at 50 deg (error +9.0
    mm: the source model, fitted to cadaver data, keeps a larger arm in mid
    flexion than that in vivo study). Tolerance: peak between 10 and 45 deg,
    peak 40-50 mm; 10 deg within 5 mm of 47.1 mm; 50 deg within 10 mm of 31.5 mm.
    """
    degrees = np.arange(0, 121, 5)
    arm = -knee_curve(geometry, 'right_vasti', degrees)
    peak = degrees[int(np.argmax(arm))]
    assert 10 <= peak <= 45
    assert 0.040 <= arm.max() <= 0.050
    at = dict(zip(degrees.tolist(), arm))
    assert abs(-knee_curve(geometry, 'right_vasti', [10])[0] - 0.0471) < 0.005
    assert abs(at[50] - 0.0315) < 0.010
    assert at[90] < at[45] < arm.max()


def test_hamstrings_knee_moment_arm_grows_with_flexion_to_mid_range(geometry):
    """Knee-flexion moment arm of the hamstrings (semimembranosus path) vs flexion.

    Published: hamstring moment arms grow with knee flexion from extension to
    about 50 deg [Herzog & Read 1993, J Anat 182:213]; semimembranosus 20-40
    mm (typical values compiled from Spoor & van Leeuwen 1992, J Biomech
    25:201, secondary source). Ours: 31.6 mm at 0 deg, 40.1 mm at 50 deg,
    within 20-41 mm from 0 to 60 deg; one dip of 0.03 mm at 32 deg, where the
    source's condyle via point leaves the path. Tolerance: +8 mm or more from
    0 to 50 deg, no 5-deg step falling by more than 0.5 mm; 20-41 mm over 0-60 deg.
    """
    degrees = np.arange(0, 51, 5)
    arm = knee_curve(geometry, 'right_hamstrings', degrees)
    assert arm[-1] - arm[0] > 0.008
    assert np.all(np.diff(arm) > -0.0005)
    mid = knee_curve(geometry, 'right_hamstrings', np.arange(0, 61, 5))
    assert np.all((mid > 0.020) & (mid < 0.041))


def ankle_arm(geometry, name, ankle_deg, knee_deg=0.0):
    q = posture(right_ankle_dorsiflexion=ankle_deg, right_knee=knee_deg)
    return geometry.kinematics(q)[2][m(geometry, name), j('right_ankle_dorsiflexion')]


def test_triceps_surae_ankle_moment_arm_is_about_4_to_5_cm(geometry):
    """Plantar-flexion moment arm of gastrocnemius and soleus at the neutral ankle.

    Published (Achilles tendon, at rest): 4.3-5.6 cm (Maganaris et al. 2000,
    Eur J Appl Physiol 83:363, MRI centre of rotation and tendon excursion);
    34.6-36.9 mm (Manal et al. 2013, Physiol Rep 1:e00139, ultrasound);
    survey 36-57 mm (Manal 2013 Table 2). Ours: gastrocnemius 48.5 mm,
    soleus 46.8 mm at 0 deg, inside Maganaris's range (errors vs its
    mid-range 49.5 mm: -1.0 and -2.7 mm). Tolerance: 43-56 mm at 0 deg.
    """
    for name in ('right_gastrocnemius', 'right_soleus'):
        assert 0.043 <= -ankle_arm(geometry, name, 0.0) <= 0.056


def test_tibialis_anterior_moment_arm_falls_from_dorsiflexion_to_plantar_flexion(geometry):
    """Dorsiflexion moment arm of tibialis anterior vs ankle angle.

    Published (at rest): from about 4.5 cm in dorsiflexion to about 2.9 cm in
    plantar flexion (Maganaris et al. 2000, J Biomech 33:375; their range
    15 deg dorsiflexion to 30 deg plantar flexion). Ours: 48.2 mm at +15 deg
    (error +3.2 mm), 38.1 mm at -30 deg (error +9.1 mm; the source model's
    arm is larger in plantar flexion). Tolerance: falls monotonically over
    +15 to -30 deg; within 5 mm at +15 deg, 10 mm at -30 deg.
    """
    angles = np.arange(15, -31, -5)
    arm = np.array([ankle_arm(geometry, 'right_tibialis_anterior', a) for a in angles])
    assert np.all(np.diff(arm) < 0.0)
    assert abs(arm[0] - 0.045) < 0.005
    assert abs(arm[-1] - 0.029) < 0.010


def test_gastrocnemius_shortens_with_knee_flexion_and_soleus_does_not(geometry):
    """Gastrocnemius is bi-articular: knee flexion shortens it; soleus length ignores the knee."""
    gas, sol = m(geometry, 'right_gastrocnemius'), m(geometry, 'right_soleus')
    l0 = geometry.lengths(posture())
    l90 = geometry.lengths(posture(right_knee=90))
    assert l0[gas] - l90[gas] > 0.02
    assert abs(l0[sol] - l90[sol]) < 1e-12


def test_left_leg_is_the_mirror_image_of_the_right(geometry):
    """Same anatomical angles on both legs (mirrored axes) give the same lengths and arms."""
    for q in random_postures(10, seed=9):
        for joint in RANGES:
            q[j(f'left_{joint}')] = q[j(f'right_{joint}')]
        lengths, _, arms = geometry.kinematics(q)
        for name in MUSCLES:
            r, le = m(geometry, f'right_{name}'), m(geometry, f'left_{name}')
            assert lengths[r] == pytest.approx(lengths[le], rel=1e-12)
            for joint in RANGES:
                assert arms[r, j(f'right_{joint}')] == pytest.approx(
                    arms[le, j(f'left_{joint}')], rel=1e-10, abs=1e-14)


def test_points_mirror_across_the_sagittal_plane(geometry):
    """Every left point is its right counterpart with y negated, in its segment frame."""
    for name in MUSCLES:
        right = geometry.paths[m(geometry, f'right_{name}')]
        left = geometry.paths[m(geometry, f'left_{name}')]
        for pr, pl in zip(right.points, left.points):
            assert pl.segment == pr.segment.replace('right_', 'left_')
            x, y, z = pr.position_m
            assert pl.position_m == pytest.approx((x, -y, z), abs=1e-15)
            if pr.moving is not None:
                q = posture(right_knee=40, left_knee=40)
                pos_r, _ = pr.location(q)
                pos_l, _ = pl.location(q)
                np.testing.assert_allclose(pos_l, pos_r * [1.0, -1.0, 1.0], atol=1e-15)


def test_conditional_points_switch_where_the_source_says(geometry):
    """Vasti condyle via point: on the path beyond 69.3 deg of flexion (gait2392: -1.21004 rad)."""
    vasti = geometry.paths[m(geometry, 'right_vasti')]
    condyle = vasti.points[2]
    assert condyle.active[0] == 'right_knee'
    assert condyle.active[1] == pytest.approx(1.21004)
    assert not condyle.is_active(posture(right_knee=60))
    assert condyle.is_active(posture(right_knee=80))
    # The length jumps by less than 0.2 mm (8e-5 m; the point lies next to the path there).
    k = condyle.active[1]
    q_lo, q_hi = posture(), posture()
    q_lo[j('right_knee')] = k - 1e-9
    q_hi[j('right_knee')] = k + 1e-9
    assert abs(geometry.lengths(q_lo)[0] - geometry.lengths(q_hi)[0]) < 2e-4


def test_fmm_spline_interpolates_and_reproduces_a_cubic():
    x = np.array([0.0, 0.5, 1.2, 2.0, 3.1, 4.0])
    y = 1.0 - 2.0 * x + 0.5 * x ** 2 - 0.1 * x ** 3
    b, c, d = fmm_spline(x, y)
    for t in np.linspace(0.0, 4.0, 41):
        value, slope = spline_at(x, y, b, c, d, 0, len(x), t)
        assert value == pytest.approx(1.0 - 2.0 * t + 0.5 * t ** 2 - 0.1 * t ** 3, abs=1e-12)
        assert slope == pytest.approx(-2.0 + t - 0.3 * t ** 2, abs=1e-11)
    # Beyond the knots: the line of the end slope.
    value, slope = spline_at(x, y, b, c, d, 0, len(x), 5.0)
    assert slope == pytest.approx(b[-1])
    assert value == pytest.approx(y[-1] + b[-1])


def test_packed_call_equals_the_tuple_call(geometry):
    n = len(geometry.muscle_names)
    rng = np.random.default_rng(11)
    for q in random_postures(5, seed=10):
        v = rng.uniform(-2.0, 2.0, len(JOINT_NAMES))
        a = np.empty(n), np.empty(n), np.zeros((n, len(JOINT_NAMES)))
        b = np.empty(n), np.empty(n), np.zeros((n, len(JOINT_NAMES)))
        assert path_kinematics(q, v, geometry.arrays, *a) == 0
        assert path_kinematics_packed(q, v, *geometry.packed, *b) == 0
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_compiled_torques_are_the_transposed_moment_arms_times_forces(geometry):
    q = posture(right_knee=40, right_hip_flexion=30, left_ankle_dorsiflexion=-10)
    forces = np.linspace(100.0, 1800.0, len(geometry.muscle_names))
    columns = np.arange(len(JOINT_NAMES), dtype=np.int64)
    free, held = columns[::2].copy(), columns[1::2].copy()
    tau_free, tau_held = np.empty(len(free)), np.empty(len(held))
    assert path_joint_torques(*geometry.packed, forces, q, free, held, tau_free, tau_held) == 0
    tau = geometry.joint_torques(forces, q)
    np.testing.assert_allclose(tau_free, tau[free], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tau_held, tau[held], rtol=1e-12, atol=1e-12)
    # Vasti alone extend the knee: negative (flexion-positive) knee torque.
    only_vasti = np.zeros(len(geometry.muscle_names))
    only_vasti[m(geometry, 'right_vasti')] = 1000.0
    assert geometry.joint_torques(only_vasti, q)[j('right_knee')] < -30.0


def test_strains_are_zero_standing_and_follow_the_knee(geometry):
    eps, deps = geometry.strains(np.zeros(len(JOINT_NAMES)))
    assert np.all(np.abs(eps) < 1e-15) and np.all(deps == 0.0)
    v = np.zeros(len(JOINT_NAMES))
    v[j('right_knee')] = 1.0
    eps, deps = geometry.strains(posture(right_knee=60), v)
    vasti, hams = m(geometry, 'right_vasti'), m(geometry, 'right_hamstrings')
    assert eps[vasti] > 0.05 and deps[vasti] > 0.0     # knee flexion stretches the vasti
    assert eps[hams] < 0.0 and deps[hams] < 0.0
    with pytest.raises(ValueError, match='rest_lengths_m'):
        geometry.strains(np.zeros(len(JOINT_NAMES)), rest_lengths_m=np.zeros(3))


def test_kernel_writes_in_place_and_reports_ok(geometry):
    n = len(geometry.muscle_names)
    lengths, rates, arms = np.empty(n), np.empty(n), np.zeros((n, len(JOINT_NAMES)))
    status = path_kinematics(np.zeros(len(JOINT_NAMES)), np.zeros(len(JOINT_NAMES)),
                             geometry.arrays, lengths, rates, arms)
    assert status == 0
    np.testing.assert_array_equal(lengths, geometry.lengths(np.zeros(len(JOINT_NAMES))))


def test_properties_are_the_source_values_and_forces_sum_the_heads(geometry):
    """gait2392_thelen2003muscle.osim: max_isometric_force, optimal_fiber_length, tendon_slack."""
    props = {p.name: p for p in geometry.properties}
    vasti = props['right_vasti']
    assert vasti.heads_n == {'vas_lat_r': 1871.0, 'vas_med_r': 1294.0, 'vas_int_r': 1365.0}
    assert vasti.max_isometric_force_n == 4530.0
    assert (vasti.optimal_fibre_length_m, vasti.tendon_slack_length_m) == (0.084, 0.157)
    assert props['right_soleus'].max_isometric_force_n == 3549.0
    for p in geometry.properties:
        assert p.max_isometric_force_n == pytest.approx(sum(p.heads_n.values()))
        assert max(p.heads_n, key=p.heads_n.get) == p.path_of


def test_scaling_follows_mass_and_path_length(geometry):
    """Forces ~ (M / 75.1646 kg)^(2/3); fibre and tendon lengths ~ path length ratio."""
    heavy = PathGeometry.from_yaml(anthropometry=Anthropometry.from_subject(1.741, 2 * 75.1646))
    p_heavy = heavy.scaled_properties()
    for p, s in zip(heavy.properties, p_heavy):
        assert s.max_isometric_force_n == pytest.approx(p.max_isometric_force_n * 2 ** (2 / 3))
    tall = PathGeometry.from_yaml(anthropometry=Anthropometry.from_subject(1.9, 75.1646))
    for base, t in zip(geometry.scaled_properties(), tall.scaled_properties()):
        assert t.max_isometric_force_n == pytest.approx(base.max_isometric_force_n / 0.98070789,
                                                        rel=1e-6)
        assert t.length_scale > base.length_scale
        assert t.optimal_fibre_length_m / t.tendon_slack_length_m == pytest.approx(
            base.optimal_fibre_length_m / base.tendon_slack_length_m)
    # On the source model's own leg lengths the length scale is 1.
    for s in geometry.unscaled().scaled_properties():
        assert s.length_scale == pytest.approx(1.0, abs=1e-12)


def test_demar_rule_keeps_the_seed_quadriceps_ratio_and_the_tendon_strain(geometry):
    for s, p in zip(geometry.scaled_properties(), geometry.properties):
        d = demar_parameters(s)
        assert d.f_m == s.max_isometric_force_n
        assert d.l_c0 == s.optimal_fibre_length_m
        assert s.pennation_at_optimal_rad == p.pennation_at_optimal_rad
        assert d.l0 == pytest.approx(s.optimal_fibre_length_m * math.cos(
            p.pennation_at_optimal_rad) + s.tendon_slack_length_m)
        assert d.k_m * d.l_c0 / d.f_m == pytest.approx(SEED_K_M_N_PER_M * SEED_L_C0_M / SEED_F_M_N)
        # The series element stretches by 3.3 % of the tendon slack length at f_m.
        assert d.f_m / d.k_s == pytest.approx(TENDON_STRAIN_AT_F_MAX * s.tendon_slack_length_m)
        # eq. 4's denominator (k_s + k_c) l_c0 - F_c stays > 0 up to F_c = f_m, as for the seed.
        assert d.k_s * d.l_c0 > d.f_m
        assert set(d.overrides()) == {'f_m', 'k_m', 'k_s', 'l_c0', 'l0', 'h_max_s'}


def test_the_seed_muscles_file_is_unchanged():
    """config/muscles.yaml keeps the seed's four muscles and numbers (seed Table 1)."""
    seed = MuscleGeometry.from_yaml(ROOT / 'config' / 'muscles.yaml')
    assert set(seed.muscle_names) == {'right_quadriceps', 'right_hamstrings',
                                      'left_quadriceps', 'left_hamstrings'}
    assert np.all(seed.rest_length_m == 0.492)


def bad(config, edit):
    out = copy.deepcopy(config)
    edit(out)
    return out


@pytest.mark.parametrize('edit, field', [
    (lambda c: c['muscles']['right_vasti'].pop('points'), 'muscles.right_vasti.points'),
    (lambda c: c['muscles']['right_vasti']['points'][0].update(body='ulna'),
     'muscles.right_vasti.points[0].body'),
    (lambda c: c['muscles']['right_soleus'].update(max_isometric_force_n=-1.0),
     'muscles.right_soleus.max_isometric_force_n'),
    (lambda c: c['muscles']['right_soleus'].update(max_isometric_force_n=3000.0),
     'muscles.right_soleus.max_isometric_force_n'),
    (lambda c: c['muscles']['right_vasti']['points'][0].update(location_m=[0.0, 'a', 0.0]),
     'muscles.right_vasti.points[0].location_m[1]'),
    (lambda c: c['muscles']['right_vasti']['points'][4]['x'].update(knots=[1.0, 0.0]),
     'muscles.right_vasti.points[4].x'),
    (lambda c: c['muscles'].update(left_vasti={'mirror_of': 'right_tendon'}),
     'muscles.left_vasti.mirror_of'),
    (lambda c: c['source'].update(mass_kg=0.0), 'source.mass_kg'),
    (lambda c: c['muscles'].update(middle_vasti=c['muscles']['right_vasti']),
     'muscles.middle_vasti'),
])
def test_bad_configuration_names_the_field(edit, field):
    config = read_config()
    with pytest.raises(ValueError, match=field.replace('[', r'\[').replace(']', r'\]')):
        PathGeometry.from_config(bad(config, edit))


def test_bad_joint_vector_names_the_argument(geometry):
    with pytest.raises(ValueError, match='q must have shape'):
        geometry.kinematics(np.zeros(12))
    with pytest.raises(ValueError, match='v must have shape'):
        geometry.kinematics(np.zeros(len(JOINT_NAMES)), np.zeros(3))
    with pytest.raises(ValueError, match='forces_n must have shape'):
        geometry.joint_torques(np.zeros(3), np.zeros(len(JOINT_NAMES)))
    with pytest.raises(ValueError, match='force_mass_exponent'):
        geometry.scaled_properties(force_mass_exponent=2.0)
    q = np.zeros(len(JOINT_NAMES))
    q[3] = math.nan
    with pytest.raises(ValueError, match='q must be finite'):
        geometry.kinematics(q)


def test_config_file_parses_as_plain_yaml():
    data = yaml.safe_load((ROOT / 'config' / 'lower_limb.yaml').read_text(encoding='utf-8'))
    assert set(data) == {'source', 'muscles'}


@pytest.mark.parametrize('name', ['right_vasti', 'right_rectus_femoris', 'right_hamstrings',
                                  'right_biceps_femoris_short', 'right_gastrocnemius'])
def test_unscaled_paths_reproduce_the_source_model_over_the_knee_range(geometry, name):
    """On the source's own leg lengths, lengths and knee moment arms are gait2392's.

    The frame mapping, the knee translation and the moving and conditional
    points checked against the source kinematics written out in the source
    frames (:mod:`fes_sim.body.gait2392`; hip and ankle at 0, where Human
    36's ankle axes do not matter).
    Knee moment arm of the source: dL/dtheta by a central difference.
    """
    config = read_config()
    unscaled = geometry.unscaled()
    row = m(unscaled, name)
    h = 1e-6
    for deg in range(0, 121, 7):
        theta = -deg * DEG
        lengths, _, arms = unscaled.kinematics(posture(right_knee=deg))
        source = gait2392.muscle_length(config, name, theta)
        assert lengths[row] == pytest.approx(source, abs=1e-12)
        if near_switch(unscaled, posture(right_knee=deg), 1e-4):
            continue
        # Ours: r = -dL/dq with q = -theta, so r = dL/dtheta.
        slope = (gait2392.muscle_length(config, name, theta + h)
                 - gait2392.muscle_length(config, name, theta - h)) / (2.0 * h)
        assert arms[row, j('right_knee')] == pytest.approx(slope, abs=1e-9)


def test_source_moment_arm_is_the_central_difference_of_the_source_length():
    """gait2392.moment_arm: r = -dL/dq in fes_sim's angles (knee flexion, dorsiflexion)."""
    config = read_config()
    h = 1e-4
    for deg in (10.0, 50.0, 100.0):
        q = deg * DEG
        fd = (gait2392.muscle_length(config, 'right_vasti', -(q + h))
              - gait2392.muscle_length(config, 'right_vasti', -(q - h))) / (2.0 * h)
        assert gait2392.moment_arm(config, 'right_vasti', 'knee', q) == pytest.approx(
            -fd, abs=1e-8)
    for deg in (-30.0, 0.0, 15.0):
        q = deg * DEG
        fd = (gait2392.muscle_length(config, 'right_soleus', 0.0, q + h)
              - gait2392.muscle_length(config, 'right_soleus', 0.0, q - h)) / (2.0 * h)
        assert gait2392.moment_arm(config, 'right_soleus', 'ankle_dorsiflexion', q) == \
            pytest.approx(-fd, abs=1e-8)
    # At a conditional point's switch (hamstrings: knee_angle -0.558505 rad) the difference
    # is one-sided, on the side away from the switch: finite, and of the active side's arm.
    at = 0.558505
    r = gait2392.moment_arm(config, 'right_hamstrings', 'knee', at + 1e-7)
    assert r == pytest.approx(gait2392.moment_arm(config, 'right_hamstrings', 'knee', at + 1e-5),
                              abs=1e-6)
    assert 0.02 < r < 0.05


def test_source_ankle_about_the_tibia_z_axis_is_ours():
    """With gait2392's ankle axis replaced by the tibia's z axis, the source lengths are ours.

    Human 36's dorsiflexion axis maps to the source tibia's z axis, so on
    the source's leg lengths the whole ankle difference between fes_sim and
    gait2392 is the ankle axis (1e-12 m, knee and ankle turned together).
    """
    config = copy.deepcopy(read_config())
    config['source']['ankle_axis'] = [0.0, 0.0, 1.0]
    unscaled = PathGeometry.from_config(config).unscaled()
    for name in ('right_gastrocnemius', 'right_soleus', 'right_tibialis_anterior'):
        for ankle_deg, knee_deg in ((15, 0), (0, 30), (-30, 0), (-10, 60), (20, 100)):
            q = posture(right_ankle_dorsiflexion=ankle_deg, right_knee=knee_deg)
            ours = unscaled.lengths(q)[m(unscaled, name)]
            source = gait2392.muscle_length(config, name, -knee_deg * DEG, ankle_deg * DEG)
            assert ours == pytest.approx(source, abs=1e-12), (name, ankle_deg, knee_deg)


@pytest.mark.parametrize('name, source_mm, ours_mm', [
    ('right_soleus', (-40.0, -45.3, -47.6), (-40.6, -46.4, -49.5)),
    ('right_tibialis_anterior', (43.5, 42.0, 34.4), (47.7, 46.0, 37.8)),
    ('right_gastrocnemius', (-42.1, -46.3, -45.6), (-43.2, -48.0, -48.3)),
])
def test_ankle_moment_arms_about_gait2392s_axis_are_the_documented_ones(geometry, name,
                                                                        source_mm, ours_mm):
    """docs/lower_limb.md "Frames and scaling": +15 / 0 / -30 deg, source's leg lengths (mm)."""
    config = read_config()
    unscaled = geometry.unscaled()
    for deg, want_source, want_ours in zip((15.0, 0.0, -30.0), source_mm, ours_mm):
        source = gait2392.moment_arm(config, name, 'ankle_dorsiflexion', deg * DEG)
        ours = ankle_arm(unscaled, name, deg)
        assert 1e3 * source == pytest.approx(want_source, abs=0.05)
        assert 1e3 * ours == pytest.approx(want_ours, abs=0.05)


def test_source_reference_names_bad_input():
    config = read_config()
    with pytest.raises(ValueError, match='joint'):
        gait2392.moment_arm(config, 'right_vasti', 'hip_flexion', 0.0)
    with pytest.raises(ValueError, match='right_tendon'):
        gait2392.muscle_length(config, 'right_tendon')
    with pytest.raises(ValueError, match='left_vasti'):
        gait2392.muscle_length(config, 'left_vasti')
    with pytest.raises(ValueError, match='knee_angle_rad'):
        gait2392.muscle_length(config, 'right_vasti', math.nan)
    with pytest.raises(ValueError, match='step_rad'):
        gait2392.moment_arm(config, 'right_vasti', 'knee', 0.0, step_rad=0.0)
    no_axis = copy.deepcopy(config)
    del no_axis['source']['ankle_axis']
    with pytest.raises(ValueError, match='source.ankle_axis'):
        gait2392.muscle_length(no_axis, 'right_soleus')
    for value in ([0.0, 0.0], [0.0, 0.0, 0.0], ['a', 0.0, 1.0]):
        no_axis['source']['ankle_axis'] = value
        with pytest.raises(ValueError, match='source.ankle_axis'):
            gait2392.muscle_length(no_axis, 'right_soleus')
