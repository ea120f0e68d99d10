"""The path model's data: points, muscle paths, muscle properties, the source model, scales.

Plain frozen dataclasses, read from the lower-limb file by
:mod:`fes_sim.body.paths.config` and turned into the kernels' arrays by
:class:`fes_sim.body.paths.geometry.PathGeometry`. Lengths in m, angles in
rad, forces in N; point positions in the frame of their Human 36 segment
(``pelvis``, ``{side}_thigh``, ``{side}_shank``, ``{side}_foot``).

Two kinds of points come from the source model as it is:

- conditional points (OpenSim ``ConditionalPathPoint``): active only while
  one joint angle lies in a closed range (the vasti and rectus femoris over
  the femoral condyles in deep flexion, the gastrocnemius over the condyles
  near extension). Where a point switches, L jumps by less than 0.1 mm (the
  source places the points next to the straight path there) and r_j jumps
  by up to 2 mm.
- moving points (OpenSim ``MovingPathPoint``): coordinates in the segment
  frame are cubic splines of one joint angle. The source model (gait2392)
  has no patella: the quadriceps (vasti, rectus femoris) insert on the
  tibia at a point that moves with knee flexion along the path of the
  patellar ligament's line of action [Delp 1990]. We keep that substitute
  for wrapping over the patella and the femoral condyles, rather than a
  wrapping cylinder of our own, because it is how the source model
  represents the patella (so it gives the source's knee-extensor moment
  arms; a cylinder would need fitting to moment-arm data again), and it
  keeps L(q) a smooth closed form whose derivative is exact and cheap.
"""

from dataclasses import dataclass, replace
import math
from typing import Mapping, Optional

import numpy as np

from fes_sim.body.anthropometry import Anthropometry, SIDES
from fes_sim.body.paths.spline import JointFunction
from fes_sim.body.urdf import JOINT_NAMES


@dataclass(frozen=True)
class PathPoint:
    """One point of a muscle path, in the frame of segment ``segment`` (m).

    moving: None, or three JointFunctions of one joint giving x, y, z (m) in
    that frame (position_m is then unused).
    active: None (always active), or (joint, lower_rad, upper_rad): the point
    is part of the path only while lower <= q_joint <= upper.
    """

    segment: str
    position_m: tuple[float, float, float]
    moving: Optional[tuple[JointFunction, JointFunction, JointFunction]] = None
    active: Optional[tuple[str, float, float]] = None

    def location(self, q: np.ndarray) -> tuple[np.ndarray, Optional[tuple[str, np.ndarray]]]:
        """(position (3,) m, None or (joint, d position/d q_joint (3,) m/rad)) at q (36,)."""
        if self.moving is None:
            return np.array(self.position_m, dtype=float), None
        pos = np.empty(3)
        slope = np.empty(3)
        for k, f in enumerate(self.moving):
            pos[k], slope[k] = f.evaluate(float(q[JOINT_NAMES.index(f.joint)]))
        return pos, (self.moving[0].joint, slope)

    def is_active(self, q: np.ndarray) -> bool:
        """Whether the point is on the path at joint angles q (36,), rad."""
        if self.active is None:
            return True
        joint, lower, upper = self.active
        angle = q[JOINT_NAMES.index(joint)]
        return bool(lower <= angle <= upper)


@dataclass(frozen=True)
class MusclePathSpec:
    """One muscle's path: name and points from origin to insertion."""

    name: str
    points: tuple[PathPoint, ...]


@dataclass(frozen=True)
class MuscleProperties:
    """Human muscle-tendon properties of one muscle (source values, unscaled).

    max_isometric_force_n (N), optimal_fibre_length_m (m),
    tendon_slack_length_m (m), pennation_at_optimal_rad (rad); heads_n: the
    source muscles lumped into this one, with their maximal isometric forces
    (N); path_of: the head whose path and lengths are used.
    """

    name: str
    max_isometric_force_n: float
    optimal_fibre_length_m: float
    tendon_slack_length_m: float
    pennation_at_optimal_rad: float
    heads_n: Mapping[str, float]
    path_of: str


@dataclass(frozen=True)
class ScaledProperties:
    """MuscleProperties scaled to a subject (N, m, m), and the scale factors used.

    force_scale: (M / M_source) ** force_mass_exponent. length_scale: path
    length at the reference posture, subject / source.
    """

    name: str
    max_isometric_force_n: float
    optimal_fibre_length_m: float
    tendon_slack_length_m: float
    reference_length_m: float
    force_scale: float
    length_scale: float
    pennation_at_optimal_rad: float = 0.0

    @property
    def optimal_length_m(self) -> float:
        """Return the muscle-tendon length at optimal fibres and a slack tendon (m).

        l_opt cos(pennation) + l_ts (Zajac 1989).
        """
        return (self.optimal_fibre_length_m * math.cos(self.pennation_at_optimal_rad)
                + self.tendon_slack_length_m)


@dataclass(frozen=True)
class SourceModel:
    """What the lower-limb file says of its source model's frames (source units, m, kg).

    hip_midpoint_m: midpoint of the hip centres in the source pelvis frame;
    hip_width_m, tibia_length_m (knee centre to ankle centre),
    talus_to_calcn_m (ankle centre to the calcaneus frame, in the talus
    frame); knee_x, knee_y: the tibia origin in the femur frame as splines
    of the source knee angle; mass_kg: the source subject's mass.
    """

    name: str
    mass_kg: float
    hip_midpoint_m: tuple[float, float, float]
    hip_width_m: float
    tibia_length_m: float
    talus_to_calcn_m: tuple[float, float, float]
    knee_x: tuple[tuple[float, ...], tuple[float, ...]]
    knee_y: tuple[tuple[float, ...], tuple[float, ...]]

    def femur_length_m(self) -> float:
        """Hip centre to knee centre at full extension: -knee_y(0) (m)."""
        f = JointFunction('right_knee', *self.knee_y)
        return -f.evaluate(0.0)[0]


@dataclass(frozen=True)
class SegmentScales:
    """Human 36 / source length ratios (1) per source body."""

    pelvis: float
    femur: float
    tibia: float
    calcn: float

    @classmethod
    def between(cls, source: SourceModel, anthropometry: Anthropometry) -> 'SegmentScales':
        """Ratios of the subject's segments to the source model's."""
        thigh = anthropometry.segment('right_thigh')
        shank = anthropometry.segment('right_shank')
        foot = anthropometry.segment('right_foot')
        hip_width = 2.0 * abs(thigh.joint_origin_m[1])
        femur = abs(shank.joint_origin_m[2])
        tibia = abs(foot.joint_origin_m[2])
        s_tibia = tibia / source.tibia_length_m
        # The foot scales with the shank: Human 36 has no landmark of the source
        # foot (no toe joint), and the two ratios differ by 1 % for the default subject.
        return cls(hip_width / source.hip_width_m, femur / source.femur_length_m(),
                   s_tibia, s_tibia)

    def of(self, body: str) -> float:
        """Return the ratio of a source body (pelvis, femur, tibia, calcn)."""
        return float(getattr(self, body))


def source_anthropometry(source: SourceModel, anthropometry: Anthropometry) -> Anthropometry:
    """``anthropometry`` with the leg joint centres of the source model (hip, knee, ankle)."""
    segments = []
    for seg in anthropometry.segments:
        base = seg.name.split('_', 1)[-1] if seg.name.startswith(SIDES) else seg.name
        x, y, z = seg.joint_origin_m
        if base == 'thigh':
            y = math.copysign(0.5 * source.hip_width_m, y)
        elif base == 'shank':
            z = -source.femur_length_m()
        elif base == 'foot':
            z = -source.tibia_length_m
        segments.append(replace(seg, joint_origin_m=(x, y, z)))
    return replace(anthropometry, segments=tuple(segments))
