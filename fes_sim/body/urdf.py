"""URDF of the Human 36 body, for Pinocchio, RViz and Foxglove.

The root link is ``pelvis`` (origin: midpoint of the hip joint centres; REP
103 axes: x forward, y left, z up, standing posture at all joint angles 0).
The URDF has no floating joint: the base is fixed (a supported subject), and
:mod:`fes_sim.body.dynamics` adds Pinocchio's 6-DOF free flyer on request.
Each multi-DOF anatomical joint is a chain of revolute joints through
massless links named ``<joint>_link``; the last joint of a chain carries the
segment link. Angles are in rad; the axis of every joint is chosen so that
the positive direction is the one in the table. Limits are nominal ranges of
motion for viewers' sliders; the dynamics do not enforce them.

36 internal joints, in this order (``JOINT_NAMES``). Pinocchio numbers them
differently (urdfdom visits sibling branches in alphabetical order of joint
name), so code maps joints by name, never by position:

==============================  ==========  ==========================================
joint                           axis        positive direction
==============================  ==========  ==========================================
right_hip_flexion               -y          thigh swings forward
right_hip_rotation              +z          internal rotation (toes turn medially)
right_hip_adduction             +x          thigh moves medially (to the left)
right_knee                      +y          flexion: shank swings backwards; 0 = straight
right_ankle_dorsiflexion        -y          toes move up
right_ankle_inversion           +x          sole turns medially
left_hip_flexion                -y          thigh swings forward
left_hip_rotation               -z          internal rotation
left_hip_adduction              -x          thigh moves medially (to the right)
left_knee                       +y          flexion: shank swings backwards; 0 = straight
left_ankle_dorsiflexion         -y          toes move up
left_ankle_inversion            -x          sole turns medially
trunk_flexion                   +y          trunk bends forward
trunk_rotation                  +z          trunk turns to the left
trunk_lateral_bending           -x          trunk bends to the left
right_scapula_protraction       +z          shoulder moves forward
right_scapula_elevation         -x          shoulder moves up
right_shoulder_flexion          -y          arm swings forward
right_shoulder_rotation         +z          internal rotation
right_shoulder_abduction        -x          arm moves laterally (to the right)
right_elbow_flexion             -y          forearm swings forward
right_elbow_pronation           +z          pronation (thumb turns medially)
right_wrist_flexion             -y          palm side moves forward
right_wrist_ulnar_deviation     +x          hand moves to the little-finger side
left_scapula_protraction        -z          shoulder moves forward
left_scapula_elevation          +x          shoulder moves up
left_shoulder_flexion           -y          arm swings forward
left_shoulder_rotation          -z          internal rotation
left_shoulder_abduction         +x          arm moves laterally (to the left)
left_elbow_flexion              -y          forearm swings forward
left_elbow_pronation            -z          pronation
left_wrist_flexion              -y          palm side moves forward
left_wrist_ulnar_deviation      -x          hand moves to the little-finger side
head_flexion                    +y          head nods forward
head_rotation                   +z          head turns to the left
head_lateral_bending            -x          head bends to the left
==============================  ==========  ==========================================

The axis order inside each chain follows Human 36 [arboris-python
``human36.py``]: hip, trunk, shoulder and head Rz Ry Rx in its frame (flexion,
axial rotation, ab/adduction), knee Rz, ankle and wrist Rz Rx, scapula Ry Rx,
elbow Rz Ry. Segment links: pelvis, {side}_thigh, {side}_shank, {side}_foot,
torso, {side}_scapula (massless), {side}_upper_arm, {side}_forearm,
{side}_hand, head.
"""

from dataclasses import dataclass
from functools import lru_cache
import math
from pathlib import Path
from typing import Optional, Sequence
from xml.sax.saxutils import quoteattr

from fes_sim.body.anthropometry import Anthropometry, FOOT_HEIGHT, HEEL, Segment

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class JointSpec:
    """One revolute joint: name, unit axis in the parent frame, limits (rad)."""

    name: str
    axis: tuple[float, float, float]
    lower_rad: float
    upper_rad: float


@dataclass(frozen=True)
class ChainSpec:
    """The revolute chain from segment ``parent`` to segment ``child``."""

    parent: str
    child: str
    joints: tuple[JointSpec, ...]


# Nominal ranges of motion, rounded from common clinical tables (AAOS 1965)
# [unconfirmed, approximate]: for viewers only, never enforced.
def _legs(side: str, s: float) -> list[ChainSpec]:
    # s = +1 right, -1 left: mirror the axes of movements toward the midline.
    return [
        ChainSpec('pelvis', f'{side}_thigh', (
            JointSpec(f'{side}_hip_flexion', (0.0, -1.0, 0.0), -30 * _DEG, 120 * _DEG),
            JointSpec(f'{side}_hip_rotation', (0.0, 0.0, s), -45 * _DEG, 45 * _DEG),
            JointSpec(f'{side}_hip_adduction', (s, 0.0, 0.0), -45 * _DEG, 30 * _DEG))),
        ChainSpec(f'{side}_thigh', f'{side}_shank', (
            JointSpec(f'{side}_knee', (0.0, 1.0, 0.0), -10 * _DEG, 140 * _DEG),)),
        ChainSpec(f'{side}_shank', f'{side}_foot', (
            JointSpec(f'{side}_ankle_dorsiflexion', (0.0, -1.0, 0.0), -50 * _DEG, 20 * _DEG),
            JointSpec(f'{side}_ankle_inversion', (s, 0.0, 0.0), -15 * _DEG, 35 * _DEG))),
    ]


def _arms(side: str, s: float) -> list[ChainSpec]:
    return [
        ChainSpec('torso', f'{side}_scapula', (
            JointSpec(f'{side}_scapula_protraction', (0.0, 0.0, s), -20 * _DEG, 20 * _DEG),
            JointSpec(f'{side}_scapula_elevation', (-s, 0.0, 0.0), -10 * _DEG, 30 * _DEG))),
        ChainSpec(f'{side}_scapula', f'{side}_upper_arm', (
            JointSpec(f'{side}_shoulder_flexion', (0.0, -1.0, 0.0), -50 * _DEG, 180 * _DEG),
            JointSpec(f'{side}_shoulder_rotation', (0.0, 0.0, s), -90 * _DEG, 70 * _DEG),
            JointSpec(f'{side}_shoulder_abduction', (-s, 0.0, 0.0), -30 * _DEG, 180 * _DEG))),
        ChainSpec(f'{side}_upper_arm', f'{side}_forearm', (
            JointSpec(f'{side}_elbow_flexion', (0.0, -1.0, 0.0), 0.0, 150 * _DEG),
            JointSpec(f'{side}_elbow_pronation', (0.0, 0.0, s), -80 * _DEG, 80 * _DEG))),
        ChainSpec(f'{side}_forearm', f'{side}_hand', (
            JointSpec(f'{side}_wrist_flexion', (0.0, -1.0, 0.0), -70 * _DEG, 80 * _DEG),
            JointSpec(f'{side}_wrist_ulnar_deviation', (s, 0.0, 0.0), -20 * _DEG, 30 * _DEG))),
    ]


CHAINS: tuple[ChainSpec, ...] = tuple(
    _legs('right', 1.0) + _legs('left', -1.0)
    + [ChainSpec('pelvis', 'torso', (
        JointSpec('trunk_flexion', (0.0, 1.0, 0.0), -30 * _DEG, 90 * _DEG),
        JointSpec('trunk_rotation', (0.0, 0.0, 1.0), -45 * _DEG, 45 * _DEG),
        JointSpec('trunk_lateral_bending', (-1.0, 0.0, 0.0), -35 * _DEG, 35 * _DEG)))]
    + _arms('right', 1.0) + _arms('left', -1.0)
    + [ChainSpec('torso', 'head', (
        JointSpec('head_flexion', (0.0, 1.0, 0.0), -60 * _DEG, 50 * _DEG),
        JointSpec('head_rotation', (0.0, 0.0, 1.0), -80 * _DEG, 80 * _DEG),
        JointSpec('head_lateral_bending', (-1.0, 0.0, 0.0), -45 * _DEG, 45 * _DEG)))])

JOINT_SPECS: tuple[JointSpec, ...] = tuple(j for c in CHAINS for j in c.joints)
JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINT_SPECS)
assert len(JOINT_NAMES) == 36 and len(set(JOINT_NAMES)) == 36

# Nominal joint limits written into the URDF (never enforced by the dynamics).
_EFFORT_LIMIT_N_M = 500.0
_VELOCITY_LIMIT_RAD_S = 30.0


def _f(x: float) -> str:
    return repr(float(x))


def _xyz(v: Sequence[float]) -> str:
    return ' '.join(_f(x) for x in v)


def _visual(seg: Segment, height_m: float) -> str:
    """Return simple cosmetic shapes sized from the segment (sizes are illustrative)."""
    base = seg.name.split('_', 1)[-1] if seg.name.startswith(('right_', 'left_')) else seg.name
    length = seg.length_m
    if base in ('thigh', 'shank', 'upper_arm', 'forearm', 'hand'):
        radius = {'thigh': 0.07, 'shank': 0.05, 'upper_arm': 0.045, 'forearm': 0.035,
                  'hand': 0.03}[base] * height_m / 1.741
        geom = f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'
        origin = (0.0, 0.0, -0.5 * length)
        color = 'skin'
    elif base == 'foot':
        x_len = seg.length_m
        x_centre = 0.5 * x_len - HEEL * height_m
        z_len = FOOT_HEIGHT * height_m
        geom = f'<box size="{_xyz((x_len, 0.09 * height_m / 1.741, z_len))}"/>'
        origin = (x_centre, 0.0, -0.5 * z_len)
        color = 'shoe'
    elif base == 'pelvis':
        geom = f'<box size="{_xyz((0.18, 0.30, length))}"/>'
        origin = (0.0, 0.0, 0.5 * length)
        color = 'cloth'
    elif base == 'torso':
        geom = f'<box size="{_xyz((0.20, 0.34, length + 0.05))}"/>'
        origin = (0.09, 0.0, 0.5 * length)
        color = 'cloth'
    elif base == 'head':
        geom = f'<sphere radius="{_f(0.35 * length)}"/>'
        origin = (0.0, 0.0, 0.6 * length)
        color = 'skin'
    else:   # massless scapula: a thin clavicle-like rod is enough
        return ''
    return (f'    <visual>\n      <origin xyz="{_xyz(origin)}" rpy="0 0 0"/>\n'
            f'      <geometry>{geom}</geometry>\n      <material name="{color}"/>\n'
            f'    </visual>\n')


def _link(seg: Segment, height_m: float) -> str:
    out = [f'  <link name={quoteattr(seg.name)}>\n']
    if seg.mass_kg > 0.0:
        ixx, iyy, izz = seg.inertia_kg_m2
        out.append(
            f'    <inertial>\n      <origin xyz="{_xyz(seg.com_m)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(seg.mass_kg)}"/>\n'
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
            f'izz="{_f(izz)}"/>\n    </inertial>\n')
    out.append(_visual(seg, height_m))
    out.append('  </link>\n')
    return ''.join(out)


def _joint(spec: JointSpec, parent: str, child: str, origin: Sequence[float]) -> str:
    return (f'  <joint name={quoteattr(spec.name)} type="revolute">\n'
            f'    <parent link={quoteattr(parent)}/>\n    <child link={quoteattr(child)}/>\n'
            f'    <origin xyz="{_xyz(origin)}" rpy="0 0 0"/>\n'
            f'    <axis xyz="{_xyz(spec.axis)}"/>\n'
            f'    <limit lower="{_f(spec.lower_rad)}" upper="{_f(spec.upper_rad)}" '
            f'effort="{_f(_EFFORT_LIMIT_N_M)}" velocity="{_f(_VELOCITY_LIMIT_RAD_S)}"/>\n'
            f'  </joint>\n')


@dataclass(frozen=True)
class JointPlacement:
    """Where a URDF joint sits: parent and child link, origin in the parent (m, rpy 0)."""

    spec: JointSpec
    parent_link: str
    child_link: str
    origin_m: tuple[float, float, float]


def joint_placements(anthropometry: Anthropometry) -> tuple[JointPlacement, ...]:
    """Every URDF joint of the body, in ``JOINT_NAMES`` order (what the URDF and /tf use).

    The first joint of a chain sits at the child segment's joint origin in the
    parent segment; the others at the origin of the massless link before them.
    """
    out = []
    for chain in CHAINS:
        child = anthropometry.segment(chain.child)
        if child.parent != chain.parent:
            raise ValueError(f'chain {chain.child!r}: anthropometry parent {child.parent!r} '
                             f'differs from URDF parent {chain.parent!r}')
        parent_link = chain.parent
        x, y, z = child.joint_origin_m
        origin = (float(x), float(y), float(z))
        for k, spec in enumerate(chain.joints):
            link = chain.child if k == len(chain.joints) - 1 else f'{spec.name}_link'
            out.append(JointPlacement(spec, parent_link, link, origin))
            parent_link = link
            origin = (0.0, 0.0, 0.0)
    return tuple(out)


@lru_cache(maxsize=16)
def human36_urdf(anthropometry: Optional[Anthropometry] = None, name: str = 'human36') -> str:
    """URDF text of the body (default subject if ``anthropometry`` is None).

    Links and joints are written parents first, in ``JOINT_NAMES`` order.
    Written once per process for each subject and name (the last 16 kept).
    """
    anthro = anthropometry if anthropometry is not None else Anthropometry.from_subject()
    h = anthro.height_m
    parts = [f'<?xml version="1.0"?>\n<robot name={quoteattr(name)}>\n',
             '  <material name="skin"><color rgba="0.93 0.76 0.64 1"/></material>\n',
             '  <material name="cloth"><color rgba="0.25 0.35 0.6 1"/></material>\n',
             '  <material name="shoe"><color rgba="0.2 0.2 0.2 1"/></material>\n',
             _link(anthro.segment('pelvis'), h)]
    segments = {c.child for c in CHAINS}
    for joint in joint_placements(anthro):
        parts.append(_joint(joint.spec, joint.parent_link, joint.child_link, joint.origin_m))
        parts.append(_link(anthro.segment(joint.child_link), h) if joint.child_link in segments
                     else f'  <link name={quoteattr(joint.child_link)}/>\n')
    parts.append('</robot>\n')
    return ''.join(parts)


def write_urdf(path: 'str | Path', anthropometry: Optional[Anthropometry] = None) -> Path:
    """Write :func:`human36_urdf` to ``path`` and return it as a Path."""
    out = Path(path)
    out.write_text(human36_urdf(anthropometry), encoding='utf-8')
    return out
