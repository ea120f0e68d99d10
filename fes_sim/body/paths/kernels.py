"""Compiled path kernels: lengths, rates and exact moment arms, strains and torques.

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
dx/dq_j = a_j x (x - o_j) for every point distal to j, plus the slope of the
joint's own translation (the knee's) and of a moving point's splines.
Torques stay consistent with the lengths by virtual work: tau = R(q)^T F
with R = -dL/dq on the same q.

Why not biorbd: biorbd (PyPI wheel, cp311 manylinux, available) computes
muscle lengths and length Jacobians from a .bioMod, but its evaluation is
C++ behind SWIG: it cannot be called from the engine's numba-compiled step
loop, each Python call crosses the binding, and it would bring a second
description of the skeleton next to the URDF (and a C++ dependency tree to
the fresh-clone build). The geometry here is one compiled numba function
(:func:`path_kinematics`) over flat arrays (:class:`PathArrays`, built by
:class:`fes_sim.body.paths.geometry.PathGeometry` from the URDF's own joint
placements), callable from inside other compiled code at no dispatch cost.

Arrays: q, v over ``urdf.JOINT_NAMES`` (36,), rad and rad/s. Per muscle
outputs (n_muscles,) in the geometry's muscle order; moment arms
(n_muscles, 36), m.
"""

import math
from typing import NamedTuple, Sequence

from numba import njit
import numpy as np

from fes_sim.body.paths.spline import spline_at

# Deepest chain of a leg point (hip 3, knee 1, ankle 2).
MAX_DEPTH = 6
# Most points a muscle may have (the kernel's scratch size).
MAX_POINTS = 16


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
