"""The rider's legs on the crank: closed-form planar kinematics and compiled planar dynamics.

Each leg in the sagittal plane of the pelvis frame (x forward, z up; REP
103) is a two-link chain: the thigh on the hip flexion axis (-y), the shank
on the knee axis (+y), and the foot held rigid to the shank at a set ankle
dorsiflexion (an orthosis), so the pedal point is a fixed point of the
shank. Every axis is parallel to y, so the motion is exactly planar. A
vector (x, z) of a segment frame turns into the pelvis frame by the plane
rotation R(phi) (counterclockwise from x to z), with phi = q_h for the thigh
and phi = q_h - q_k for the shank (knee flexion positive turns the shank
backwards; :mod:`fes_sim.body.urdf`).

Kinematics (one leg). The pedal P(theta) = C + r e(theta) on the crank
circle; the hip H, the knee K = H + R(q_h) k, P = K + R(q_h - q_k) p (k the
knee in the thigh frame, p the pedal in the shank frame: ankle + R(ankle) *
pedal offset). With u(psi) = (sin psi, -cos psi) the direction at angle psi
from straight down (forward positive): H->K = L1 u(psi1), K->P = L2 u(psi2),
psi1 = q_h + g1, psi2 = q_h - q_k + g2 (g1, g2 the constant angles of k and
p in their frames). Closed-form inverse kinematics of the two-link chain,
knee forward (eps = psi1 - psi2 in (0, pi)):

    D = P - H, d = |D|, cos eps = (d^2 - L1^2 - L2^2) / (2 L1 L2),
    psi1 = atan2(D_x, -D_z) + atan2(L2 sin eps, L1 + L2 cos eps),  psi2 = psi1 - eps.

Exact derivatives with respect to the crank angle: with J = [L1 u'(psi1),
L2 u'(psi2)] (u' = (cos, sin)), J psi' = P', J psi'' = P'' + L1 u(psi1)
psi1'^2 + L2 u(psi2) psi2'^2, solved by Cramer's rule (det J = -L1 L2 sin
eps); q' and q'' follow linearly.

Dynamics (one leg, generalized coordinates q = (q_h, q_k)). In the absolute
angles phi1 = q_h, phi2 = q_h - q_k the kinetic energy is
1/2 M11 phi1'^2 + M12(D) phi1' phi2' + 1/2 M22 phi2'^2, D = phi2 - phi1, with
M11 = I1 + m2 |k|^2 (I1 the thigh about the hip axis), M22 = I2 (shank and
foot about the knee axis), M12 = A cos D + B sin D, A = m2 k.c2, B = m2
(k_z c2_x - k_x c2_z) (c2 the shank and foot COM in the shank frame). The
bias in phi is (M12' phi2'^2, -M12' phi1'^2) plus the gravity moments
-g.R(phi1) S (m1 c1 + m2 k) and -g.R(phi2) S (m2 c2) (S the quarter turn);
M and h in q are T^T M_phi T and T^T h_phi with phi = T q. The parameters
(masses, COM, inertias about the y axis, joint placements) are read once
from the Pinocchio model of the Human 36 body (:func:`leg_parameters`); the
tests check M and h against ``pinocchio.crba`` and ``pinocchio.rnea`` at
random states.
"""

import math
from typing import Any, Sequence

from numba import njit
import numpy as np

# The rider's free joints, in the order of the crank's compiled arrays (q, v, tau (4,)).
RIDER_JOINTS = ('right_hip_flexion', 'right_knee', 'left_hip_flexion', 'left_knee')
SIDES = ('right', 'left')

# Columns of a leg's parameter vector (leg_parameters: one row per side).
(L_HX, L_HZ, L_KX, L_KZ, L_PX, L_PZ, L_L1, L_G1, L_L2, L_G2, L_M11, L_M22, L_A, L_B,
 L_S1X, L_S1Z, L_S2X, L_S2Z, L_MASS, L_M1, L_C1X, L_C1Z, L_I1, L_M2, L_C2X, L_C2Z,
 L_I2) = range(27)
N_LEG = 27
# Columns of a leg's kinematic state (leg_kinematics): q, dq/dtheta, d2q/dtheta2.
K_QH, K_QK, K_DQH, K_DQK, K_DDQH, K_DDQK = range(6)
N_KIN = 6


def _planar(vector: Any) -> tuple[float, float]:
    return float(vector[0]), float(vector[2])


def leg_parameters(model: Any, full_model: Any, side: str, ankle_rad: float,
                   pedal_offset_m: Sequence[float]) -> np.ndarray:
    """Return the packed planar parameters of one leg (N_LEG,), read from Pinocchio.

    ``model``: the reduced model whose free joints are the hip flexion and
    knee of both legs (every other joint held; the foot merged into the
    shank body at the held ankle angle); ``full_model``: the 36-joint model,
    for the ankle's placement; ``ankle_rad``: the held ankle dorsiflexion;
    ``pedal_offset_m``: the pedal point in the foot frame (forward, up; m).
    ValueError if a joint placement is rotated or a body has an inertia
    product about y (the chain would not be planar).
    """
    hip = model.getJointId(f'{side}_hip_flexion')
    knee = model.getJointId(f'{side}_knee')
    if model.parents[knee] != hip or model.parents[hip] != 0:
        raise ValueError(f'leg_parameters: the {side} knee must hang on the {side} hip '
                         f'and the hip on the pelvis')
    for jid in (hip, knee):
        if not np.allclose(model.jointPlacements[jid].rotation, np.eye(3), atol=1e-12):
            raise ValueError(f'leg_parameters: joint {model.names[jid]} is rotated')
        inertia = model.inertias[jid].inertia
        if abs(inertia[0, 1]) > 1e-12 or abs(inertia[1, 2]) > 1e-12:
            raise ValueError(f'leg_parameters: body of {model.names[jid]} has an inertia '
                             f'product about y: the leg is not planar')
    ankle = full_model.jointPlacements[full_model.getJointId(f'{side}_ankle_dorsiflexion')]
    hx, hz = _planar(model.jointPlacements[hip].translation)
    kx, kz = _planar(model.jointPlacements[knee].translation)
    ax, az = _planar(ankle.translation)
    dx, dz = float(pedal_offset_m[0]), float(pedal_offset_m[1])
    ca, sa = math.cos(ankle_rad), math.sin(ankle_rad)
    # The ankle turns about -y: the plane rotation R(+ankle).
    px, pz = ax + ca * dx - sa * dz, az + sa * dx + ca * dz
    thigh, shank = model.inertias[hip], model.inertias[knee]
    m1, (c1x, c1z) = float(thigh.mass), _planar(thigh.lever)
    m2, (c2x, c2z) = float(shank.mass), _planar(shank.lever)
    i1 = float(thigh.inertia[1, 1]) + m1 * (c1x * c1x + c1z * c1z)
    i2 = float(shank.inertia[1, 1]) + m2 * (c2x * c2x + c2z * c2z)
    out = np.zeros(N_LEG)
    out[[L_HX, L_HZ, L_KX, L_KZ, L_PX, L_PZ]] = hx, hz, kx, kz, px, pz
    out[L_L1], out[L_G1] = math.hypot(kx, kz), math.atan2(kx, -kz)
    out[L_L2], out[L_G2] = math.hypot(px, pz), math.atan2(px, -pz)
    out[L_M11] = i1 + m2 * (kx * kx + kz * kz)
    out[L_M22] = i2
    out[L_A] = m2 * (kx * c2x + kz * c2z)
    out[L_B] = m2 * (kz * c2x - kx * c2z)
    out[L_S1X], out[L_S1Z] = m1 * c1x + m2 * kx, m1 * c1z + m2 * kz
    out[L_S2X], out[L_S2Z] = m2 * c2x, m2 * c2z
    out[L_MASS] = m1 + m2
    out[[L_M1, L_C1X, L_C1Z, L_I1, L_M2, L_C2X, L_C2Z, L_I2]] = (m1, c1x, c1z, i1, m2, c2x,
                                                                 c2z, i2)
    return out


def leg_lengths(anthropometry: Any, side: str, ankle_rad: float,
                pedal_offset_m: Sequence[float]) -> np.ndarray:
    """Return a leg's (hip x, hip z, L1, g1, L2, g2) from the segment table alone (m, rad).

    The placements of :func:`leg_parameters` (the URDF's: knee and ankle on
    the segment axes), without Pinocchio: what the scenario loader's reach
    check needs. The tests check it against :func:`leg_parameters`.
    """
    shank = anthropometry.segment(f'{side}_shank')
    foot = anthropometry.segment(f'{side}_foot')
    thigh = anthropometry.segment(f'{side}_thigh')
    kx, kz = _planar(shank.joint_origin_m)
    ax, az = _planar(foot.joint_origin_m)
    dx, dz = float(pedal_offset_m[0]), float(pedal_offset_m[1])
    ca, sa = math.cos(ankle_rad), math.sin(ankle_rad)
    px, pz = ax + ca * dx - sa * dz, az + sa * dx + ca * dz
    hx, hz = _planar(thigh.joint_origin_m)
    return np.array([hx, hz, math.hypot(kx, kz), math.atan2(kx, -kz), math.hypot(px, pz),
                     math.atan2(px, -pz)])


@njit(cache=True, nogil=True, inline='always')
def two_link_solve(j00, j01, j10, j11, b0, b1):
    """Solve the 2x2 system [[j00, j01], [j10, j11]] x = b by Cramer's rule: (x0, x1)."""
    det = j00 * j11 - j01 * j10
    return (b0 * j11 - j01 * b1) / det, (j00 * b1 - j10 * b0) / det


@njit(cache=True, nogil=True)
def leg_kinematics(px, pz, dpx, dpz, ddpx, ddpz, leg, out):
    """Write a leg's q, dq/dtheta, d2q/dtheta2 (N_KIN,) from its pedal point; 0 ok, 1 unreachable.

    (px, pz) the pedal in the pelvis frame (m), (dpx, dpz) and (ddpx, ddpz)
    its first and second derivatives with respect to the crank angle (m/rad,
    m/rad^2); ``leg`` the leg's parameters (:func:`leg_parameters`).
    """
    l1 = leg[L_L1]
    l2 = leg[L_L2]
    dx = px - leg[L_HX]
    dz = pz - leg[L_HZ]
    cos_e = (dx * dx + dz * dz - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not -1.0 < cos_e < 1.0:
        for i in range(N_KIN):
            out[i] = math.nan
        return 1
    eps = math.acos(cos_e)
    sin_e = math.sin(eps)
    psi1 = math.atan2(dx, -dz) + math.atan2(l2 * sin_e, l1 + l2 * cos_e)
    psi2 = psi1 - eps
    c1, s1 = math.cos(psi1), math.sin(psi1)
    c2, s2 = math.cos(psi2), math.sin(psi2)
    # J = [L1 u'(psi1), L2 u'(psi2)], u' = (cos, sin).
    d1, d2 = two_link_solve(l1 * c1, l2 * c2, l1 * s1, l2 * s2, dpx, dpz)
    # J psi'' = P'' + L1 u(psi1) psi1'^2 + L2 u(psi2) psi2'^2, u = (sin, -cos).
    rx = ddpx + l1 * s1 * d1 * d1 + l2 * s2 * d2 * d2
    rz = ddpz - l1 * c1 * d1 * d1 - l2 * c2 * d2 * d2
    dd1, dd2 = two_link_solve(l1 * c1, l2 * c2, l1 * s1, l2 * s2, rx, rz)
    out[K_QH] = psi1 - leg[L_G1]
    out[K_QK] = (psi1 - leg[L_G1]) - (psi2 - leg[L_G2])
    out[K_DQH] = d1
    out[K_DQK] = d1 - d2
    out[K_DDQH] = dd1
    out[K_DDQK] = dd1 - dd2
    return 0


@njit(cache=True, nogil=True)
def leg_mass_bias(qh, qk, vh, vk, leg, gx, gz):
    """Return a leg's mass matrix and bias in q = (q_h, q_k): (m00, m01, m11, h0, h1).

    M (kg m^2) and h = C(q, v) v + G(q) (N m) with gravity (gx, gz) (m/s^2)
    in the pelvis frame; the module docstring's formulas.
    """
    delta = -qk
    cd, sd = math.cos(delta), math.sin(delta)
    m12 = leg[L_A] * cd + leg[L_B] * sd
    dm12 = -leg[L_A] * sd + leg[L_B] * cd
    w1 = vh
    w2 = vh - vk
    # Gravity moments: -g . R(phi) S s, R(phi) S (sx, sz) = R(phi) (-sz, sx).
    p1, p2 = qh, qh - qk
    c1, s1 = math.cos(p1), math.sin(p1)
    c2, s2 = math.cos(p2), math.sin(p2)
    ax, az = -leg[L_S1Z], leg[L_S1X]
    bx, bz = -leg[L_S2Z], leg[L_S2X]
    g1 = -(gx * (c1 * ax - s1 * az) + gz * (s1 * ax + c1 * az))
    g2 = -(gx * (c2 * bx - s2 * bz) + gz * (s2 * bx + c2 * bz))
    h_phi1 = dm12 * w2 * w2 + g1
    h_phi2 = -dm12 * w1 * w1 + g2
    m11, m22 = leg[L_M11], leg[L_M22]
    # phi = T q, T = [[1, 0], [1, -1]]: M_q = T^T M_phi T, h_q = T^T h_phi.
    return (m11 + 2.0 * m12 + m22, -(m12 + m22), m22, h_phi1 + h_phi2, -h_phi2)


@njit(cache=True, nogil=True)
def leg_potential_energy(qh, qk, leg, gx, gz):
    """Gravitational potential energy of a leg (J), zero at the pelvis origin: -g . sum m c."""
    p1, p2 = qh, qh - qk
    c1, s1 = math.cos(p1), math.sin(p1)
    c2, s2 = math.cos(p2), math.sin(p2)
    sx = c1 * leg[L_S1X] - s1 * leg[L_S1Z] + c2 * leg[L_S2X] - s2 * leg[L_S2Z]
    sz = s1 * leg[L_S1X] + c1 * leg[L_S1Z] + s2 * leg[L_S2X] + c2 * leg[L_S2Z]
    return -(gx * (sx + leg[L_MASS] * leg[L_HX]) + gz * (sz + leg[L_MASS] * leg[L_HZ]))


@njit(cache=True, nogil=True)
def leg_pedal_point(qh, qk, leg):
    """Return the pedal point (x, z) in the pelvis frame (m) of a leg at (q_h, q_k)."""
    p1, p2 = qh, qh - qk
    c1, s1 = math.cos(p1), math.sin(p1)
    c2, s2 = math.cos(p2), math.sin(p2)
    x = leg[L_HX] + c1 * leg[L_KX] - s1 * leg[L_KZ] + c2 * leg[L_PX] - s2 * leg[L_PZ]
    z = leg[L_HZ] + s1 * leg[L_KX] + c1 * leg[L_KZ] + s2 * leg[L_PX] + c2 * leg[L_PZ]
    return x, z
