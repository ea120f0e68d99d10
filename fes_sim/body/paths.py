"""Muscle paths of the lower limb: length and exact moment arms from points on the segments.

A muscle path is an ordered list of points, each fixed in a segment frame of
the Human 36 body (``pelvis``, ``{side}_thigh``, ``{side}_shank``,
``{side}_foot``; :mod:`fes_sim.body.anthropometry`): origin, via points,
insertion. The muscle-tendon length is the sum of the straight segments
between consecutive *active* points, in the pelvis frame:

    L(q) = sum_k |x_{k+1}(q) - x_k(q)|                                     (m)
    dL/dq_j = sum_k (u_in,k - u_out,k) . dx_k/dq_j,   r_j = -dL/dq_j       (m)
    dL/dt = sum_j dL/dq_j v_j                                              (m/s)

with u_in,k (u_out,k) the unit vector of the straight segment arriving at
(leaving) point k, zero at the ends. The moment arm r_j follows the sign
convention of :mod:`fes_sim.body.geometry` and of OpenSim (r = -dL/dq): it is
positive when a pulling muscle turns joint j in its positive direction
(:mod:`fes_sim.body.urdf`; knee and hip: flexion positive), so a knee
extensor has r_knee < 0. The derivative is exact (analytic through the
kinematic chain): for a revolute joint j with unit axis a_j through o_j,
dx/dq_j = a_j x (x - o_j) for every point distal to j.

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

The knee of the source model is not a pure hinge: the tibia origin
translates in the femur frame as two splines of the knee angle (Yamaguchi &
Zajac 1989, as implemented in gait2392). The rigid-body dynamics of fes_sim
use a hinge at the knee centre; the path chain adds the source model's knee
translation (scaled with the femur) to the knee joint, so that tibia and
foot points move relative to femur points as in the source model and the
knee moment arms follow its curves (without it they differ by up to 2 cm).
The path chain's shank then lies off the hinge shank of the dynamics and
the URDF by 5 mm at full extension, 1 cm at 60 deg, 2 cm at 90 deg and 3 cm
at 120 deg of flexion (docs/lower_limb.md). Torques stay consistent with
the lengths by virtual work: tau = R(q)^T F with R = -dL/dq on the same q.

Source frames to Human 36 frames: OpenSim's body frames are x forward, y up,
z right; Human 36's (REP 103) x forward, y left, z up, so a right-side point
(x, y, z) maps to (x, -z, y) (a proper rotation), then scales with the
segment (pelvis: hip width; femur: hip centre to knee centre; tibia and
foot: knee centre to ankle centre; ratios Human 36 / source). The left leg is
the mirror image (y -> -y) of the right; the Human 36 left-leg joint axes are
mirrored too, so the same joint angles give the same lengths on both sides.

Why not biorbd: biorbd (PyPI wheel, cp311 manylinux, available) computes
muscle lengths and length Jacobians from a .bioMod, but its evaluation is
C++ behind SWIG: it cannot be called from the engine's numba-compiled step
loop, each Python call crosses the binding, and it would bring a second
description of the skeleton next to the URDF (and a C++ dependency tree to
the fresh-clone build). The geometry here is one compiled numba function
(:func:`path_kinematics`) over flat arrays built from the URDF's own joint
placements, callable from inside other compiled code at no dispatch cost.

Arrays: q, v over ``urdf.JOINT_NAMES`` (36,), rad and rad/s. Per muscle
outputs (n_muscles,) in ``muscle_names`` order; moment arms (n_muscles, 36), m.
Sources of the data: ``config/lower_limb.yaml`` (OpenSim gait2392, Delp et al.
1990, IEEE TBME 37:757).
"""

import copy
from dataclasses import dataclass, replace
import math
from pathlib import Path
from typing import Any, Mapping, NamedTuple, Optional, Sequence

from numba import njit
import numpy as np

from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.urdf import JOINT_NAMES, joint_placements
from fes_sim.files import config_dir

DEFAULT_CONFIG = config_dir() / 'lower_limb.yaml'
SIDES = ('right', 'left')
# The muscles of the lower-limb file, per side, as ``{side}_{name}``.
MUSCLES = ('vasti', 'rectus_femoris', 'hamstrings', 'biceps_femoris_short',
           'gluteus_maximus', 'iliopsoas', 'gastrocnemius', 'soleus', 'tibialis_anterior')
LEG_JOINTS = ('hip_flexion', 'hip_rotation', 'hip_adduction', 'knee', 'ankle_dorsiflexion',
              'ankle_inversion')
# Source body -> Human 36 segment (without the side prefix).
SOURCE_BODIES = {'pelvis': 'pelvis', 'femur': 'thigh', 'tibia': 'shank', 'calcn': 'foot'}
# Source coordinate -> (Human 36 joint without side, sign: h36 angle = sign * source angle).
# gait2392's knee_angle is negative in flexion; hip_flexion and ankle_angle
# (dorsiflexion) are positive the same way as Human 36's.
SOURCE_COORDINATES = {'knee_angle': ('knee', -1.0), 'hip_flexion': ('hip_flexion', 1.0),
                      'ankle_angle': ('ankle_dorsiflexion', 1.0)}
# OpenSim (x forward, y up, z right) -> Human 36 (x forward, y left, z up).
SOURCE_TO_BODY = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
MIRROR = np.array([1.0, -1.0, 1.0])
# Deepest chain of a leg point (hip 3, knee 1, ankle 2).
MAX_DEPTH = 6
# Most points a muscle may have (the kernel's scratch size).
MAX_POINTS = 16


# ---- Splines -----------------------------------------------------------------

def fmm_spline(x: Sequence[float], y: Sequence[float],
               where: str = 'spline') -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubic spline coefficients (b, c, d) of Forsythe, Malcolm & Moler (1977).

    y(t) = y_i + b_i dt + c_i dt^2 + d_i dt^3 on [x_i, x_{i+1}], dt = t - x_i.
    End conditions: the third derivative at each end matches that of the
    cubic through the four end points (n >= 4); two points give a line.
    This is the spline of OpenSim's ``SimmSpline`` (SIMM's), which stores the
    source model's functions. ValueError names ``where`` if x is not strictly
    increasing or has fewer than 2 points.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(x)
    if n < 2 or y.shape != x.shape:
        raise ValueError(f'{where}: needs at least 2 knots and as many values, got '
                         f'{len(x)} knots and {len(y)} values')
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f'{where}: knots and values must be finite')
    if np.any(np.diff(x) <= 0.0):
        raise ValueError(f'{where}: knots must be strictly increasing, got {list(x)}')
    b = np.zeros(n)
    c = np.zeros(n)
    d = np.zeros(n)
    if n < 3:
        b[:] = (y[1] - y[0]) / (x[1] - x[0])
        return b, c, d
    last = n - 1
    # Tridiagonal system for the second-derivative terms c (b: diagonal, d: off-diagonal).
    d[0] = x[1] - x[0]
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, last):
        d[i] = x[i + 1] - x[i]
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0] = -d[0]
    b[last] = -d[n - 2]
    c[0] = 0.0
    c[last] = 0.0
    if n > 3:
        c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
        c[last] = c[n - 2] / (x[last] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4])
        c[0] = c[0] * d[0] * d[0] / (x[3] - x[0])
        c[last] = -c[last] * d[n - 2] * d[n - 2] / (x[last] - x[n - 4])
    for i in range(1, n):
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[last] /= b[last]
    for i in range(n - 2, -1, -1):
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[last] = (y[last] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[last])
    for i in range(last):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] = 3.0 * c[i]
    c[last] = 3.0 * c[last]
    d[last] = d[n - 2]
    return b, c, d


@njit(cache=True, nogil=True)
def spline_at(knots, y, b, c, d, start, n, t):
    """(value, slope) of the spline stored at [start, start + n) of the flat arrays, at t.

    Outside the knots: the straight line of the end slope (as OpenSim's SimmSpline).
    """
    last = start + n - 1
    if t <= knots[start]:
        return y[start] + (t - knots[start]) * b[start], b[start]
    if t >= knots[last]:
        return y[last] + (t - knots[last]) * b[last], b[last]
    lo = start
    hi = last
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if t >= knots[mid]:
            lo = mid
        else:
            hi = mid
    dt = t - knots[lo]
    value = y[lo] + dt * (b[lo] + dt * (c[lo] + dt * d[lo]))
    slope = b[lo] + dt * (2.0 * c[lo] + 3.0 * d[lo] * dt)
    return value, slope


@dataclass(frozen=True)
class JointFunction:
    """f(q) = offset + gain * s(sign * q): a source spline s in the coordinate of ``joint``.

    knots, values: the source spline (its own coordinate, e.g. gait2392's
    knee_angle in rad; values in m). sign maps Human 36's angle to the source
    coordinate; gain (scale, frame sign) and offset (m) map the value.
    """

    joint: str
    knots: tuple[float, ...]
    values: tuple[float, ...]
    sign: float = 1.0
    gain: float = 1.0
    offset: float = 0.0

    def coefficients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the FMM spline coefficients b, c, d of the source spline."""
        return fmm_spline(self.knots, self.values, f'{self.joint} spline')

    def evaluate(self, q_rad: float) -> tuple[float, float]:
        """(f, df/dq) at Human 36 angle q (rad): m, m/rad."""
        b, c, d = self.coefficients()
        x = np.asarray(self.knots)
        y = np.asarray(self.values)
        value, slope = spline_at(x, y, b, c, d, 0, len(x), self.sign * q_rad)
        return self.offset + self.gain * value, self.gain * self.sign * slope


# ---- Path description ----------------------------------------------------------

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
class DemarParameters:
    """The DEMAR parameters of one muscle scaled by :func:`demar_parameters` (SI units).

    f_m (N), k_m (N/m), k_s (N/m), l_c0 (m), l0 (m).
    """

    name: str
    f_m: float
    k_m: float
    k_s: float
    l_c0: float
    l0: float

    def overrides(self) -> dict[str, float]:
        """Return the five values and the RK4 sub-step, by MuscleParams field names.

        The sub-step is PATH_MUSCLE_H_MAX_S; the names are those of
        fes_sim.muscle's MuscleParams.
        """
        return {'f_m': self.f_m, 'k_m': self.k_m, 'k_s': self.k_s, 'l_c0': self.l_c0,
                'l0': self.l0, 'h_max_s': PATH_MUSCLE_H_MAX_S}


# ---- Compiled kernel -------------------------------------------------------------

class PathArrays(NamedTuple):
    """The flat arrays :func:`path_kinematics` reads (built by :class:`PathGeometry`).

    Joints (n_j, parents first): j_q index in JOINT_NAMES, j_parent (index in
    these joints, -1 = pelvis), j_origin (m) and j_axis (unit) in the parent
    frame, j_trans (n_j, 3) spline index of the joint's translation (m) per
    axis or -1, j_anc (n_j, MAX_DEPTH) the joint and its ancestors (-1 pad).
    Points (n_p): p_frame (joint whose child frame holds it, -1 = pelvis),
    p_pos (m), p_spline (n_p, 3) spline index per coordinate or -1, p_cond
    (joint of the active range or -1), p_lo, p_hi (rad). Muscles: m_start
    (n_m + 1) offsets into the points. Splines: s_knots, s_y, s_b, s_c, s_d
    (flat), s_start, s_n, s_joint (index in these joints), s_sign, s_gain,
    s_offset.
    """

    j_q: np.ndarray
    j_parent: np.ndarray
    j_origin: np.ndarray
    j_axis: np.ndarray
    j_trans: np.ndarray
    j_anc: np.ndarray
    p_frame: np.ndarray
    p_pos: np.ndarray
    p_spline: np.ndarray
    p_cond: np.ndarray
    p_lo: np.ndarray
    p_hi: np.ndarray
    m_start: np.ndarray
    s_knots: np.ndarray
    s_y: np.ndarray
    s_b: np.ndarray
    s_c: np.ndarray
    s_d: np.ndarray
    s_start: np.ndarray
    s_n: np.ndarray
    s_joint: np.ndarray
    s_sign: np.ndarray
    s_gain: np.ndarray
    s_offset: np.ndarray


@njit(cache=True, nogil=True, inline='always')
def _function_at(a, s, q):
    """(value, d value / d q_joint) of spline function s at the 36 joint angles q."""
    angle = q[a.j_q[a.s_joint[s]]]
    value, slope = spline_at(a.s_knots, a.s_y, a.s_b, a.s_c, a.s_d, a.s_start[s], a.s_n[s],
                             a.s_sign[s] * angle)
    return a.s_offset[s] + a.s_gain[s] * value, a.s_gain[s] * a.s_sign[s] * slope


class PathWork(NamedTuple):
    """Work arrays of :func:`path_kinematics_into`, made by :func:`path_work`.

    The joint frames (world): rot (n_j, 3, 3), org (n_j, 3), axw (n_j, 3) the
    joint axes, dtr (n_j, 3) d origin / d q_j from the joint's translation;
    per point of one muscle: xs (MAX_POINTS, 3) positions, dpos (MAX_POINTS,
    3) slopes of moving points, idx (MAX_POINTS,) point indices; grad (n_j,)
    dL/dq per chain joint; loc, dloc (3,) scratch.
    """

    rot: np.ndarray
    org: np.ndarray
    axw: np.ndarray
    dtr: np.ndarray
    xs: np.ndarray
    dpos: np.ndarray
    idx: np.ndarray
    grad: np.ndarray
    loc: np.ndarray
    dloc: np.ndarray


@njit(cache=True, nogil=True)
def path_work(n_j):
    """Return a :class:`PathWork` for ``n_j`` chain joints."""
    return PathWork(np.empty((n_j, 3, 3)), np.empty((n_j, 3)), np.empty((n_j, 3)),
                    np.zeros((n_j, 3)), np.empty((MAX_POINTS, 3)), np.empty((MAX_POINTS, 3)),
                    np.empty(MAX_POINTS, dtype=np.int64), np.zeros(n_j), np.empty(3),
                    np.empty(3))


@njit(cache=True, nogil=True)
def path_kinematics(q, v, a, lengths, dl_dt, moment_arms):
    """Muscle lengths, their rates and moment arms, in place; returns 0 (or 1: bad path).

    q, v (36,): joint angles (rad) and rates (rad/s) over JOINT_NAMES; a: the
    PathArrays. Writes lengths (n_m,) m, dl_dt (n_m,) m/s and moment_arms
    (n_m, 36) m (r = -dL/dq; only the joints of the path chain are written,
    the caller zeroes the rest once). Returns 1 if two consecutive active
    points coincide (no direction; the path data are wrong), else 0.
    """
    n_j = a.j_q.shape[0]
    return path_kinematics_into(q, v, a, np.arange(n_j), np.arange(a.m_start.shape[0] - 1),
                                path_work(n_j), lengths, dl_dt, moment_arms)


@njit(cache=True, nogil=True)
def path_kinematics_into(q, v, a, joints, muscles, w, lengths, dl_dt, moment_arms):
    """:func:`path_kinematics` for some joint frames and some muscles, in work arrays ``w``.

    joints: the chain joints whose frames are computed into ``w`` (parents
    before children; the others keep the frames ``w`` holds); muscles: the
    muscles whose length, rate and moment arms are written (the others'
    entries are left). Each muscle's numbers are those of
    :func:`path_kinematics` (the same arithmetic) when ``w`` holds every
    frame at q. Returns 1 if two consecutive active points coincide, else 0.
    """
    n_j = a.j_q.shape[0]
    rot, org, axw, dtr, xs, dpos, idx, grad, loc, dloc = w
    for jj in range(joints.shape[0]):
        j = joints[jj]
        p = a.j_parent[j]
        for k in range(3):
            loc[k] = a.j_origin[j, k]
            dloc[k] = 0.0
            s = a.j_trans[j, k]
            if s >= 0:
                val, slope = _function_at(a, s, q)
                loc[k] += val
                dloc[k] = slope
        theta = q[a.j_q[j]]
        ux, uy, uz = a.j_axis[j, 0], a.j_axis[j, 1], a.j_axis[j, 2]
        ct = math.cos(theta)
        st = math.sin(theta)
        vt = 1.0 - ct
        r00 = ct + ux * ux * vt
        r01 = ux * uy * vt - uz * st
        r02 = ux * uz * vt + uy * st
        r10 = uy * ux * vt + uz * st
        r11 = ct + uy * uy * vt
        r12 = uy * uz * vt - ux * st
        r20 = uz * ux * vt - uy * st
        r21 = uz * uy * vt + ux * st
        r22 = ct + uz * uz * vt
        if p < 0:
            for k in range(3):
                org[j, k] = loc[k]
                axw[j, k] = a.j_axis[j, k]
                dtr[j, k] = dloc[k]
            rot[j, 0, 0], rot[j, 0, 1], rot[j, 0, 2] = r00, r01, r02
            rot[j, 1, 0], rot[j, 1, 1], rot[j, 1, 2] = r10, r11, r12
            rot[j, 2, 0], rot[j, 2, 1], rot[j, 2, 2] = r20, r21, r22
        else:
            for k in range(3):
                pk0, pk1, pk2 = rot[p, k, 0], rot[p, k, 1], rot[p, k, 2]
                org[j, k] = org[p, k] + pk0 * loc[0] + pk1 * loc[1] + pk2 * loc[2]
                axw[j, k] = pk0 * ux + pk1 * uy + pk2 * uz
                dtr[j, k] = pk0 * dloc[0] + pk1 * dloc[1] + pk2 * dloc[2]
                rot[j, k, 0] = pk0 * r00 + pk1 * r10 + pk2 * r20
                rot[j, k, 1] = pk0 * r01 + pk1 * r11 + pk2 * r21
                rot[j, k, 2] = pk0 * r02 + pk1 * r12 + pk2 * r22
    status = 0
    for mm in range(muscles.shape[0]):
        m = muscles[mm]
        # Active points, their world positions and, for moving points, world slopes.
        n_act = 0
        for i in range(a.m_start[m], a.m_start[m + 1]):
            c = a.p_cond[i]
            if c >= 0:
                angle = q[a.j_q[c]]
                if angle < a.p_lo[i] or angle > a.p_hi[i]:
                    continue
            for k in range(3):
                s = a.p_spline[i, k]
                if s >= 0:
                    val, slope = _function_at(a, s, q)
                    loc[k] = val
                    dloc[k] = slope
                else:
                    loc[k] = a.p_pos[i, k]
                    dloc[k] = 0.0
            f = a.p_frame[i]
            for k in range(3):
                if f < 0:
                    xs[n_act, k] = loc[k]
                    dpos[n_act, k] = dloc[k]
                else:
                    xs[n_act, k] = (org[f, k] + rot[f, k, 0] * loc[0]
                                    + rot[f, k, 1] * loc[1] + rot[f, k, 2] * loc[2])
                    dpos[n_act, k] = (rot[f, k, 0] * dloc[0] + rot[f, k, 1] * dloc[1]
                                      + rot[f, k, 2] * dloc[2])
            idx[n_act] = i
            n_act += 1
        for j in range(n_j):
            grad[j] = 0.0
        total = 0.0
        # u_in of point 0 is zero; walk the segments, adding (u_in - u_out) . dx/dq per point.
        uin0, uin1, uin2 = 0.0, 0.0, 0.0
        for k in range(n_act):
            if k + 1 < n_act:
                d0 = xs[k + 1, 0] - xs[k, 0]
                d1 = xs[k + 1, 1] - xs[k, 1]
                d2 = xs[k + 1, 2] - xs[k, 2]
                seg = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                if seg <= 0.0:
                    status = 1
                    seg = 1.0
                total += seg
                uo0, uo1, uo2 = d0 / seg, d1 / seg, d2 / seg
            else:
                uo0, uo1, uo2 = 0.0, 0.0, 0.0
            g0, g1, g2 = uin0 - uo0, uin1 - uo1, uin2 - uo2
            i = idx[k]
            f = a.p_frame[i]
            if f >= 0:
                for depth in range(MAX_DEPTH):
                    j = a.j_anc[f, depth]
                    if j < 0:
                        break
                    # dx/dq_j = dT_j + a_j x (x - o_j)
                    rx = xs[k, 0] - org[j, 0]
                    ry = xs[k, 1] - org[j, 1]
                    rz = xs[k, 2] - org[j, 2]
                    cx = axw[j, 1] * rz - axw[j, 2] * ry + dtr[j, 0]
                    cy = axw[j, 2] * rx - axw[j, 0] * rz + dtr[j, 1]
                    cz = axw[j, 0] * ry - axw[j, 1] * rx + dtr[j, 2]
                    grad[j] += g0 * cx + g1 * cy + g2 * cz
            s = a.p_spline[i, 0]
            if s >= 0:
                j = a.s_joint[s]
                grad[j] += g0 * dpos[k, 0] + g1 * dpos[k, 1] + g2 * dpos[k, 2]
            uin0, uin1, uin2 = uo0, uo1, uo2
        lengths[m] = total
        rate = 0.0
        for j in range(n_j):
            moment_arms[m, a.j_q[j]] = -grad[j]
            rate += grad[j] * v[a.j_q[j]]
        dl_dt[m] = rate
    return status


def moving_parts(arrays: PathArrays, free_columns: Sequence[int]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Return (chain joints, muscles) whose frames or paths move with the joints ``free_columns``.

    free_columns: columns in JOINT_NAMES of the joints that move (the others
    hold their angle). A joint frame moves if its own angle, a translation
    spline's angle or its parent's frame does; a muscle moves if a point sits
    in a moving frame, or its active range or a spline follows a moving
    angle. The rest stay where they are: :func:`path_kinematics_into` needs
    them computed once. Both int64 arrays, in order (parents first).
    """
    free = {int(c) for c in free_columns}

    def follows(spline: int) -> bool:
        return spline >= 0 and int(arrays.j_q[arrays.s_joint[spline]]) in free

    moving = np.zeros(len(arrays.j_q), dtype=bool)
    for j in range(len(arrays.j_q)):
        parent = arrays.j_parent[j]
        moving[j] = (int(arrays.j_q[j]) in free or any(follows(s) for s in arrays.j_trans[j])
                     or (parent >= 0 and moving[parent]))
    muscles = []
    for m in range(len(arrays.m_start) - 1):
        for i in range(arrays.m_start[m], arrays.m_start[m + 1]):
            frame, cond = arrays.p_frame[i], arrays.p_cond[i]
            if ((frame >= 0 and moving[frame]) or (cond >= 0 and int(arrays.j_q[cond]) in free)
                    or any(follows(s) for s in arrays.p_spline[i])):
                muscles.append(m)
                break
    return np.flatnonzero(moving).astype(np.int64), np.array(muscles, dtype=np.int64)


@njit(cache=True, nogil=True)
def path_torques(moment_arms, forces, tau):
    """Joint torques tau = R^T F in place: tau (36,) N m from R (n_m, 36) m and F (n_m,) N."""
    for k in range(tau.shape[0]):
        acc = 0.0
        for i in range(forces.shape[0]):
            acc += moment_arms[i, k] * forces[i]
        tau[k] = acc


# Packed form: the same arrays in one int64 and one float64 vector, so that a
# call from Python unboxes three arrays instead of a tuple of 24 (numba's
# dispatch cost grows with every argument array: about 6 us for the tuple).
_INT_FIELDS = ('j_q', 'j_parent', 'j_trans', 'j_anc', 'p_frame', 'p_spline', 'p_cond',
               'm_start', 's_start', 's_n', 's_joint')
_FLOAT_FIELDS = ('j_origin', 'j_axis', 'p_pos', 'p_lo', 'p_hi', 's_knots', 's_y', 's_b', 's_c',
                 's_d', 's_sign', 's_gain', 's_offset')
_HEADER = 5   # n_j, n_p, n_m, n_s, n_knots


def pack(arrays: PathArrays) -> tuple[np.ndarray, np.ndarray]:
    """Return (ints, floats): the PathArrays flattened for :func:`path_kinematics_packed`."""
    header = [len(arrays.j_q), len(arrays.p_frame), len(arrays.m_start) - 1,
              len(arrays.s_start), len(arrays.s_knots)]
    ints = np.concatenate([np.array(header, dtype=np.int64)]
                          + [np.ravel(getattr(arrays, f)).astype(np.int64) for f in _INT_FIELDS])
    floats = np.concatenate([np.ravel(getattr(arrays, f)).astype(float) for f in _FLOAT_FIELDS])
    return ints, floats


@njit(cache=True, nogil=True, inline='always')
def _take(flat, at, n):
    return flat[at:at + n], at + n


@njit(cache=True, nogil=True)
def unpack(ints, floats):
    """Rebuild the PathArrays (views, no copies) from :func:`pack`'s two vectors."""
    n_j, n_p, n_m, n_s, n_k = ints[0], ints[1], ints[2], ints[3], ints[4]
    at = _HEADER
    j_q, at = _take(ints, at, n_j)
    j_parent, at = _take(ints, at, n_j)
    j_trans, at = _take(ints, at, 3 * n_j)
    j_anc, at = _take(ints, at, MAX_DEPTH * n_j)
    p_frame, at = _take(ints, at, n_p)
    p_spline, at = _take(ints, at, 3 * n_p)
    p_cond, at = _take(ints, at, n_p)
    m_start, at = _take(ints, at, n_m + 1)
    s_start, at = _take(ints, at, n_s)
    s_n, at = _take(ints, at, n_s)
    s_joint, at = _take(ints, at, n_s)
    at = 0
    j_origin, at = _take(floats, at, 3 * n_j)
    j_axis, at = _take(floats, at, 3 * n_j)
    p_pos, at = _take(floats, at, 3 * n_p)
    p_lo, at = _take(floats, at, n_p)
    p_hi, at = _take(floats, at, n_p)
    s_knots, at = _take(floats, at, n_k)
    s_y, at = _take(floats, at, n_k)
    s_b, at = _take(floats, at, n_k)
    s_c, at = _take(floats, at, n_k)
    s_d, at = _take(floats, at, n_k)
    s_sign, at = _take(floats, at, n_s)
    s_gain, at = _take(floats, at, n_s)
    s_offset, at = _take(floats, at, n_s)
    return PathArrays(j_q, j_parent, j_origin.reshape((n_j, 3)), j_axis.reshape((n_j, 3)),
                      j_trans.reshape((n_j, 3)), j_anc.reshape((n_j, MAX_DEPTH)), p_frame,
                      p_pos.reshape((n_p, 3)), p_spline.reshape((n_p, 3)), p_cond, p_lo, p_hi,
                      m_start, s_knots, s_y, s_b, s_c, s_d, s_start, s_n, s_joint, s_sign,
                      s_gain, s_offset)


@njit(cache=True, nogil=True)
def path_kinematics_packed(q, v, ints, floats, lengths, dl_dt, moment_arms):
    """:func:`path_kinematics` on :func:`pack`'s (ints, floats): the cheap call from Python."""
    return path_kinematics(q, v, unpack(ints, floats), lengths, dl_dt, moment_arms)


# ---- Loading and building --------------------------------------------------------

def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{where} must be a number, got {value!r}')
    if not math.isfinite(float(value)):
        raise ValueError(f'{where} must be finite, got {value!r}')
    return float(value)


def _vector(where: str, value: Any, n: int = 3) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f'{where} must be a list of {n} numbers, got {value!r}')
    return tuple(_number(f'{where}[{i}]', x) for i, x in enumerate(value))


def _numbers(where: str, value: Any) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or not value:
        raise ValueError(f'{where} must be a non-empty list of numbers, got {value!r}')
    return tuple(_number(f'{where}[{i}]', x) for i, x in enumerate(value))


def _mapping(where: str, value: Any, keys: Sequence[str], required: Sequence[str]) -> Mapping:
    if not isinstance(value, Mapping):
        raise ValueError(f'{where} must be a mapping, got {value!r}')
    for key in value:
        if key not in keys:
            raise ValueError(f'{where}.{key} unknown; known: {", ".join(sorted(keys))}')
    for key in required:
        if key not in value:
            raise ValueError(f'{where}.{key} is missing')
    return value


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


def _parse_spline(where: str, data: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    data = _mapping(where, data, ('knots', 'values'), ('knots', 'values'))
    knots = _numbers(f'{where}.knots', data['knots'])
    values = _numbers(f'{where}.values', data['values'])
    fmm_spline(knots, values, where)   # validates
    return knots, values


def parse_source(data: Any) -> SourceModel:
    """Parse the ``source`` mapping of the lower-limb file; ValueError names the field."""
    keys = ('model', 'file', 'citation', 'mass_kg', 'hip_midpoint_m', 'hip_width_m',
            'tibia_length_m', 'talus_to_calcn_m', 'knee_translation')
    # ankle_axis: used only by fes_sim.body.gait2392 (the validation reference).
    data = _mapping('source', data, keys + ('ankle_axis',), keys[3:])
    knee = _mapping('source.knee_translation', data['knee_translation'], ('x', 'y'), ('x', 'y'))
    mass = _number('source.mass_kg', data['mass_kg'])
    width = _number('source.hip_width_m', data['hip_width_m'])
    tibia = _number('source.tibia_length_m', data['tibia_length_m'])
    for name, value in (('mass_kg', mass), ('hip_width_m', width), ('tibia_length_m', tibia)):
        if value <= 0.0:
            raise ValueError(f'source.{name} must be > 0, got {value!r}')
    return SourceModel(str(data.get('model', '')), mass,
                       _vector('source.hip_midpoint_m', data['hip_midpoint_m']),  # type: ignore
                       width, tibia,
                       _vector('source.talus_to_calcn_m',  # type: ignore
                               data['talus_to_calcn_m']),
                       _parse_spline('source.knee_translation.x', knee['x']),
                       _parse_spline('source.knee_translation.y', knee['y']))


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


def _map_point(body: str, location: Sequence[float], source: SourceModel,
               scales: SegmentScales) -> np.ndarray:
    """Map a right-side source point in its body frame to the Human 36 segment frame (m)."""
    p = np.asarray(location, dtype=float)
    if body == 'pelvis':
        p = p - np.asarray(source.hip_midpoint_m)
    elif body == 'tibia':
        pass   # the tibia origin is the knee centre of the path chain (with its translation)
    elif body == 'calcn':
        p = p + np.asarray(source.talus_to_calcn_m)   # talus origin = ankle centre
    return scales.of(body) * (SOURCE_TO_BODY @ p)


def _parse_point(where: str, data: Any, side: str, source: SourceModel,
                 scales: SegmentScales) -> PathPoint:
    keys = ('body', 'location_m', 'active_when', 'range_rad', 'moving_with', 'x', 'y', 'z')
    data = _mapping(where, data, keys, ('body',))
    body = data['body']
    if body not in SOURCE_BODIES:
        raise ValueError(f'{where}.body {body!r} unknown; known: {", ".join(SOURCE_BODIES)}')
    segment = SOURCE_BODIES[body]
    segment = segment if segment == 'pelvis' else f'{side}_{segment}'
    mirror = MIRROR if side == 'left' else np.ones(3)
    active = None
    if 'active_when' in data or 'range_rad' in data:
        coord = data.get('active_when')
        if coord not in SOURCE_COORDINATES:
            raise ValueError(f'{where}.active_when {coord!r} unknown; known: '
                             f'{", ".join(SOURCE_COORDINATES)}')
        low, high = _vector(f'{where}.range_rad', data.get('range_rad'), 2)
        if low > high:
            raise ValueError(f'{where}.range_rad must be [lower, upper], got {[low, high]}')
        joint, sign = SOURCE_COORDINATES[coord]
        bounds = sorted((sign * low, sign * high))
        active = (f'{side}_{joint}', bounds[0], bounds[1])
    if 'moving_with' in data:
        coord = data['moving_with']
        if coord not in SOURCE_COORDINATES:
            raise ValueError(f'{where}.moving_with {coord!r} unknown; known: '
                             f'{", ".join(SOURCE_COORDINATES)}')
        if 'location_m' in data:
            raise ValueError(f'{where}: a moving point has x, y, z splines, not location_m')
        joint, sign = SOURCE_COORDINATES[coord]
        splines = [_parse_spline(f'{where}.{axis}', data.get(axis)) for axis in 'xyz']
        offset = _map_point(body, (0.0, 0.0, 0.0), source, scales)
        # H36 axis k takes source axis src[k] with sign sgn[k] (rows of SOURCE_TO_BODY).
        functions = []
        for k in range(3):
            src = int(np.flatnonzero(SOURCE_TO_BODY[k])[0])
            gain = scales.of(body) * SOURCE_TO_BODY[k, src] * mirror[k]
            knots, values = splines[src]
            functions.append(JointFunction(f'{side}_{joint}', knots, values, sign, gain,
                                           offset[k] * mirror[k]))
        return PathPoint(segment, (0.0, 0.0, 0.0), tuple(functions), active)  # type: ignore
    if 'location_m' not in data:
        raise ValueError(f'{where}.location_m is missing')
    position = _map_point(body, _vector(f'{where}.location_m', data['location_m']), source,
                          scales) * mirror
    return PathPoint(segment, tuple(float(x) for x in position), None, active)  # type: ignore


def parse_properties(name: str, data: Mapping[str, Any]) -> MuscleProperties:
    """Parse a muscle's properties from its mapping in the lower-limb file."""
    where = f'muscles.{name}'
    f = _number(f'{where}.max_isometric_force_n', data.get('max_isometric_force_n'))
    l_opt = _number(f'{where}.optimal_fibre_length_m', data.get('optimal_fibre_length_m'))
    l_ts = _number(f'{where}.tendon_slack_length_m', data.get('tendon_slack_length_m'))
    penn = _number(f'{where}.pennation_at_optimal_rad', data.get('pennation_at_optimal_rad'))
    for key, value in (('max_isometric_force_n', f), ('optimal_fibre_length_m', l_opt),
                       ('tendon_slack_length_m', l_ts)):
        if value <= 0.0:
            raise ValueError(f'{where}.{key} must be > 0, got {value!r}')
    heads = data.get('heads_n')
    if not isinstance(heads, Mapping) or not heads:
        raise ValueError(f'{where}.heads_n must map source muscles to their forces (N)')
    heads = {str(k): _number(f'{where}.heads_n.{k}', v) for k, v in heads.items()}
    path_of = data.get('path_of')
    if path_of not in heads:
        raise ValueError(f'{where}.path_of {path_of!r} must be one of heads_n')
    if not math.isclose(sum(heads.values()), f, rel_tol=1e-9, abs_tol=1e-6):
        raise ValueError(f'{where}.max_isometric_force_n {f} differs from the sum of '
                         f'heads_n {sum(heads.values())}')
    return MuscleProperties(name, f, l_opt, l_ts, penn, heads, str(path_of))


MUSCLE_KEYS = ('heads_n', 'path_of', 'max_isometric_force_n', 'optimal_fibre_length_m',
               'tendon_slack_length_m', 'pennation_at_optimal_rad', 'points', 'mirror_of')


def read_config(path: 'str | Path' = DEFAULT_CONFIG) -> Mapping[str, Any]:
    """Read the lower-limb YAML file as a mapping."""
    import yaml   # only needed for files
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, Mapping):
        raise ValueError(f'{path}: the lower-limb file must be a mapping')
    return data


# Geometries built in this process, by (repr of the mapping, subject), oldest first, and how
# many are kept [chosen: a sweep or a study uses a few subjects and muscle sets at a time].
_BUILT: dict = {}
BUILT_GEOMETRIES_KEPT = 16


class PathGeometry:
    """Muscle paths of both legs, scaled to one subject, with a compiled evaluation.

    Build with :meth:`from_config` / :meth:`from_yaml`. Attributes:
    ``muscle_names``, ``paths`` (MusclePathSpec per muscle), ``properties``
    (source MuscleProperties per muscle), ``scales`` (SegmentScales),
    ``anthropometry``, ``source``, ``arrays`` (PathArrays for
    :func:`path_kinematics`), ``packed`` ((ints, floats) for
    :func:`path_kinematics_packed`), ``joint_names`` (JOINT_NAMES: the order of q, v
    and of the moment-arm columns).
    """

    def __init__(self, paths: Sequence[MusclePathSpec], properties: Sequence[MuscleProperties],
                 anthropometry: Anthropometry, source: SourceModel,
                 config: Mapping[str, Any]) -> None:
        if not paths:
            raise ValueError('muscles: at least one muscle is needed')
        self.paths: tuple[MusclePathSpec, ...] = tuple(paths)
        self.muscle_names: tuple[str, ...] = tuple(p.name for p in paths)
        if len(set(self.muscle_names)) != len(self.muscle_names):
            raise ValueError(f'muscles: a name is repeated in {list(self.muscle_names)}')
        self.properties: tuple[MuscleProperties, ...] = tuple(properties)
        self.anthropometry = anthropometry
        self.source = source
        self.config = config
        self.scales = SegmentScales.between(source, anthropometry)
        self.joint_names = JOINT_NAMES
        self.knee_translations = {side: self._knee_translation(side) for side in SIDES}
        self.arrays = self._build_arrays()
        self.packed = pack(self.arrays)

    # -- construction --
    @classmethod
    def from_config(cls, config: Mapping[str, Any],
                    anthropometry: Optional[Anthropometry] = None) -> 'PathGeometry':
        """From the lower-limb mapping (``source`` and ``muscles``); ValueError names a field.

        Built once per process for an equal mapping (by its ``repr``: the same
        keys in the same order, the same values and types) and subject: the
        result is shared, to be read and never changed (a sweep's cases, an
        environment's episodes, the scaled and unscaled geometry of one
        scenario build it again and again).
        """
        anthro = anthropometry if anthropometry is not None else Anthropometry.from_subject()
        key = (repr(config), anthro)
        built = _BUILT.get(key)
        if built is None:
            built = cls._from_config(copy.deepcopy(config), anthro)
            _BUILT[key] = built
            while len(_BUILT) > BUILT_GEOMETRIES_KEPT:
                _BUILT.pop(next(iter(_BUILT)))
        return built

    @classmethod
    def _from_config(cls, config: Mapping[str, Any], anthro: Anthropometry) -> 'PathGeometry':
        if not isinstance(config, Mapping):
            raise ValueError('lower-limb configuration must be a mapping')
        for key in ('source', 'muscles'):
            if key not in config:
                raise ValueError(f'lower-limb configuration: {key} is missing')
        source = parse_source(config['source'])
        scales = SegmentScales.between(source, anthro)
        muscles = config['muscles']
        if not isinstance(muscles, Mapping) or not muscles:
            raise ValueError('muscles must map muscle names to their paths')
        paths, props = [], []
        for name, data in muscles.items():
            where = f'muscles.{name}'
            side = str(name).split('_', 1)[0]
            if side not in SIDES:
                raise ValueError(f'{where}: a name starts with right_ or left_')
            data = _mapping(where, data, MUSCLE_KEYS, ())
            if 'mirror_of' in data:
                other = data['mirror_of']
                if other not in muscles or 'mirror_of' in muscles[other]:
                    raise ValueError(f'{where}.mirror_of {other!r} must name a muscle given '
                                     f'in full')
                if set(data) != {'mirror_of'}:
                    raise ValueError(f'{where}: a mirrored muscle has only mirror_of')
                data = muscles[other]
            points = data.get('points')
            if not isinstance(points, list) or len(points) < 2:
                raise ValueError(f'{where}.points must list at least 2 points')
            if len(points) > MAX_POINTS:
                raise ValueError(f'{where}.points: at most {MAX_POINTS} points')
            paths.append(MusclePathSpec(name, tuple(
                _parse_point(f'{where}.points[{i}]', p, side, source, scales)
                for i, p in enumerate(points))))
            props.append(parse_properties(name, data))
        return cls(paths, props, anthro, source, config)

    @classmethod
    def from_yaml(cls, path: 'str | Path' = DEFAULT_CONFIG,
                  anthropometry: Optional[Anthropometry] = None) -> 'PathGeometry':
        """From a lower-limb YAML file (default config/lower_limb.yaml)."""
        return cls.from_config(read_config(path), anthropometry)

    def _knee_translation(self, side: str) -> tuple[Optional[JointFunction], ...]:
        """Return the source knee translation in the thigh frame, minus the hinge origin (m).

        delta(q) = s_femur * map(t(-q)) - knee origin: x from the source x,
        z from the source y; y (the source z) is zero.
        """
        s = self.scales.femur
        knee = self.anthropometry.segment(f'{side}_shank').joint_origin_m
        joint = f'{side}_knee'
        sign = SOURCE_COORDINATES['knee_angle'][1]
        return (JointFunction(joint, *self.source.knee_x, sign, s, -knee[0]), None,
                JointFunction(joint, *self.source.knee_y, sign, s, -knee[2]))

    def _build_arrays(self) -> PathArrays:
        placements = {p.spec.name: p for p in joint_placements(self.anthropometry)}
        chain = [f'{side}_{j}' for side in SIDES for j in LEG_JOINTS]
        chain.sort(key=JOINT_NAMES.index)
        index = {name: k for k, name in enumerate(chain)}
        child_of = {placements[n].child_link: n for n in chain}
        funcs: list[JointFunction] = []

        def add(f: JointFunction) -> int:
            funcs.append(f)
            return len(funcs) - 1

        n_j = len(chain)
        j_parent = np.full(n_j, -1, dtype=np.int64)
        j_trans = np.full((n_j, 3), -1, dtype=np.int64)
        j_anc = np.full((n_j, MAX_DEPTH), -1, dtype=np.int64)
        for k, name in enumerate(chain):
            parent_link = placements[name].parent_link
            j_parent[k] = index[child_of[parent_link]] if parent_link in child_of else -1
            if name.endswith('_knee'):
                side = name.split('_', 1)[0]
                for axis, f in enumerate(self.knee_translations[side]):
                    if f is not None:
                        j_trans[k, axis] = add(f)
            anc, j = [], k
            while j >= 0:
                anc.append(j)
                j = int(j_parent[j])
            j_anc[k, :len(anc)] = anc
        points = [p for path in self.paths for p in path.points]

        def frame(segment: str) -> int:
            if segment == 'pelvis':
                return -1
            if segment not in child_of:
                raise ValueError(f'path point on segment {segment!r}: not a leg segment')
            return index[child_of[segment]]

        p_spline = np.full((len(points), 3), -1, dtype=np.int64)
        p_cond = np.full(len(points), -1, dtype=np.int64)
        p_lo = np.zeros(len(points))
        p_hi = np.zeros(len(points))
        for i, p in enumerate(points):
            if p.moving is not None:
                for k, f in enumerate(p.moving):
                    p_spline[i, k] = add(f)
            if p.active is not None:
                p_cond[i] = index[p.active[0]]
                p_lo[i], p_hi[i] = p.active[1], p.active[2]
        coeffs = [f.coefficients() for f in funcs]
        starts = np.cumsum([0] + [len(f.knots) for f in funcs])[:-1]
        return PathArrays(
            j_q=np.array([JOINT_NAMES.index(n) for n in chain], dtype=np.int64),
            j_parent=j_parent,
            j_origin=np.array([placements[n].origin_m for n in chain], dtype=float),
            j_axis=np.array([placements[n].spec.axis for n in chain], dtype=float),
            j_trans=j_trans, j_anc=j_anc,
            p_frame=np.array([frame(p.segment) for p in points], dtype=np.int64),
            p_pos=np.array([p.position_m for p in points], dtype=float).reshape(-1, 3),
            p_spline=p_spline, p_cond=p_cond, p_lo=p_lo, p_hi=p_hi,
            m_start=np.cumsum([0] + [len(path.points) for path in self.paths]).astype(np.int64),
            s_knots=np.concatenate([np.asarray(f.knots, dtype=float) for f in funcs]),
            s_y=np.concatenate([np.asarray(f.values, dtype=float) for f in funcs]),
            s_b=np.concatenate([c[0] for c in coeffs]),
            s_c=np.concatenate([c[1] for c in coeffs]),
            s_d=np.concatenate([c[2] for c in coeffs]),
            s_start=starts.astype(np.int64),
            s_n=np.array([len(f.knots) for f in funcs], dtype=np.int64),
            s_joint=np.array([index[f.joint] for f in funcs], dtype=np.int64),
            s_sign=np.array([f.sign for f in funcs], dtype=float),
            s_gain=np.array([f.gain for f in funcs], dtype=float),
            s_offset=np.array([f.offset for f in funcs], dtype=float))

    # -- evaluation --
    def _check(self, name: str, x: Any) -> np.ndarray:
        arr = np.ascontiguousarray(x, dtype=float)
        if arr.shape != (len(JOINT_NAMES),):
            raise ValueError(f'{name} must have shape ({len(JOINT_NAMES)},) over JOINT_NAMES, '
                             f'got {arr.shape}')
        if not np.all(np.isfinite(arr)):
            raise ValueError(f'{name} must be finite, got {arr}')
        return arr

    def kinematics(self, q: np.ndarray, v: Optional[np.ndarray] = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lengths (n_m,) m, dL/dt (n_m,) m/s, moment arms (n_m, 36) m) at q, v (36,).

        v defaults to zeros. New arrays each call (the compiled kernel itself
        writes in place: :func:`path_kinematics`).
        """
        q = self._check('q', q)
        v = np.zeros(len(JOINT_NAMES)) if v is None else self._check('v', v)
        lengths = np.empty(len(self.paths))
        rates = np.empty(len(self.paths))
        arms = np.zeros((len(self.paths), len(JOINT_NAMES)))
        if path_kinematics_packed(q, v, *self.packed, lengths, rates, arms):
            raise ValueError('muscle paths: two consecutive active points coincide')
        return lengths, rates, arms

    def lengths(self, q: np.ndarray) -> np.ndarray:
        """Return the muscle-tendon lengths, m, (n_m,) at the joint angles q (36,), rad."""
        return self.kinematics(q)[0]

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """Moment arms r = -dL/dq (n_m, 36), m, at q (36,), rad."""
        return self.kinematics(q)[2]

    def joint_torques(self, forces_n: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Joint torques tau = R(q)^T F (36,), N m, from muscle forces (n_m,), N."""
        forces = np.asarray(forces_n, dtype=float)
        if forces.shape != (len(self.paths),):
            raise ValueError(f'forces_n must have shape ({len(self.paths)},), got {forces.shape}')
        return self.moment_arms(q).T @ forces

    def reference_lengths(self, q: Optional[np.ndarray] = None) -> np.ndarray:
        """Path lengths at the reference posture (default: standing, all angles 0), m."""
        return self.lengths(np.zeros(len(JOINT_NAMES)) if q is None else q)

    def strains(self, q: np.ndarray, v: Optional[np.ndarray] = None,
                rest_lengths_m: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt) (n_m,), 1 and 1/s: eps = (L - L0) / L0, what the muscle model takes.

        L0: ``rest_lengths_m`` (m), default the standing lengths, so eps = 0
        standing (the engine takes each muscle's l0 instead, by default that of
        :func:`demar_parameters`).
        """
        l0 = self.reference_lengths() if rest_lengths_m is None else np.asarray(
            rest_lengths_m, dtype=float)
        if l0.shape != (len(self.paths),) or not np.all(l0 > 0.0):
            raise ValueError(f'rest_lengths_m must be {len(self.paths)} lengths > 0, got {l0}')
        lengths, rates, _ = self.kinematics(q, v)
        return lengths / l0 - 1.0, rates / l0

    def scaled_properties(self, force_mass_exponent: float = 2.0 / 3.0
                          ) -> tuple[ScaledProperties, ...]:
        """Return the muscle properties scaled to this subject, per muscle.

        Force: F_max * (M / M_source) ** force_mass_exponent (default 2/3:
        geometric similarity, force ~ cross-section ~ length^2 ~ M^(2/3)).
        Optimal fibre and tendon slack lengths: times L_subject / L_source of
        the path at the reference posture (the rule of OpenSim's scale tool,
        which keeps their ratio to the muscle-tendon length).
        """
        exponent = _number('force_mass_exponent', force_mass_exponent)
        if not 0.0 <= exponent <= 1.0:
            raise ValueError(f'force_mass_exponent must be in [0, 1], got {exponent!r}')
        f_scale = (self.anthropometry.mass_kg / self.source.mass_kg) ** exponent
        source = self.unscaled()
        l_subject = self.reference_lengths()
        l_source = source.reference_lengths()
        out = []
        for k, p in enumerate(self.properties):
            s = float(l_subject[k] / l_source[k])
            out.append(ScaledProperties(p.name, p.max_isometric_force_n * f_scale,
                                        p.optimal_fibre_length_m * s,
                                        p.tendon_slack_length_m * s, float(l_subject[k]),
                                        f_scale, s, p.pennation_at_optimal_rad))
        return tuple(out)

    def unscaled(self) -> 'PathGeometry':
        """Return the same paths on the source model's leg lengths (every segment scale 1).

        Hip width, femur and tibia lengths are the source model's: the
        reference for the length scale of the muscle properties.
        """
        return PathGeometry.from_config(self.config,
                                        source_anthropometry(self.source, self.anthropometry))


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


# ---- DEMAR parameters per muscle --------------------------------------------------

# The seed's quadriceps (seed Table 1): the reference of the scaling rule of k_m.
SEED_F_M_N = 500.0
SEED_K_M_N_PER_M = 1e4
SEED_L_C0_M = 0.082
# Tendon strain at maximal isometric force (1): 3.3 % [Zajac 1989, Crit Rev Biomed Eng
# 17:359, the generic tendon of Hill-type musculotendon models].
TENDON_STRAIN_AT_F_MAX = 0.033
# Largest RK4 sub-step of the lower-limb muscles' DEMAR model (s) [chosen: 1 ms, the
# scenarios' exchange step, so one sub-step per step between pulses and command edges;
# against h = 1e-5 s the force stays within 3e-6 of its peak and the joint angles within
# 3e-6 rad on the 18-muscle, knee-extension and kick scenarios (test_engine_paths.py)].
# The seed's muscles keep 0.5 ms (fes_sim.muscle.family).
PATH_MUSCLE_H_MAX_S = 1e-3


def demar_parameters(props: ScaledProperties) -> DemarParameters:
    """Return the DEMAR parameters of a muscle from its scaled human properties (the rule).

    f_m = F_max (N): the model's maximal force is the muscle's maximal
    isometric force. l_c0 = optimal fibre length (m): the contractile
    element's rest length (the seed's 8.2 cm quadriceps / 10.7 cm hamstrings
    are of the order of the source's vasti 8.4 cm and biceps femoris long
    head 10.9 cm). l0 = the muscle-tendon length with the fibres at their
    optimal length and the tendon slack, l_opt cos(pennation) + l_ts (m;
    Zajac 1989): where eps = 0 and, relaxed, eps_c = 0, the peak of the
    force-length curve (eq. 2). k_s, the series element, is the tendon's
    stiffness: it stretches by TENDON_STRAIN_AT_F_MAX (3.3 %) of l_ts at
    f_m, k_s = f_m / (0.033 l_ts) (Zajac 1989). k_m keeps the seed
    quadriceps' dimensionless ratio k_m l_c0 / f_m = 1e4 * 0.082 / 500 = 1.64,
    so it scales with the force and inversely with the fibre length. For
    every muscle of the lower-limb file k_s l_c0 > f_m (the seed's 1.64), so
    the denominator of the seed's eq. 4, (k_s + k_c) l_c0 - S F_c, stays
    positive up to F_c = f_m as it does for the seed.
    """
    f_m = props.max_isometric_force_n
    l_c0 = props.optimal_fibre_length_m
    k_m = SEED_K_M_N_PER_M * (f_m / SEED_F_M_N) * (SEED_L_C0_M / l_c0)
    k_s = f_m / (TENDON_STRAIN_AT_F_MAX * props.tendon_slack_length_m)
    return DemarParameters(props.name, f_m, k_m, k_s, l_c0, props.optimal_length_m)


# ---- Python reference (for tests) -------------------------------------------------

def _rotation(axis: Sequence[float], angle: float) -> np.ndarray:
    u = np.asarray(axis, dtype=float)
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def reference_kinematics(geometry: PathGeometry, q: np.ndarray, v: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`PathGeometry.kinematics` in plain Python over the path description.

    Homogeneous transforms per joint, the derivative per point as
    a_j x (x - o_j) plus the joint's translation slope, summed over segments
    as u . (dx_b - dx_a). For testing the compiled kernel, not for speed.
    """
    placements = joint_placements(geometry.anthropometry)
    by_child = {p.child_link: p for p in placements}
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)

    def chain_to(link: str) -> list:
        out = []
        while link != 'pelvis':
            p = by_child[link]
            out.append(p)
            link = p.parent_link
        return out[::-1]

    def frame(link: str) -> tuple[np.ndarray, np.ndarray, list]:
        rot = np.eye(3)
        org = np.zeros(3)
        joints = []
        for p in chain_to(link):
            j = JOINT_NAMES.index(p.spec.name)
            local = np.asarray(p.origin_m, dtype=float)
            dlocal = np.zeros(3)
            if p.spec.name.endswith('_knee'):
                side = p.spec.name.split('_', 1)[0]
                for k, f in enumerate(geometry.knee_translations[side]):
                    if f is None:
                        continue
                    value, slope = f.evaluate(q[j])
                    local[k] += value
                    dlocal[k] = slope
            org = org + rot @ local
            axis = rot @ np.asarray(p.spec.axis, dtype=float)
            joints.append((j, org.copy(), axis, rot @ dlocal))
            rot = rot @ _rotation(p.spec.axis, q[j])
        return rot, org, joints

    n_m = len(geometry.paths)
    lengths = np.zeros(n_m)
    arms = np.zeros((n_m, len(JOINT_NAMES)))
    for m, path in enumerate(geometry.paths):
        xs, jac = [], []
        for point in path.points:
            if not point.is_active(q):
                continue
            rot, org, joints = frame(point.segment)
            local, moving = point.location(q)
            x = org + rot @ local
            d = np.zeros((len(JOINT_NAMES), 3))
            for j, o_j, a_j, t_j in joints:
                d[j] += np.cross(a_j, x - o_j) + t_j
            if moving is not None:
                d[JOINT_NAMES.index(moving[0])] += rot @ moving[1]
            xs.append(x)
            jac.append(d)
        grad = np.zeros(len(JOINT_NAMES))
        for k in range(len(xs) - 1):
            seg = xs[k + 1] - xs[k]
            length = float(np.linalg.norm(seg))
            lengths[m] += length
            grad += (jac[k + 1] - jac[k]) @ (seg / length)
        arms[m] = -grad
    return lengths, -(arms @ v), arms


# ---- A scenario's paths, bound to a Body ------------------------------------------

def select(geometry_config: Mapping[str, Any], names: Sequence[str]) -> dict[str, Any]:
    """Return the lower-limb mapping with only the muscles ``names``, in that order.

    A mirrored muscle (``mirror_of``) takes the data of the muscle it mirrors,
    so the selection needs no other muscle. ValueError names an unknown muscle.
    """
    muscles = geometry_config.get('muscles')
    if not isinstance(muscles, Mapping):
        raise ValueError('muscles must map muscle names to their paths')
    chosen = {}
    for name in names:
        if name not in muscles:
            raise ValueError(f'no muscle path {name!r}; known: {sorted(muscles)}')
        data = muscles[name]
        if isinstance(data, Mapping) and 'mirror_of' in data:
            other = data['mirror_of']
            if other not in muscles:
                raise ValueError(f'muscles.{name}.mirror_of {other!r} must name a muscle given '
                                 f'in full')
            data = muscles[other]
        chosen[name] = data
    return {**geometry_config, 'muscles': chosen}


def default_parameters(geometry: PathGeometry) -> tuple[DemarParameters, ...]:
    """Return the DEMAR parameters of every muscle of ``geometry`` (muscle_names order).

    The rule of :func:`demar_parameters`.
    """
    return tuple(demar_parameters(p) for p in geometry.scaled_properties())


class MusclePaths:
    """A scenario's path geometry: the PathGeometry of its muscles and their rest lengths.

    rest_lengths_m (n_m,), m: each muscle's L0, eps = L / L0 - 1 (the
    scenario's l0 of each muscle, by default that of :func:`demar_parameters`). ``muscle_names`` in
    the scenario's order. :meth:`for_body` binds it to a Body, as
    :meth:`fes_sim.body.geometry.MuscleGeometry.for_body` does.
    """

    def __init__(self, geometry: PathGeometry, rest_lengths_m: Sequence[float]) -> None:
        l0 = np.array(rest_lengths_m, dtype=float)
        if l0.shape != (len(geometry.muscle_names),) or not np.all(np.isfinite(l0)) \
                or not np.all(l0 > 0.0):
            raise ValueError(f'rest_lengths_m must be {len(geometry.muscle_names)} finite '
                             f'lengths > 0 (m), got {rest_lengths_m!r}')
        self.geometry = geometry
        self.muscle_names = geometry.muscle_names
        self.rest_length_m = l0

    def for_body(self, body: Any) -> 'BodyPaths':
        """Bind the paths to a Body's state vectors (see :class:`BodyPaths`)."""
        return BodyPaths(self, body)


@njit(cache=True, nogil=True)
def path_strains(ints, floats, l0, position, velocity, eps, deps, moment_arms):
    """Write every muscle's strain and strain rate, and the moment arms, in place.

    eps = L / L0 - 1 (1), deps/dt = (dL/dt) / L0 (1/s); the moment arms
    (n_m, 36) m into ``moment_arms`` (zero outside the legs).

    position, velocity (36,): all joint angles (rad) and rates (rad/s),
    JOINT_NAMES order; l0 (n_m,) m. Returns :func:`path_kinematics`'s status.
    """
    n_m = l0.shape[0]
    return path_strains_into(ints, floats, l0, position, velocity, eps, deps, moment_arms,
                             np.empty(n_m), np.empty(n_m))


@njit(cache=True, nogil=True)
def path_strains_into(ints, floats, l0, position, velocity, eps, deps, moment_arms, lengths,
                      rates):
    """Write strains as :func:`path_strains` does, with the caller's work arrays.

    The muscle lengths (m) and rates (m/s) go into ``lengths`` and ``rates``
    (n_m,): no array is allocated, for a step loop.
    """
    status = path_kinematics_packed(position, velocity, ints, floats, lengths, rates,
                                    moment_arms)
    strains_of_lengths(l0, lengths, rates, eps, deps)
    return status


@njit(cache=True, nogil=True, inline='always')
def strains_of_lengths(l0, lengths, rates, eps, deps):
    """Write eps = L / L0 - 1 and deps/dt = (dL/dt) / L0 from lengths (m) and rates (m/s)."""
    for i in range(l0.shape[0]):
        eps[i] = lengths[i] / l0[i] - 1.0
        deps[i] = rates[i] / l0[i]


@njit(cache=True, nogil=True)
def path_joint_torques(ints, floats, forces, position, free, held, tau_free, tau_held):
    """Muscle torques tau = R(q)^T F on the free and the held joints, in place (N m).

    position (36,) rad: all joint angles; forces (n_m,) N; free, held: the
    joints' columns in JOINT_NAMES. Returns :func:`path_kinematics`'s status.
    """
    n_m = forces.shape[0]
    lengths = np.empty(n_m)
    rates = np.empty(n_m)
    arms = np.zeros((n_m, position.shape[0]))
    status = path_kinematics_packed(position, np.zeros(position.shape[0]), ints, floats,
                                    lengths, rates, arms)
    arm_torques(arms, forces, free, held, tau_free, tau_held)
    return status


@njit(cache=True, nogil=True)
def arm_torques(moment_arms, forces, free, held, tau_free, tau_held):
    """Write the torques tau = R^T F on the free and the held joints in place (N m).

    From the moment arms R (n_m, 36) m and the forces F (n_m,) N: the
    arithmetic of :func:`path_joint_torques`.
    """
    n_m = forces.shape[0]
    for j in range(free.shape[0]):
        acc = 0.0
        for i in range(n_m):
            acc += moment_arms[i, free[j]] * forces[i]
        tau_free[j] = acc
    for j in range(held.shape[0]):
        acc = 0.0
        for i in range(n_m):
            acc += moment_arms[i, held[j]] * forces[i]
        tau_held[j] = acc


class BodyPaths:
    """:class:`MusclePaths` bound to one Body: takes its q, v (nq,), (nv,) directly.

    The counterpart of :class:`fes_sim.body.geometry.BodyGeometry` for path
    geometry: :meth:`kinematics` gives (eps, deps/dt), :meth:`torques` the
    muscle torques on the free and held joints at the Body's q, both through
    the compiled :func:`path_strains` and :func:`path_joint_torques` that the
    engine's compiled sides call. ``path_terms`` holds their fixed arguments:
    (ints, floats, L0 (n_m,) m, free columns, held columns, posture (36,) rad,
    base_q, base_v).
    """

    def __init__(self, paths: MusclePaths, body: Any) -> None:
        if paths.geometry.anthropometry != body.anthropometry:
            raise ValueError('BodyPaths: the paths are scaled to another subject than the body')
        self.paths = paths
        self.body = body
        self.muscle_names = paths.muscle_names
        self.free_joint_names = body.free_joint_names
        self.held_joint_names = body.held_joint_names
        q0, _ = body.initial_state()
        ints, floats = paths.geometry.packed
        self.path_terms = (ints, floats, paths.rest_length_m, body.free_joint_index,
                           body.held_joint_index, body.joint_positions(q0),
                           body.nq - body.n_free, body.nv - body.n_free)
        self._q0 = q0

    def moving_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(chain joints, muscles) that the Body's free joints move, and the muscles they do not.

        :func:`moving_parts` of the paths on the free joints; int64 arrays.
        """
        joints, muscles = moving_parts(self.paths.geometry.arrays, self.body.free_joint_index)
        fixed = np.setdiff1d(np.arange(len(self.muscle_names)), muscles).astype(np.int64)
        return joints, muscles, fixed

    def affine_terms(self) -> None:
        """None: path moment arms depend on the joint angles (no affine form)."""
        return None

    def joint_vectors(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All 36 joint angles (rad) and rates (rad/s) from the Body's q, v (new arrays)."""
        return self.body.joint_positions(q), self.body.joint_velocities(v)

    def kinematics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt), each (n_muscles,), from the Body's q (nq,) and v (nv,)."""
        return self.kinematics_of_joints(*self.joint_vectors(q, v))

    def kinematics_of_joints(self, position: np.ndarray, velocity: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt), each (n_muscles,), from all 36 joint angles (rad) and rates."""
        ints, floats, l0 = self.path_terms[:3]
        position = np.ascontiguousarray(position, dtype=float)
        velocity = np.ascontiguousarray(velocity, dtype=float)
        eps = np.empty(len(l0))
        deps = np.empty(len(l0))
        arms = np.zeros((len(l0), len(JOINT_NAMES)))
        if path_strains(ints, floats, l0, position, velocity, eps, deps, arms):
            raise ValueError('muscle paths: two consecutive active points coincide')
        return eps, deps

    def torques(self, forces_n: np.ndarray,
                q: 'np.ndarray | None' = None) -> tuple[np.ndarray, np.ndarray]:
        """(tau on free joints (n_free,), tau on held joints (n_held,)), N m.

        At the Body's q (default: its initial posture).
        """
        ints, floats, _, free, held = self.path_terms[:5]
        position = self.body.joint_positions(self._q0 if q is None else q)
        tau_free = np.empty(len(free))
        tau_held = np.empty(len(held))
        if path_joint_torques(ints, floats, np.ascontiguousarray(forces_n, dtype=float),
                              position, free, held, tau_free, tau_held):
            raise ValueError('muscle paths: two consecutive active points coincide')
        return tau_free, tau_held
