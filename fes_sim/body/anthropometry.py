"""Parametric anthropometry of the HuMAnS Human 36 body, scaled from height and mass.

Every length is a fraction of the subject height H and every mass a fraction of
the subject mass M. Sources, per constant:

- [deLeva] de Leva P. (1996), Adjustments to Zatsiorsky-Seluyanov's segment
  inertia parameters, J Biomech 29(9):1223-1230, Table 4, male. Segment
  lengths are de Leva's mean male lengths divided by his mean male stature
  (1741 mm, hence the default height).
- [H36] HuMAnS Human 36 (INRIA; SetModelSize in Human36.c, DynamicData.maple),
  read in its transcription sbarthelemy/arboris-python
  ``arboris/robots/human36.py``. Every value below was read there.
- [ref] marks values checked against both that transcription and de Leva's
  Table 4: shank, foot and thigh. The other
  [deLeva] attributions (arm, forearm, hand, head, trunk split) match the
  transcription and our reading of de Leva's table but were not re-checked
  against the paper itself.

Mass closure: the 16 segment fractions sum to 1 (de Leva's 14 segments, with
his trunk 0.4346 split by Human 36 into a lower part 0.275 = MPT + LPT and an
upper part 0.1596 = UPT; the two scapula segments are massless as in Human 36).
The pelvis (lower trunk) takes the remainder M - sum(other masses), so the
segment masses sum to M up to one rounding of the last addition.

Frames (REP 103): at the zero posture every segment frame is parallel to the
pelvis frame, x forward, y left, z up; its origin is the segment's proximal
joint centre (the pelvis origin is the midpoint of the hip joint centres).
Legs and arms extend along -z, trunk and head along +z, the foot along +x.
Human 36 uses x forward, y up, z right; we map its (x, y, z) to (x, -z, y)
(a proper rotation), so a radius of gyration about the Human 36 y axis is
about our z axis and one about its z axis is about our y axis.
"""

from dataclasses import dataclass
import math
from typing import Mapping

# Default subject [H36: add_human36(height=1.741, mass=73)].
DEFAULT_HEIGHT_M = 1.741
DEFAULT_MASS_KG = 73.0

# ---- Lengths, fractions of height H (1) ------------------------------------
FOOT_HEIGHT = 0.0222          # ankle centre to sole [H36 yfoot]
TIBIA = 0.2493                # knee centre to lateral malleolus [deLeva shank 434.0 mm, ref]
FEMUR = 0.2425                # hip centre to knee centre [deLeva thigh 422.2 mm, ref]
HIP_WIDTH = 0.1002            # right to left hip joint centre [H36 zhip]
T10_HEIGHT = 0.2075           # hip-centre midpoint to T10, vertical [H36 yvT10]
T10_BACK = 0.0526             # hip-centre midpoint to T10, backwards [H36 xvT10]
STERNOCLAVICULAR_UP = 0.0980  # T10 to sternoclavicular joint, up [H36 ysternoclav]
STERNOCLAVICULAR_FORWARD = 0.1052  # T10 to sternoclavicular joint, forward [H36 xsternoclav]
STERNOCLAVICULAR_LATERAL_M = 0.5 * 0.0254  # m, absolute (0.5 inch) [H36 zsternoclav]
SHOULDER_UP = 0.0104          # sternoclavicular to shoulder centre, up [H36 yshoulder]
SHOULDER_BACK = 0.0526        # sternoclavicular to shoulder centre, back [H36 xshoulder]
SHOULDER_LATERAL = 0.1295     # midline to shoulder centre, lateral; H36 zshoulder is this
#                               minus the 0.5 inch sternoclavicular offset [H36 zshoulder]
HUMERUS = 0.1618              # shoulder to elbow centre [deLeva upper arm 281.7 mm]
FOREARM = 0.1544              # elbow to wrist centre [deLeva forearm 268.9 mm]
HAND = 0.1091                 # wrist centre to 3rd dactylion [H36 yhand]
C7_HEIGHT = 0.139             # T10 to C7, vertical [H36 yvC7]
HEAD = 0.1395                 # C7 to vertex [deLeva head 242.9 mm]
FOOT_LENGTH = 0.1482          # heel to toe tip [deLeva foot 258.1 mm, ref]
HEEL = 0.0248                 # ankle centre to heel, backwards [H36 xheel]

LENGTH_FRACTIONS: Mapping[str, float] = {
    'FOOT_HEIGHT': FOOT_HEIGHT, 'TIBIA': TIBIA, 'FEMUR': FEMUR, 'HIP_WIDTH': HIP_WIDTH,
    'T10_HEIGHT': T10_HEIGHT, 'T10_BACK': T10_BACK, 'STERNOCLAVICULAR_UP': STERNOCLAVICULAR_UP,
    'STERNOCLAVICULAR_FORWARD': STERNOCLAVICULAR_FORWARD, 'SHOULDER_UP': SHOULDER_UP,
    'SHOULDER_BACK': SHOULDER_BACK, 'SHOULDER_LATERAL': SHOULDER_LATERAL, 'HUMERUS': HUMERUS,
    'FOREARM': FOREARM, 'HAND': HAND, 'C7_HEIGHT': C7_HEIGHT, 'HEAD': HEAD,
    'FOOT_LENGTH': FOOT_LENGTH, 'HEEL': HEEL,
}
# Standing height closes: sole-hip-T10-C7-vertex sums to H [H36 height_from_anat_lengths].
STATURE_CHAIN = ('FOOT_HEIGHT', 'TIBIA', 'FEMUR', 'T10_HEIGHT', 'C7_HEIGHT', 'HEAD')


@dataclass(frozen=True)
class SegmentFractions:
    """Mass geometry of one segment as fractions (all dimensionless).

    mass: of body mass M. com: COM position in the segment frame, in units of
    ``reference_length`` (a name of the lengths above). gyration: radii of
    gyration about the COM along the segment frame's x, y, z axes, in units of
    ``reference_length``.
    """

    mass: float
    reference_length: str
    com: tuple[float, float, float]
    gyration: tuple[float, float, float]
    source: str


# Gyration radii are given as (about x forward, about y lateral, about z
# longitudinal for legs/arms/trunk/head), i.e. de Leva's (sagittal, transverse,
# longitudinal) for the long segments. The foot's long axis is x.
SEGMENT_FRACTIONS: Mapping[str, SegmentFractions] = {
    # Lower trunk: de Leva MPT 0.1633 + LPT 0.1117; COM 0.5108 and radii of
    # T10 height (H36 combined segment).
    'pelvis': SegmentFractions(0.275, 'T10_HEIGHT', (0.0, 0.0, 0.5108),
                               (0.2722, 0.226, 0.2628), '[H36 LPT; deLeva MPT+LPT mass]'),
    'thigh': SegmentFractions(0.1416, 'FEMUR', (0.0, 0.0, -0.4095),
                              (0.329, 0.329, 0.149), '[deLeva thigh, ref]'),
    'shank': SegmentFractions(0.0433, 'TIBIA', (0.0, 0.0, -0.4459),
                              (0.255, 0.249, 0.103), '[deLeva shank, ref]'),
    # Foot COM: 0.4415 of foot length from the heel [deLeva], heel HEEL behind
    # the ankle, half the foot height below it [H36]; com is filled in by
    # foot_com() because it mixes three lengths.
    'foot': SegmentFractions(0.0137, 'FOOT_LENGTH', (math.nan, 0.0, math.nan),
                             (0.124, 0.245, 0.257), '[deLeva foot, ref; H36 axes]'),
    # Upper trunk: COM half-way forward to the sternoclavicular joints and
    # 0.7001 of their height above T10 [H36 UPT]; radii of STERNOCLAVICULAR_UP.
    'torso': SegmentFractions(0.1596, 'STERNOCLAVICULAR_UP', (math.nan, 0.0, 0.7001),
                              (0.716, 0.454, 0.659), '[H36 UPT; deLeva UPT mass]'),
    'scapula': SegmentFractions(0.0, 'SHOULDER_LATERAL', (0.0, 0.0, 0.0),
                                (0.0, 0.0, 0.0), '[H36 massless scapula]'),
    'upper_arm': SegmentFractions(0.0271, 'HUMERUS', (0.0, 0.0, -0.5772),
                                  (0.285, 0.269, 0.158), '[deLeva upper arm]'),
    'forearm': SegmentFractions(0.0162, 'FOREARM', (0.0, 0.0, -0.4574),
                                (0.276, 0.265, 0.121), '[deLeva forearm]'),
    # Hand relative to the wrist-3rd dactylion length. H36 gives the left hand
    # (0.288, 0.184, 0.235) and the right hand with x and z swapped; we use the
    # left-hand ordering for both (sagittal 0.288, transverse 0.235).
    'hand': SegmentFractions(0.0061, 'HAND', (0.0, 0.0, -0.3691),
                             (0.288, 0.235, 0.184), '[H36 hand, deLeva mass]'),
    'head': SegmentFractions(0.0694, 'HEAD', (0.0, 0.0, 0.4998),
                             (0.303, 0.315, 0.261), '[deLeva head+neck, COM from C7]'),
}
# Sided segments occur twice.
SIDED = ('thigh', 'shank', 'foot', 'scapula', 'upper_arm', 'forearm', 'hand')
SIDES = ('right', 'left')
# Number of each segment kind in the body, for the mass closure check.
SEGMENT_COUNT = {name: (2 if name in SIDED else 1) for name in SEGMENT_FRACTIONS}


def mass_fraction_sum() -> float:
    """Sum of all segment mass fractions (1): 1.0 by construction of the table."""
    return math.fsum(f.mass * SEGMENT_COUNT[k] for k, f in SEGMENT_FRACTIONS.items())


@dataclass(frozen=True)
class Segment:
    """One rigid segment of the body.

    parent: parent segment name ('' for the root pelvis). joint_origin_m: the
    proximal joint centre in the parent frame at the zero posture (m, x y z).
    length_m: the segment's reference length (m). com_m: COM in the segment
    frame (m). gyration_m: radii of gyration about the COM along the segment
    axes x, y, z (m). mass_kg: segment mass (kg).
    """

    name: str
    parent: str
    joint_origin_m: tuple[float, float, float]
    length_m: float
    mass_kg: float
    com_m: tuple[float, float, float]
    gyration_m: tuple[float, float, float]

    @property
    def inertia_kg_m2(self) -> tuple[float, float, float]:
        """Principal moments of inertia about the COM, along x, y, z (kg m^2)."""
        return tuple(self.mass_kg * r * r for r in self.gyration_m)  # type: ignore[return-value]


def _check_positive(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{name} must be positive and finite, got {value!r}')
    return value


@dataclass(frozen=True)
class Anthropometry:
    """Whole-body segment table for a subject of given height (m) and mass (kg).

    Build with :meth:`from_subject`. ``segments`` are ordered parents first.
    """

    height_m: float
    mass_kg: float
    segments: tuple[Segment, ...]

    @classmethod
    def from_subject(cls, height_m: float = DEFAULT_HEIGHT_M,
                     mass_kg: float = DEFAULT_MASS_KG) -> 'Anthropometry':
        """Scale the Human 36 segment table to a subject; ValueError names a bad field."""
        h = _check_positive('height_m', height_m)
        m = _check_positive('mass_kg', mass_kg)
        return cls(height_m=h, mass_kg=m, segments=_build_segments(h, m))

    def segment(self, name: str) -> Segment:
        """Return the segment called ``name`` (ValueError if there is none)."""
        for seg in self.segments:
            if seg.name == name:
                return seg
        raise ValueError(f'segment {name!r} unknown; known: {[s.name for s in self.segments]}')

    @property
    def leg_length_m(self) -> float:
        """Sole to hip joint centre at the zero posture (m)."""
        return (FOOT_HEIGHT + TIBIA + FEMUR) * self.height_m

    def total_mass_kg(self) -> float:
        """Sum of the segment masses (kg); equals mass_kg."""
        return math.fsum(s.mass_kg for s in self.segments)


def foot_com(height_m: float) -> tuple[float, float, float]:
    """Foot COM in the foot (ankle) frame (m): 0.4415 foot length from the heel [deLeva]."""
    x = 0.4415 * FOOT_LENGTH * height_m - HEEL * height_m
    return (x, 0.0, -0.5 * FOOT_HEIGHT * height_m)


def _build_segments(h: float, m: float) -> tuple[Segment, ...]:
    length = {name: value * h for name, value in LENGTH_FRACTIONS.items()}
    segments: list[Segment] = []

    def add(name: str, kind: str, parent: str, origin: tuple[float, float, float],
            com: 'tuple[float, float, float] | None' = None) -> None:
        frac = SEGMENT_FRACTIONS[kind]
        ref = length[frac.reference_length]
        if com is None:
            com = (frac.com[0] * ref, frac.com[1] * ref, frac.com[2] * ref)
        segments.append(Segment(
            name=name, parent=parent, joint_origin_m=origin, length_m=ref,
            mass_kg=frac.mass * m, com_m=com,
            gyration_m=(frac.gyration[0] * ref, frac.gyration[1] * ref,
                        frac.gyration[2] * ref)))

    add('pelvis', 'pelvis', '', (0.0, 0.0, 0.0))
    for side, sign in (('right', -1.0), ('left', 1.0)):   # y is left
        add(f'{side}_thigh', 'thigh', 'pelvis', (0.0, sign * 0.5 * length['HIP_WIDTH'], 0.0))
        add(f'{side}_shank', 'shank', f'{side}_thigh', (0.0, 0.0, -length['FEMUR']))
        add(f'{side}_foot', 'foot', f'{side}_shank', (0.0, 0.0, -length['TIBIA']),
            com=foot_com(h))
    torso_com = (0.5 * length['STERNOCLAVICULAR_FORWARD'], 0.0,
                 SEGMENT_FRACTIONS['torso'].com[2] * length['STERNOCLAVICULAR_UP'])
    add('torso', 'torso', 'pelvis', (-length['T10_BACK'], 0.0, length['T10_HEIGHT']),
        com=torso_com)
    for side, sign in (('right', -1.0), ('left', 1.0)):
        add(f'{side}_scapula', 'scapula', 'torso',
            (length['STERNOCLAVICULAR_FORWARD'], sign * STERNOCLAVICULAR_LATERAL_M,
             length['STERNOCLAVICULAR_UP']))
        add(f'{side}_upper_arm', 'upper_arm', f'{side}_scapula',
            (-length['SHOULDER_BACK'],
             sign * (length['SHOULDER_LATERAL'] - STERNOCLAVICULAR_LATERAL_M),
             length['SHOULDER_UP']))
        add(f'{side}_forearm', 'forearm', f'{side}_upper_arm', (0.0, 0.0, -length['HUMERUS']))
        add(f'{side}_hand', 'hand', f'{side}_forearm', (0.0, 0.0, -length['FOREARM']))
    # C7 lies T10_BACK forward of T10, i.e. above the hip-centre midpoint [H36].
    add('head', 'head', 'torso', (length['T10_BACK'], 0.0, length['C7_HEIGHT']))

    # Mass closure: the pelvis takes the remainder (see module docstring).
    rest = math.fsum(s.mass_kg for s in segments[1:])
    pelvis = segments[0]
    segments[0] = Segment(pelvis.name, pelvis.parent, pelvis.joint_origin_m, pelvis.length_m,
                          m - rest, pelvis.com_m, pelvis.gyration_m)
    return tuple(segments)
