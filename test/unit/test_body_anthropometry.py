"""Anthropometry and URDF of the Human 36 body: masses, de Leva fractions, joint names."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from fes_sim.body import anthropometry as an
from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.urdf import human36_urdf, JOINT_NAMES, JOINT_SPECS, write_urdf


@pytest.mark.parametrize('height, mass', [(1.741, 73.0), (1.60, 52.3), (1.95, 101.7)])
def test_total_mass_equals_subject_mass(height, mass):
    anthro = Anthropometry.from_subject(height, mass)
    assert abs(anthro.total_mass_kg() - mass) < 1e-9
    model = pin.buildModelFromXML(human36_urdf(anthro))
    assert abs(sum(inertia.mass for inertia in model.inertias) - mass) < 1e-9


def test_mass_fractions_sum_to_one():
    assert an.mass_fraction_sum() == pytest.approx(1.0, abs=1e-12)


def test_stature_chain_sums_to_height():
    assert math.fsum(an.LENGTH_FRACTIONS[k] for k in an.STATURE_CHAIN) == pytest.approx(1.0)


# Hand-copied from de Leva 1996 Table 4 (male), as HuMAnS Human 36 transcribes it
# (sbarthelemy/arboris-python arboris/robots/human36.py): (segment, mass fraction,
# COM fraction from proximal joint, length fraction of H, gyration fractions about
# (x, y, z)).
DE_LEVA = [
    ('right_shank', 0.0433, 0.4459, 0.2493, (0.255, 0.249, 0.103)),
    ('left_shank', 0.0433, 0.4459, 0.2493, (0.255, 0.249, 0.103)),
    ('right_thigh', 0.1416, 0.4095, 0.2425, (0.329, 0.329, 0.149)),
    ('right_upper_arm', 0.0271, 0.5772, 0.1618, (0.285, 0.269, 0.158)),
    ('right_forearm', 0.0162, 0.4574, 0.1544, (0.276, 0.265, 0.121)),
]


@pytest.mark.parametrize('name, mass_f, com_f, length_f, gyr_f', DE_LEVA)
def test_long_segments_match_de_leva(name, mass_f, com_f, length_f, gyr_f):
    h, m = 1.741, 73.0
    seg = Anthropometry.from_subject(h, m).segment(name)
    length = length_f * h
    assert seg.mass_kg == pytest.approx(mass_f * m, rel=1e-12)
    assert seg.length_m == pytest.approx(length, rel=1e-12)
    assert seg.com_m == pytest.approx((0.0, 0.0, -com_f * length), abs=1e-12)
    expected = tuple(mass_f * m * (g * length) ** 2 for g in gyr_f)
    assert seg.inertia_kg_m2 == pytest.approx(expected, rel=1e-12)


def test_foot_matches_de_leva():
    h, m = 1.741, 73.0
    foot = Anthropometry.from_subject(h, m).segment('right_foot')
    assert foot.mass_kg == pytest.approx(0.0137 * m)
    assert foot.length_m == pytest.approx(0.1482 * h)
    # COM 0.4415 of the foot length from the heel, the heel 0.0248 H behind the ankle.
    assert foot.com_m[0] == pytest.approx(0.4415 * 0.1482 * h - 0.0248 * h)
    assert foot.joint_origin_m == pytest.approx((0.0, 0.0, -0.2493 * h))


def test_urdf_inertias_round_trip_through_pinocchio():
    anthro = Anthropometry.from_subject()
    model = pin.buildModelFromXML(human36_urdf(anthro))
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    # The knee joint carries the shank alone (the ankle chain starts below it).
    shank = anthro.segment('right_shank')
    inertia = model.inertias[model.getJointId('right_knee')]
    assert inertia.mass == pytest.approx(shank.mass_kg)
    assert np.allclose(inertia.lever, shank.com_m)
    assert np.allclose(np.diag(inertia.inertia), shank.inertia_kg_m2)
    # Whole-body COM from Pinocchio equals the mass-weighted segment COMs (with a
    # free flyer, so that the pelvis is a moving body that centerOfMass counts).
    floating = pin.buildModelFromXML(human36_urdf(anthro), pin.JointModelFreeFlyer())
    assert pin.computeTotalMass(floating) == pytest.approx(anthro.mass_kg, abs=1e-9)
    com = pin.centerOfMass(floating, floating.createData(), pin.neutral(floating))
    origin = {}
    total = np.zeros(3)
    for seg in anthro.segments:
        origin[seg.name] = (origin[seg.parent] if seg.parent else np.zeros(3)) + np.array(
            seg.joint_origin_m)
        total += seg.mass_kg * (origin[seg.name] + np.array(seg.com_m))
    assert np.allclose(com, total / anthro.mass_kg, atol=1e-12)


def test_urdf_has_the_36_documented_joints():
    model = pin.buildModelFromXML(human36_urdf())
    assert model.nq == 36 and model.nv == 36
    assert sorted(model.names[1:]) == sorted(JOINT_NAMES)
    assert 'right_knee' in JOINT_NAMES and 'left_knee' in JOINT_NAMES
    # Every name in the docstring table is a joint, and every joint is in it.
    from fes_sim.body import urdf
    table = {line.split()[0] for line in urdf.__doc__.splitlines()
             if line.strip() and line.split()[0] in JOINT_NAMES}
    assert table == set(JOINT_NAMES)


def test_urdf_is_valid_xml_with_limits_and_visuals(tmp_path):
    path = write_urdf(tmp_path / 'human36.urdf')
    root = ET.parse(path).getroot()
    joints = root.findall('joint')
    assert len(joints) == 36
    assert all(j.get('type') == 'revolute' and j.find('limit') is not None for j in joints)
    links = {link.get('name'): link for link in root.findall('link')}
    assert links['right_shank'].find('visual') is not None
    assert links['pelvis'].find('inertial') is not None
    assert links['right_hip_flexion_link'].find('inertial') is None   # massless chain link
    specs = {s.name: s for s in JOINT_SPECS}
    for j in joints:
        lower, upper = float(j.find('limit').get('lower')), float(j.find('limit').get('upper'))
        assert lower < upper
        assert (lower, upper) == pytest.approx((specs[j.get('name')].lower_rad,
                                                specs[j.get('name')].upper_rad))


def _frame_position(model, data, q, name):
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(name)].translation.copy()


def test_standing_posture_is_rep103_and_knee_flexion_swings_shank_back():
    anthro = Anthropometry.from_subject()
    model = pin.buildModelFromXML(human36_urdf(anthro))
    data = model.createData()
    q = pin.neutral(model)
    h = anthro.height_m
    ankle = _frame_position(model, data, q, 'right_foot')
    assert ankle == pytest.approx((0.0, -0.0501 * h, -(0.2425 + 0.2493) * h))   # right is -y
    head = _frame_position(model, data, q, 'head')
    assert head[2] > 0.0   # z up
    q[model.joints[model.getJointId('right_knee')].idx_q] = 0.5
    flexed = _frame_position(model, data, q, 'right_foot')
    assert flexed[0] < -0.1   # ankle moved backwards (x is forward)
    q = pin.neutral(model)
    q[model.joints[model.getJointId('right_hip_flexion')].idx_q] = 0.5
    assert _frame_position(model, data, q, 'right_shank')[0] > 0.1   # knee moved forward
    q = pin.neutral(model)
    q[model.joints[model.getJointId('right_ankle_dorsiflexion')].idx_q] = 0.3
    pin.framesForwardKinematics(model, data, q)
    toe_dir = data.oMf[model.getFrameId('right_foot')].rotation[:, 0]
    assert toe_dir[2] > 0.2   # toes up


@pytest.mark.parametrize('field, height, mass', [('height_m', -1.0, 73.0),
                                                 ('mass_kg', 1.7, -5.0),
                                                 ('mass_kg', 1.7, math.nan),
                                                 ('height_m', math.inf, 70.0),
                                                 ('mass_kg', 1.7, 'heavy')])
def test_invalid_subject_names_the_field(field, height, mass):
    with pytest.raises(ValueError, match=field):
        Anthropometry.from_subject(height, mass)


def test_unknown_segment_is_named():
    with pytest.raises(ValueError, match='tail'):
        Anthropometry.from_subject().segment('tail')
