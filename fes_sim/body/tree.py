"""Compiled rigid-body dynamics of the Human 36 tree: any free joints, fixed or floating base.

The articulated-body algorithm (Featherstone 2008, *Rigid Body Dynamics
Algorithms*, table 7.1, in absolute coordinates, section 7.3), compiled with
numba, on the reduced Pinocchio model that
:class:`fes_sim.body.dynamics.Body` builds (held joints locked into the
placements and inertias of the free ones). :func:`tree_parameters` reads that
model once at set-up; no compiled function calls Pinocchio, and the tests
compare every result with it (``pinocchio.aba``, frame placements and
velocities).

Conventions:

- bodies: body ``i`` (0 .. n_bodies - 1) is the reduced model's joint
  ``i + 1`` with its moving subtree of locked links; body -1 is the world
  (Pinocchio's universe: the pelvis frame with a fixed base). Parents come
  before children. :func:`body_point` finds the body of a point in a link.
- spatial vectors are 6-vectors [linear (3), angular (3)], as Pinocchio's.
- state: q (nq,), v (nv,). A fixed base: the free joint angles (rad) and rates
  (rad/s). A floating base (Pinocchio's free flyer on the pelvis): q = [pelvis
  position (3, m, world frame), orientation quaternion (x, y, z, w)] then the
  joints; v = [pelvis linear velocity (3, m/s), angular velocity (3, rad/s),
  both in the pelvis frame] then the joint rates. The base is never actuated.
- external forces ``f_ext`` (n_bodies, 6): the force (N) that the environment
  applies to each body and its moment (N m) about the world origin, both in
  the world frame. A force F at world point x adds (F, x x F):
  :func:`add_point_force`. (Pinocchio's ``aba(..., fext)`` takes the same
  forces in each joint's frame, about its origin.)
- points fixed in a body: :func:`tree_point_kinematics` gives their world
  position and velocity after :func:`tree_kinematics`.

Parameters ``params`` (:func:`tree_parameters`), a tuple of a few arrays
(few on purpose: every array a compiled call or view takes costs an atomic
reference count), n = n_bodies, n_free = free joints, m = contact points:

====  ===========  ==================  ================================================
 k    name         shape, dtype        content
====  ===========  ==================  ================================================
 0    joints       (n, 4) int64        per body, columns J_*: parent body (-1 = the
                                       world), joint kind (JOINT_REVOLUTE,
                                       JOINT_FREE_FLYER or JOINT_PRISMATIC), its first
                                       index in q and in v
 1    geometry     (n, 28) float64     per body, columns G_*: unit joint axis in its
                                       frame (3), the joint placement in the parent
                                       frame: rotation (9, row-major) and position
                                       (3, m), body mass (kg), centre of mass (3, m,
                                       body frame), rotational inertia about it (9,
                                       kg m^2, body axes)
 2    gravity      (6,) float64        spatial gravity (m/s^2), world frame
 3    passive      (n_free, 8) float64 passive moments, columns PASSIVE_* below
 4    passive_idx  (n_free, 2) int64   q index of the hip and ankle of a knee's
                                       Riener-Edrich moment, -1 = held (angle in
                                       PASSIVE_RE_HIP / PASSIVE_RE_ANKLE)
 5    dims         (4,) int64          nq, nv, base_nq, base_nv (7, 6: free flyer;
                                       1, 1: prismatic base; 0, 0: fixed)
 6    contact_body (m,) int64          body of each floor contact point (m may be 0)
 7    contact_pt   (m, 3) float64      the point (m) in its body's frame
 8    contact      (5,) float64        the contact law's constants
                                       (:meth:`fes_sim.body.contact.ContactConfig.params`)
 9    work         (n, N_WORK) float64 the step's per-body work (:func:`tree_workspace`)
 10   rows         (12, nq) float64    the step's vectors, rows R_*: tau, passive
                                       moments, the RK4 stages' velocities and
                                       accelerations, dq, a stage's q
 11   f_ext        (n, 6) float64      the step's external forces
 12   base_stop    (3,) float64        a stop under a prismatic base: its height (m),
                                       stiffness (N/m) and damping (N s/m); stiffness 0:
                                       none (:func:`fes_sim.body.passive.frame_stop_force`)
====  ===========  ==================  ================================================

Floor contact: each point's force (:func:`fes_sim.body.contact.contact_force_components`,
the floor the plane z = 0 of the world frame) acts on its body at the point,
in every stage of the step (:func:`tree_contact_forces_into`).

The work arrays (entries 9-11) hold nothing from one call to the next (every
entry is written before it is read) and spare the step an allocation per
call: a params tuple serves one caller at a time (each Body builds its own).

Passive moments (:mod:`fes_sim.body.passive`) on free joint k (the row of
``passive``): -PASSIVE_DAMPING v; a knee adds PASSIVE_LIGAMENT times the
Andersen ligament moment and, with PASSIVE_RIENER = 1, the Riener-Edrich
moment with exponent PASSIVE_RE_C; a hip flexion on a seat (PASSIVE_SEAT = 1)
adds the seat moment at the seated angle PASSIVE_SEAT_Q (rad).

The step :func:`tree_step` has the call shape of
:func:`fes_sim.body.dynamics.hinge_step` (:data:`TREE_STEP`, the
:class:`fes_sim.body.compiled_step.BodyStep` compiled loops take); RK4 composes its stages in the
tangent space (the free flyer's configuration by the SE(3) exponential, as
``pinocchio.integrate``), semi-implicit Euler updates v, then q with the new v.
"""

import math
from typing import Any, Optional

from numba import njit
import numpy as np

from fes_sim.body.compiled_step import BodyStep
from fes_sim.body.contact import contact_force_components
from fes_sim.body.contact import N_PARAMS as N_CONTACT_PARAMS
from fes_sim.body.passive import (andersen_knee_ligament_moment, frame_stop_force,
                                  riener_edrich_knee_moment, seat_moment)

JOINT_REVOLUTE = 0
JOINT_FREE_FLYER = 1
# A prismatic root joint: the base slides along one axis (e.g. a pelvis held in a
# standing frame, free to move vertically).
JOINT_PRISMATIC = 2

# Columns of params[0] (joints) and params[1] (geometry).
J_PARENT, J_KIND, J_IDX_Q, J_IDX_V = range(4)
G_AXIS, G_ROT, G_POS, G_MASS, G_COM, G_INERTIA = 0, 3, 12, 15, 16, 19
N_GEOMETRY = 28
# Columns of the work array (params[9], tree_workspace), per body: its frame's orientation
# (9, row-major) and origin (3) in the world, spatial velocity (6), motion subspace (6) and
# velocity-product acceleration (6) in the world frame; the algorithm's articulated
# inertia (36), bias force (6), U = I^A S (6), 1 / D, u, acceleration (6); temporaries
# (the joint's rotation relative to the parent, a 3x3 product, the free flyer's Cholesky
# factor and right-hand side).
(W_ROT, W_POS, W_VEL, W_SUB, W_BIAS, W_IA, W_PA, W_U, W_DINV, W_USC, W_ACC, W_REL, W_TMP,
 W_CHOL, W_VEC) = (0, 9, 12, 18, 24, 30, 66, 72, 78, 79, 80, 86, 95, 104, 140)
N_WORK = 146
# Rows of params[10].
R_TAU, R_PASSIVE, R_VS, R_ACC, R_DQ, R_QS = 0, 1, 2, 6, 10, 11
N_ROWS = 12
# Columns of the passive-moment matrix (params[3]).
(PASSIVE_DAMPING, PASSIVE_LIGAMENT, PASSIVE_RIENER, PASSIVE_RE_HIP, PASSIVE_RE_ANKLE,
 PASSIVE_RE_C, PASSIVE_SEAT, PASSIVE_SEAT_Q) = range(8)
N_PASSIVE = 8
# Columns of params[4].
PASSIVE_RE_HIP_Q, PASSIVE_RE_ANKLE_Q = 0, 1

# Below this rotation angle (rad) the exponential map uses its Taylor series
# (to the 4th order: truncation error under 1e-16 relative there).
_SMALL_ANGLE_RAD = 1e-2

_AXES = {'JointModelRX': (1.0, 0.0, 0.0), 'JointModelRY': (0.0, 1.0, 0.0),
         'JointModelRZ': (0.0, 0.0, 1.0)}
_PRISMATIC_AXES = {'JointModelPX': (1.0, 0.0, 0.0), 'JointModelPY': (0.0, 1.0, 0.0),
                   'JointModelPZ': (0.0, 0.0, 1.0)}


# ---- set-up (Python, reads the Pinocchio model once) -------------------------

def no_passive(n_free: int) -> tuple[np.ndarray, np.ndarray]:
    """Passive-moment arrays (params[3], params[4]) with every moment off."""
    return np.zeros((n_free, N_PASSIVE)), np.full((n_free, 2), -1, dtype=np.int64)


def tree_parameters(model: Any, passive: Optional[np.ndarray] = None,
                    passive_idx: Optional[np.ndarray] = None,
                    contact_body: Optional[np.ndarray] = None,
                    contact_point: Optional[np.ndarray] = None,
                    contact: Optional[np.ndarray] = None,
                    base_stop: Optional[np.ndarray] = None) -> tuple:
    """Return the params tuple of a Pinocchio model (module docstring), read once.

    ``model``: a pinocchio.Model whose joints are revolute (RX, RY, RZ,
    RevoluteUnaligned) and at most a free flyer as the first joint.
    ``passive`` (n_free, N_PASSIVE) and ``passive_idx`` (n_free, 2): the
    passive moments on the free joints (default none, :func:`no_passive`).
    ``contact_body`` (m,), ``contact_point`` (m, 3) m and ``contact``
    (N_PARAMS,): the floor contact points (:func:`body_point`) and the
    contact law (default: no contact). ``base_stop`` (3,): a stop under a
    prismatic base (module docstring; default none). ValueError names an
    unsupported joint or a bad shape.
    """
    n = model.njoints - 1
    joints = np.empty((n, 4), dtype=np.int64)
    geometry = np.zeros((n, N_GEOMETRY))
    for i in range(n):
        joint = model.joints[i + 1]
        name = joint.shortname()
        if name == 'JointModelFreeFlyer':
            if i != 0:
                raise ValueError(f'tree_parameters: joint {model.names[i + 1]!r}: a free '
                                 f'flyer must be the first joint')
            joints[i, J_KIND] = JOINT_FREE_FLYER
        elif name in _PRISMATIC_AXES:
            if i != 0:
                raise ValueError(f'tree_parameters: joint {model.names[i + 1]!r}: a '
                                 f'prismatic joint must be the first joint (the base)')
            joints[i, J_KIND] = JOINT_PRISMATIC
            geometry[i, G_AXIS:G_AXIS + 3] = _PRISMATIC_AXES[name]
        elif name in _AXES:
            joints[i, J_KIND] = JOINT_REVOLUTE
            geometry[i, G_AXIS:G_AXIS + 3] = _AXES[name]
        elif name == 'JointModelRevoluteUnaligned':
            joints[i, J_KIND] = JOINT_REVOLUTE
            a = np.asarray(joint.extract().axis, dtype=float)
            geometry[i, G_AXIS:G_AXIS + 3] = a / np.linalg.norm(a)
        else:
            raise ValueError(f'tree_parameters: joint {model.names[i + 1]!r} is a {name}; '
                             f'supported: revolute (RX, RY, RZ, RevoluteUnaligned), and '
                             f'a free flyer or prismatic (PX, PY, PZ) base')
        joints[i, J_PARENT] = model.parents[i + 1] - 1
        joints[i, J_IDX_Q] = joint.idx_q
        joints[i, J_IDX_V] = joint.idx_v
        placement = model.jointPlacements[i + 1]
        geometry[i, G_ROT:G_ROT + 9] = np.asarray(placement.rotation).ravel()
        geometry[i, G_POS:G_POS + 3] = placement.translation
        body = model.inertias[i + 1]
        geometry[i, G_MASS] = body.mass
        geometry[i, G_COM:G_COM + 3] = body.lever
        geometry[i, G_INERTIA:G_INERTIA + 9] = np.asarray(body.inertia).ravel()
    base_nq, base_nv = 0, 0
    if n > 0 and joints[0, J_KIND] == JOINT_FREE_FLYER:
        base_nq, base_nv = 7, 6
    elif n > 0 and joints[0, J_KIND] == JOINT_PRISMATIC:
        base_nq, base_nv = 1, 1
    n_free = model.nv - base_nv
    if passive is None or passive_idx is None:
        passive, passive_idx = no_passive(n_free)
    passive = np.ascontiguousarray(passive, dtype=float)
    passive_idx = np.ascontiguousarray(passive_idx, dtype=np.int64)
    if passive.shape != (n_free, N_PASSIVE) or passive_idx.shape != (n_free, 2):
        raise ValueError(f'tree_parameters: passive must be ({n_free}, {N_PASSIVE}) and '
                         f'passive_idx ({n_free}, 2), got {passive.shape} and '
                         f'{passive_idx.shape}')
    gravity = np.ascontiguousarray(model.gravity.vector, dtype=float)
    dims = np.array([model.nq, model.nv, base_nq, base_nv], dtype=np.int64)
    if contact_body is None or contact_point is None or contact is None:
        contact_body, contact_point = np.empty(0, dtype=np.int64), np.empty((0, 3))
        contact = np.zeros(N_CONTACT_PARAMS)
    contact_body = np.ascontiguousarray(contact_body, dtype=np.int64)
    contact_point = np.ascontiguousarray(contact_point, dtype=float)
    contact = np.ascontiguousarray(contact, dtype=float)
    m = contact_body.shape[0]
    if (contact_body.shape != (m,) or contact_point.shape != (m, 3)
            or contact.shape != (N_CONTACT_PARAMS,)):
        raise ValueError(f'tree_parameters: contact_body must be (m,), contact_point (m, 3) '
                         f'and contact ({N_CONTACT_PARAMS},), got {contact_body.shape}, '
                         f'{contact_point.shape} and {contact.shape}')
    if m and (contact_body.min() < -1 or contact_body.max() >= n):
        raise ValueError(f'tree_parameters: contact_body must be bodies -1 .. {n - 1}, '
                         f'got {contact_body.tolist()}')
    if base_stop is None:
        base_stop = np.zeros(3)
    base_stop = np.ascontiguousarray(base_stop, dtype=float)
    if base_stop.shape != (3,) or not np.all(np.isfinite(base_stop)):
        raise ValueError(f'tree_parameters: base_stop must be 3 finite numbers, got {base_stop}')
    if base_stop[1] != 0.0 and base_nq != 1:
        raise ValueError('tree_parameters: base_stop needs a prismatic base')
    return (joints, geometry, gravity, passive, passive_idx, dims, contact_body, contact_point,
            contact, np.zeros((n, N_WORK)), np.zeros((N_ROWS, max(model.nq, 1))),
            np.zeros((n, 6)), base_stop)


def body_point(model: Any, frame: str, point_m: Any = (0.0, 0.0, 0.0)) -> tuple[int, np.ndarray]:
    """Return (body index, position (3,) m in that body's frame) of a point fixed in a frame.

    ``frame``: a frame (link) name of the model, e.g. ``right_foot``;
    ``point_m``: the point in that frame. Body -1 is the world: the point
    does not move (its link and all its ancestors are held, fixed base).
    """
    if not model.existFrame(frame):
        raise ValueError(f'body_point: frame {frame!r} unknown')
    f = model.frames[model.getFrameId(frame)]
    point = np.asarray(point_m, dtype=float)
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ValueError(f'body_point: point_m must be 3 finite numbers, got {point_m!r}')
    return int(f.parentJoint) - 1, f.placement.rotation @ point + f.placement.translation


# ---- kinematics and the articulated-body algorithm ---------------------------
# Everything below works in the world frame, spatial vectors at the world
# origin (Featherstone 2008, section 7.3's "absolute coordinates"): children
# add into their parents without a coordinate transform. Every array is indexed
# in full (work[i, W_POS + a], never a row view work[i]): a view, like each array
# an inlined call receives, costs an atomic reference count, which at a few
# bodies weighs more than the arithmetic.

@njit(cache=True, nogil=True)
def tree_workspace(params: tuple) -> np.ndarray:
    """Return a new work array of :func:`tree_kinematics` and :func:`tree_aba_into`.

    (n_bodies, N_WORK): per body its frame's orientation (W_ROT, row-major)
    and origin (W_POS, m) in the world frame, its spatial velocity (W_VEL,
    world frame at the world origin, m/s and rad/s), then the algorithm's
    intermediate terms (the W_* columns). The step uses the one in its params.
    """
    return np.zeros((params[0].shape[0], N_WORK))


@njit(cache=True, nogil=True)
def tree_kinematics(q: np.ndarray, v: np.ndarray, params: tuple, work: np.ndarray) -> None:
    """Forward kinematics of every body at (q, v), into ``work`` (:func:`tree_workspace`).

    Fills each body frame's orientation and origin in the world frame, its
    spatial velocity (world frame, at the world origin), its joint's motion
    subspace and velocity-product acceleration.
    """
    kinematics_into(q, v, params[0], params[1], work)


# The compiled helpers below take the arrays they need, never the params tuple: an
# inlined call binds each array it receives, a tuple all of its arrays, each at the cost
# of a reference count.

@njit(cache=True, nogil=True, inline='always')
def _cross(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> tuple:
    """Return the cross product a x b of two 3-vectors, as three scalars."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, nogil=True, inline='always')
def _rotate_six_into(work: np.ndarray, i: int, x: np.ndarray, k: int, out: int) -> None:
    """Write (R x[k:k + 3], R x[k + 3:k + 6]) to work[i, out:out + 6], R body i's rotation."""
    for a in range(3):
        r0 = work[i, W_ROT + 3 * a]
        r1 = work[i, W_ROT + 3 * a + 1]
        r2 = work[i, W_ROT + 3 * a + 2]
        work[i, out + a] = r0 * x[k] + r1 * x[k + 1] + r2 * x[k + 2]
        work[i, out + 3 + a] = r0 * x[k + 3] + r1 * x[k + 4] + r2 * x[k + 5]


@njit(cache=True, nogil=True, inline='always')
def _placed_rotation_into(geo: np.ndarray, work: np.ndarray, i: int, out: int, r00: float,
                          r01: float, r02: float, r10: float, r11: float, r12: float,
                          r20: float, r21: float, r22: float) -> None:
    """Write G r to work[i, out:out + 9] (row-major), G body i's placement rotation."""
    for a in range(3):
        g0 = geo[i, G_ROT + 3 * a]
        g1 = geo[i, G_ROT + 3 * a + 1]
        g2 = geo[i, G_ROT + 3 * a + 2]
        work[i, out + 3 * a] = g0 * r00 + g1 * r10 + g2 * r20
        work[i, out + 3 * a + 1] = g0 * r01 + g1 * r11 + g2 * r21
        work[i, out + 3 * a + 2] = g0 * r02 + g1 * r12 + g2 * r22


@njit(cache=True, nogil=True, inline='always')
def kinematics_into(q: np.ndarray, v: np.ndarray, joints: np.ndarray, geo: np.ndarray,
                    work: np.ndarray) -> None:
    """:func:`tree_kinematics` on params[0] (joints) and params[1] (geometry)."""
    for i in range(joints.shape[0]):
        p = joints[i, J_PARENT]
        kind = joints[i, J_KIND]
        if kind == JOINT_REVOLUTE:
            ax, ay, az = geo[i, G_AXIS], geo[i, G_AXIS + 1], geo[i, G_AXIS + 2]
            angle = q[joints[i, J_IDX_Q]]
            sn = math.sin(angle)
            cs = math.cos(angle)
            t = 1.0 - cs
            # The axis rotation (Rodrigues), then rel = placement rotation @ it.
            r00, r01, r02 = cs + t * ax * ax, t * ax * ay - sn * az, t * ax * az + sn * ay
            r10, r11, r12 = t * ax * ay + sn * az, cs + t * ay * ay, t * ay * az - sn * ax
            r20, r21, r22 = t * ax * az - sn * ay, t * ay * az + sn * ax, cs + t * az * az
            _placed_rotation_into(geo, work, i, W_REL, r00, r01, r02, r10, r11, r12, r20, r21,
                                  r22)
            if p < 0:
                for a in range(3):
                    work[i, W_POS + a] = geo[i, G_POS + a]
                for a in range(9):
                    work[i, W_ROT + a] = work[i, W_REL + a]
            else:
                for a in range(3):
                    pa0 = work[p, W_ROT + 3 * a]
                    pa1 = work[p, W_ROT + 3 * a + 1]
                    pa2 = work[p, W_ROT + 3 * a + 2]
                    for b in range(3):
                        work[i, W_ROT + 3 * a + b] = (pa0 * work[i, W_REL + b]
                                                      + pa1 * work[i, W_REL + 3 + b]
                                                      + pa2 * work[i, W_REL + 6 + b])
                    work[i, W_POS + a] = (work[p, W_POS + a] + pa0 * geo[i, G_POS]
                                          + pa1 * geo[i, G_POS + 1] + pa2 * geo[i, G_POS + 2])
            # Motion subspace in the world frame: (o x a_w, a_w), a_w the world axis.
            for a in range(3):
                work[i, W_SUB + 3 + a] = (work[i, W_ROT + 3 * a] * ax
                                          + work[i, W_ROT + 3 * a + 1] * ay
                                          + work[i, W_ROT + 3 * a + 2] * az)
            ox, oy, oz = work[i, W_POS], work[i, W_POS + 1], work[i, W_POS + 2]
            s3, s4, s5 = work[i, W_SUB + 3], work[i, W_SUB + 4], work[i, W_SUB + 5]
            s0, s1, s2 = _cross(ox, oy, oz, s3, s4, s5)
            work[i, W_SUB] = s0
            work[i, W_SUB + 1] = s1
            work[i, W_SUB + 2] = s2
            rate = v[joints[i, J_IDX_V]]
            if p >= 0:
                m0, m1, m2 = work[p, W_VEL], work[p, W_VEL + 1], work[p, W_VEL + 2]
                m3, m4, m5 = work[p, W_VEL + 3], work[p, W_VEL + 4], work[p, W_VEL + 5]
            else:
                m0 = m1 = m2 = m3 = m4 = m5 = 0.0
            m0 += s0 * rate
            m1 += s1 * rate
            m2 += s2 * rate
            m3 += s3 * rate
            m4 += s4 * rate
            m5 += s5 * rate
            work[i, W_VEL] = m0
            work[i, W_VEL + 1] = m1
            work[i, W_VEL + 2] = m2
            work[i, W_VEL + 3] = m3
            work[i, W_VEL + 4] = m4
            work[i, W_VEL + 5] = m5
            # Velocity-product acceleration (vel x s) rate, the spatial motion cross product.
            work[i, W_BIAS] = (m4 * s2 - m5 * s1 + m1 * s5 - m2 * s4) * rate
            work[i, W_BIAS + 1] = (m5 * s0 - m3 * s2 + m2 * s3 - m0 * s5) * rate
            work[i, W_BIAS + 2] = (m3 * s1 - m4 * s0 + m0 * s4 - m1 * s3) * rate
            work[i, W_BIAS + 3] = (m4 * s5 - m5 * s4) * rate
            work[i, W_BIAS + 4] = (m5 * s3 - m3 * s5) * rate
            work[i, W_BIAS + 5] = (m3 * s4 - m4 * s3) * rate
        elif kind == JOINT_PRISMATIC:
            # The root slides along its axis: motion subspace (a_w, 0), no rotation.
            x = q[joints[i, J_IDX_Q]]
            rate = v[joints[i, J_IDX_V]]
            for a in range(3):
                s = (geo[i, G_ROT + 3 * a] * geo[i, G_AXIS]
                     + geo[i, G_ROT + 3 * a + 1] * geo[i, G_AXIS + 1]
                     + geo[i, G_ROT + 3 * a + 2] * geo[i, G_AXIS + 2])
                work[i, W_SUB + a] = s
                work[i, W_SUB + 3 + a] = 0.0
                work[i, W_POS + a] = geo[i, G_POS + a] + s * x
                work[i, W_VEL + a] = s * rate
                work[i, W_VEL + 3 + a] = 0.0
                for b in range(3):
                    work[i, W_ROT + 3 * a + b] = geo[i, G_ROT + 3 * a + b]
            for a in range(6):
                work[i, W_BIAS + a] = 0.0
        else:
            # The free flyer (the root): v = [linear, angular] in the base frame.
            k = joints[i, J_IDX_Q]
            x, y, z, w = q[k + 3], q[k + 4], q[k + 5], q[k + 6]
            # The quaternion's rotation matrix.
            b00 = 1.0 - 2.0 * (y * y + z * z)
            b01 = 2.0 * (x * y - z * w)
            b02 = 2.0 * (x * z + y * w)
            b10 = 2.0 * (x * y + z * w)
            b11 = 1.0 - 2.0 * (x * x + z * z)
            b12 = 2.0 * (y * z - x * w)
            b20 = 2.0 * (x * z - y * w)
            b21 = 2.0 * (y * z + x * w)
            b22 = 1.0 - 2.0 * (x * x + y * y)
            _placed_rotation_into(geo, work, i, W_ROT, b00, b01, b02, b10, b11, b12, b20, b21,
                                  b22)
            for a in range(3):
                work[i, W_POS + a] = (geo[i, G_POS + a] + geo[i, G_ROT + 3 * a] * q[k]
                                      + geo[i, G_ROT + 3 * a + 1] * q[k + 1]
                                      + geo[i, G_ROT + 3 * a + 2] * q[k + 2])
            _rotate_six_into(work, i, v, joints[i, J_IDX_V], W_VEL)
            # Linear part at the world origin: v_o + o x omega.
            c0, c1, c2 = _cross(work[i, W_POS], work[i, W_POS + 1], work[i, W_POS + 2],
                                work[i, W_VEL + 3], work[i, W_VEL + 4], work[i, W_VEL + 5])
            work[i, W_VEL] += c0
            work[i, W_VEL + 1] += c1
            work[i, W_VEL + 2] += c2
            for a in range(6):
                work[i, W_BIAS + a] = 0.0
                work[i, W_SUB + a] = 0.0


@njit(cache=True, nogil=True, inline='always')
def _world_inertia(geo: np.ndarray, work: np.ndarray, i: int) -> None:
    """Write body i's spatial inertia (6, 6) in the world frame at the world origin (W_IA)."""
    m = geo[i, G_MASS]
    c0, c1, c2 = geo[i, G_COM], geo[i, G_COM + 1], geo[i, G_COM + 2]
    cx = (work[i, W_POS] + work[i, W_ROT] * c0 + work[i, W_ROT + 1] * c1
          + work[i, W_ROT + 2] * c2)
    cy = (work[i, W_POS + 1] + work[i, W_ROT + 3] * c0 + work[i, W_ROT + 4] * c1
          + work[i, W_ROT + 5] * c2)
    cz = (work[i, W_POS + 2] + work[i, W_ROT + 6] * c0 + work[i, W_ROT + 7] * c1
          + work[i, W_ROT + 8] * c2)
    cc = cx * cx + cy * cy + cz * cz
    # W_TMP holds R Ic, then R Ic R^T + m (c.c 1 - c c^T) goes into the angular block.
    for a in range(3):
        for b in range(3):
            work[i, W_TMP + 3 * a + b] = (
                work[i, W_ROT + 3 * a] * geo[i, G_INERTIA + b]
                + work[i, W_ROT + 3 * a + 1] * geo[i, G_INERTIA + 3 + b]
                + work[i, W_ROT + 3 * a + 2] * geo[i, G_INERTIA + 6 + b])
    for a in range(3):
        ca = cx if a == 0 else (cy if a == 1 else cz)
        for b in range(3):
            cb = cx if b == 0 else (cy if b == 1 else cz)
            rot_inertia = (work[i, W_TMP + 3 * a] * work[i, W_ROT + 3 * b]
                           + work[i, W_TMP + 3 * a + 1] * work[i, W_ROT + 3 * b + 1]
                           + work[i, W_TMP + 3 * a + 2] * work[i, W_ROT + 3 * b + 2])
            work[i, W_IA + 6 * a + b] = m if a == b else 0.0
            spin = (cc if a == b else 0.0) - ca * cb
            work[i, W_IA + 6 * (3 + a) + 3 + b] = rot_inertia + m * spin
    # Lower-left block m [c]x, upper-right its transpose.
    mx, my, mz = m * cx, m * cy, m * cz
    for a, b, value in ((0, 0, 0.0), (0, 1, -mz), (0, 2, my), (1, 0, mz), (1, 1, 0.0),
                        (1, 2, -mx), (2, 0, -my), (2, 1, mx), (2, 2, 0.0)):
        work[i, W_IA + 6 * (3 + a) + b] = value
        work[i, W_IA + 6 * b + 3 + a] = value


@njit(cache=True, nogil=True, inline='always')
def _solve_spd6(work: np.ndarray, i: int, rhs: int, out: int) -> None:
    """Solve W_IA x = work[i, rhs:rhs + 6] into work[i, out:out + 6] (Cholesky in W_CHOL).

    The 6x6 block is symmetric positive definite (a spatial inertia).
    """
    for j in range(6):
        s = work[i, W_IA + 7 * j]
        for k in range(j):
            s -= work[i, W_CHOL + 6 * j + k] * work[i, W_CHOL + 6 * j + k]
        d = math.sqrt(s)
        work[i, W_CHOL + 7 * j] = d
        for r in range(j + 1, 6):
            s = work[i, W_IA + 6 * r + j]
            for k in range(j):
                s -= work[i, W_CHOL + 6 * r + k] * work[i, W_CHOL + 6 * j + k]
            work[i, W_CHOL + 6 * r + j] = s / d
    for r in range(6):
        s = work[i, rhs + r]
        for k in range(r):
            s -= work[i, W_CHOL + 6 * r + k] * work[i, out + k]
        work[i, out + r] = s / work[i, W_CHOL + 7 * r]
    for r in range(5, -1, -1):
        s = work[i, out + r]
        for k in range(r + 1, 6):
            s -= work[i, W_CHOL + 6 * k + r] * work[i, out + k]
        work[i, out + r] = s / work[i, W_CHOL + 7 * r]


@njit(cache=True, nogil=True)
def tree_aba_into(tau: np.ndarray, f_ext: np.ndarray, params: tuple, work: np.ndarray,
                  dv: np.ndarray) -> None:
    """Write dv/dt (nv,) into ``dv``: the articulated-body algorithm after :func:`tree_kinematics`.

    tau (nv,): generalized forces (N m on the joints; the free flyer's entries
    a wrench on the base in its frame, N and N m: zero when unactuated).
    f_ext (n_bodies, 6): external spatial forces, world frame, about the world
    origin (module docstring).
    """
    aba_into(tau, f_ext, params[0], params[1], params[2], work, dv)


@njit(cache=True, nogil=True, inline='always')
def aba_into(tau: np.ndarray, f_ext: np.ndarray, joints: np.ndarray, geo: np.ndarray,
             gravity: np.ndarray, work: np.ndarray, dv: np.ndarray) -> None:
    """:func:`tree_aba_into` on params[0] (joints), params[1] (geometry), params[2] (gravity)."""
    n = joints.shape[0]
    for i in range(n):
        _world_inertia(geo, work, i)
        w0, w1, w2 = work[i, W_VEL], work[i, W_VEL + 1], work[i, W_VEL + 2]
        w3, w4, w5 = work[i, W_VEL + 3], work[i, W_VEL + 4], work[i, W_VEL + 5]
        # h = I vel (W_VEC, free until the free flyer's forward pass).
        for a in range(6):
            work[i, W_VEC + a] = (work[i, W_IA + 6 * a] * w0 + work[i, W_IA + 6 * a + 1] * w1
                                  + work[i, W_IA + 6 * a + 2] * w2
                                  + work[i, W_IA + 6 * a + 3] * w3
                                  + work[i, W_IA + 6 * a + 4] * w4
                                  + work[i, W_IA + 6 * a + 5] * w5)
        h0, h1, h2 = work[i, W_VEC], work[i, W_VEC + 1], work[i, W_VEC + 2]
        h3, h4, h5 = work[i, W_VEC + 3], work[i, W_VEC + 4], work[i, W_VEC + 5]
        # pa = vel x* (I vel) - f_ext (force cross product).
        work[i, W_PA] = w4 * h2 - w5 * h1 - f_ext[i, 0]
        work[i, W_PA + 1] = w5 * h0 - w3 * h2 - f_ext[i, 1]
        work[i, W_PA + 2] = w3 * h1 - w4 * h0 - f_ext[i, 2]
        work[i, W_PA + 3] = w4 * h5 - w5 * h4 + w1 * h2 - w2 * h1 - f_ext[i, 3]
        work[i, W_PA + 4] = w5 * h3 - w3 * h5 + w2 * h0 - w0 * h2 - f_ext[i, 4]
        work[i, W_PA + 5] = w3 * h4 - w4 * h3 + w0 * h1 - w1 * h0 - f_ext[i, 5]
    for i in range(n - 1, -1, -1):
        if joints[i, J_KIND] == JOINT_FREE_FLYER:
            continue           # the free flyer is the root: nothing to pass on
        dd = 0.0
        us = tau[joints[i, J_IDX_V]]
        for a in range(6):
            x = 0.0
            for b in range(6):
                x += work[i, W_IA + 6 * a + b] * work[i, W_SUB + b]
            work[i, W_U + a] = x
            dd += work[i, W_SUB + a] * x
            us -= work[i, W_SUB + a] * work[i, W_PA + a]
        d_inv = 1.0 / dd
        work[i, W_DINV] = d_inv
        work[i, W_USC] = us
        p = joints[i, J_PARENT]
        if p < 0:
            continue
        # Parent += I^A - U U^T / D and p^A + I^A c + U (u - U.c) / D.
        uc = 0.0
        for a in range(6):
            uc += work[i, W_U + a] * work[i, W_BIAS + a]
        g = (us - uc) * d_inv
        for a in range(6):
            ua = work[i, W_U + a]
            x = work[i, W_PA + a] + ua * g
            for b in range(6):
                iab = work[i, W_IA + 6 * a + b]
                x += iab * work[i, W_BIAS + b]
                work[p, W_IA + 6 * a + b] += iab - ua * work[i, W_U + b] * d_inv
            work[p, W_PA + a] += x
    for i in range(n):
        p = joints[i, J_PARENT]
        k = joints[i, J_IDX_V]
        if joints[i, J_KIND] != JOINT_FREE_FLYER:
            x = work[i, W_USC]
            for a in range(6):
                ai = (work[p, W_ACC + a] if p >= 0 else -gravity[a]) + work[i, W_BIAS + a]
                work[i, W_ACC + a] = ai
                x -= work[i, W_U + a] * ai
            qdd = x * work[i, W_DINV]
            dv[k] = qdd
            for a in range(6):
                work[i, W_ACC + a] += work[i, W_SUB + a] * qdd
        else:
            # Free flyer: I^A a = X^-T tau_base - p^A; dv = X^-1 (a + g), X: base to world.
            _rotate_six_into(work, i, tau, k, W_VEC)
            ox, oy, oz = work[i, W_POS], work[i, W_POS + 1], work[i, W_POS + 2]
            c0, c1, c2 = _cross(ox, oy, oz, work[i, W_VEC], work[i, W_VEC + 1], work[i, W_VEC + 2])
            work[i, W_VEC + 3] += c0
            work[i, W_VEC + 4] += c1
            work[i, W_VEC + 5] += c2
            for a in range(6):
                work[i, W_VEC + a] -= work[i, W_PA + a]
            _solve_spd6(work, i, W_VEC, W_ACC)
            m0 = work[i, W_ACC] + gravity[0]
            m1 = work[i, W_ACC + 1] + gravity[1]
            m2 = work[i, W_ACC + 2] + gravity[2]
            m3 = work[i, W_ACC + 3] + gravity[3]
            m4 = work[i, W_ACC + 4] + gravity[4]
            m5 = work[i, W_ACC + 5] + gravity[5]
            # Linear part at the base origin: a_o - o x alpha; then both into the base frame.
            c0, c1, c2 = _cross(ox, oy, oz, m3, m4, m5)
            lx = m0 - c0
            ly = m1 - c1
            lz = m2 - c2
            for a in range(3):
                r0 = work[i, W_ROT + a]
                r1 = work[i, W_ROT + 3 + a]
                r2 = work[i, W_ROT + 6 + a]
                dv[k + a] = r0 * lx + r1 * ly + r2 * lz
                dv[k + 3 + a] = r0 * m3 + r1 * m4 + r2 * m5


@njit(cache=True, nogil=True)
def tree_aba(q: np.ndarray, v: np.ndarray, tau: np.ndarray, f_ext: np.ndarray,
             params: tuple) -> np.ndarray:
    """Return dv/dt (nv,) at (q, v) under tau (nv,) and f_ext (n_bodies, 6): as pinocchio.aba."""
    work = tree_workspace(params)
    dv = np.empty(v.shape[0])
    kinematics_into(q, v, params[0], params[1], work)
    aba_into(tau, f_ext, params[0], params[1], params[2], work, dv)
    return dv


@njit(cache=True, nogil=True, inline='always')
def _point(work: np.ndarray, b: int, r0: float, r1: float, r2: float) -> tuple:
    """World position (m) and velocity (m/s) of the point (r0, r1, r2) m fixed in body b.

    Six scalars (x, y, z, vx, vy, vz); body -1: the point (r0, r1, r2), at rest.
    """
    if b < 0:
        return r0, r1, r2, 0.0, 0.0, 0.0
    x0 = (work[b, W_POS] + work[b, W_ROT] * r0 + work[b, W_ROT + 1] * r1
          + work[b, W_ROT + 2] * r2)
    x1 = (work[b, W_POS + 1] + work[b, W_ROT + 3] * r0 + work[b, W_ROT + 4] * r1
          + work[b, W_ROT + 5] * r2)
    x2 = (work[b, W_POS + 2] + work[b, W_ROT + 6] * r0 + work[b, W_ROT + 7] * r1
          + work[b, W_ROT + 8] * r2)
    w3, w4, w5 = work[b, W_VEL + 3], work[b, W_VEL + 4], work[b, W_VEL + 5]
    # The spatial velocity at the world origin, moved to the point: v_o + omega x x.
    return (x0, x1, x2, work[b, W_VEL] + w4 * x2 - w5 * x1,
            work[b, W_VEL + 1] + w5 * x0 - w3 * x2, work[b, W_VEL + 2] + w3 * x1 - w4 * x0)


@njit(cache=True, nogil=True)
def tree_point_kinematics(work: np.ndarray, bodies: np.ndarray, points: np.ndarray,
                          position: np.ndarray, velocity: np.ndarray) -> None:
    """World position (m) and velocity (m/s) of points fixed in bodies, after tree_kinematics.

    bodies (m,) int64: body of each point (-1 = the world: a point that does
    not move); points (m, 3): positions in the body frames (m). Writes
    ``position`` and ``velocity`` (m, 3), both in the world frame.
    """
    for k in range(bodies.shape[0]):
        x0, x1, x2, u0, u1, u2 = _point(work, bodies[k], points[k, 0], points[k, 1],
                                        points[k, 2])
        position[k, 0] = x0
        position[k, 1] = x1
        position[k, 2] = x2
        velocity[k, 0] = u0
        velocity[k, 1] = u1
        velocity[k, 2] = u2


@njit(cache=True, nogil=True)
def add_point_force(body: int, position: np.ndarray, force: np.ndarray,
                    f_ext: np.ndarray) -> None:
    """f_ext[body] += a force (3,) N acting at the world position ``position`` (3,) m.

    Both in the world frame: the spatial force (force, position x force about
    the world origin) of the module's convention. A force on the world (body
    -1) is dropped.
    """
    if body < 0:
        return
    f_ext[body, 0] += force[0]
    f_ext[body, 1] += force[1]
    f_ext[body, 2] += force[2]
    f_ext[body, 3] += position[1] * force[2] - position[2] * force[1]
    f_ext[body, 4] += position[2] * force[0] - position[0] * force[2]
    f_ext[body, 5] += position[0] * force[1] - position[1] * force[0]


# ---- passive moments, right-hand side, integration --------------------------

@njit(cache=True, nogil=True)
def tree_passive_into(q: np.ndarray, v: np.ndarray, params: tuple, out: np.ndarray) -> None:
    """Write the passive moments (N m) on the free joints into out (n_free,)."""
    dims = params[5]
    passive_into(q, v, params[3], params[4], dims[2], dims[3], out)


@njit(cache=True, nogil=True, inline='always')
def passive_into(q: np.ndarray, v: np.ndarray, passive: np.ndarray, passive_idx: np.ndarray,
                 base_nq: int, base_nv: int, out: np.ndarray) -> None:
    """:func:`tree_passive_into` on params[3] (passive), params[4] (passive_idx)."""
    for k in range(passive.shape[0]):
        qk = q[base_nq + k]
        m = -passive[k, PASSIVE_DAMPING] * v[base_nv + k]
        if passive[k, PASSIVE_LIGAMENT] != 0.0:
            m += passive[k, PASSIVE_LIGAMENT] * andersen_knee_ligament_moment(qk)
        if passive[k, PASSIVE_RIENER] != 0.0:
            hip_i = passive_idx[k, PASSIVE_RE_HIP_Q]
            ankle_i = passive_idx[k, PASSIVE_RE_ANKLE_Q]
            m += riener_edrich_knee_moment(
                q[hip_i] if hip_i >= 0 else passive[k, PASSIVE_RE_HIP], qk,
                q[ankle_i] if ankle_i >= 0 else passive[k, PASSIVE_RE_ANKLE],
                passive[k, PASSIVE_RE_C])
        if passive[k, PASSIVE_SEAT] != 0.0:
            m += seat_moment(qk, v[base_nv + k], passive[k, PASSIVE_SEAT_Q])
        out[k] = m


@njit(cache=True, nogil=True)
def tree_contact_forces_into(params: tuple, work: np.ndarray, position: np.ndarray,
                             velocity: np.ndarray, force: np.ndarray) -> None:
    """Floor contact of every contact point after :func:`tree_kinematics` (m points).

    Writes each point's world position (m) and velocity (m/s) into
    ``position`` and ``velocity`` (m, 3) and the floor's force on it (N,
    world frame) into ``force`` (m, 3).
    """
    bodies, law = params[6], params[8]
    tree_point_kinematics(work, bodies, params[7], position, velocity)
    for k in range(bodies.shape[0]):
        fx, fy, fz = contact_force_components(position[k, 0], position[k, 1], position[k, 2],
                                              velocity[k, 0], velocity[k, 1], velocity[k, 2],
                                              law)
        force[k, 0] = fx
        force[k, 1] = fy
        force[k, 2] = fz


@njit(cache=True, nogil=True, inline='always')
def _rhs(q, v, tau_free, joints, geo, gravity, passive, passive_idx, base_nq, base_nv, bodies,
         points, law, work, f_ext, tau, passive_out, base_stop, dv):
    """dv/dt into dv under tau_free, the passive moments and the floor contact (if any).

    The params' arrays one by one (entries 0-4, 6-9, 11, 12 and rows R_TAU,
    R_PASSIVE); a stop under the base (if any) pushes on its joint.
    """
    passive_into(q, v, passive, passive_idx, base_nq, base_nv, passive_out)
    for k in range(passive.shape[0]):
        tau[base_nv + k] = tau_free[k] + passive_out[k]
    if base_stop[1] != 0.0:
        tau[0] = frame_stop_force(q[0], v[0], base_stop[0], base_stop[1], base_stop[2])
    kinematics_into(q, v, joints, geo, work)
    m = bodies.shape[0]
    if m > 0:
        f_ext[:, :] = 0.0
        for k in range(m):
            b = bodies[k]
            if b < 0:
                continue        # a point that does not move pushes on the world
            x0, x1, x2, u0, u1, u2 = _point(work, b, points[k, 0], points[k, 1], points[k, 2])
            fx, fy, fz = contact_force_components(x0, x1, x2, u0, u1, u2, law)
            if fz != 0.0:
                f_ext[b, 0] += fx
                f_ext[b, 1] += fy
                f_ext[b, 2] += fz
                f_ext[b, 3] += x1 * fz - x2 * fy
                f_ext[b, 4] += x2 * fx - x0 * fz
                f_ext[b, 5] += x0 * fy - x1 * fx
    aba_into(tau, f_ext, joints, geo, gravity, work, dv)


@njit(cache=True, nogil=True)
def tree_acceleration(q: np.ndarray, v: np.ndarray, tau_free: np.ndarray,
                      params: tuple) -> np.ndarray:
    """dv/dt (nv,) under tau_free (n_free,) N m, the passive moments and the floor contact.

    What :func:`tree_step` integrates (it uses the params' work arrays).
    """
    dims, rows = params[5], params[10]
    dv = np.empty(dims[1])
    rows[R_TAU, :] = 0.0
    _rhs(q, v, tau_free, params[0], params[1], params[2], params[3], params[4], dims[2],
         dims[3], params[6], params[7], params[8], params[9], params[11], rows[R_TAU],
         rows[R_PASSIVE], params[12], dv)
    return dv


@njit(cache=True, nogil=True)
def tree_integrate(q: np.ndarray, dv: np.ndarray, params: tuple, out: np.ndarray) -> None:
    """Write q (+) dv into out, as pinocchio.integrate: joints add, the base composes exp(dv).

    Free flyer: position p + R V(w) dv_lin, orientation quaternion q * exp(w/2)
    (normalised), with R the orientation and w = dv_ang, both in the base frame.
    """
    dims = params[5]
    integrate_into(q, dv, dims[0], dims[2], dims[3], out)


@njit(cache=True, nogil=True, inline='always')
def integrate_into(q: np.ndarray, dv: np.ndarray, nq: int, base_nq: int, base_nv: int,
                   out: np.ndarray) -> None:
    """:func:`tree_integrate` on the dimensions alone (nq, the base's nq and nv)."""
    for k in range(nq - base_nq):
        out[base_nq + k] = q[base_nq + k] + dv[base_nv + k]
    if base_nq == 0:
        return
    if base_nq == 1:
        out[0] = q[0] + dv[0]
        return
    wx, wy, wz = dv[3], dv[4], dv[5]
    th2 = wx * wx + wy * wy + wz * wz
    th = math.sqrt(th2)
    if th < _SMALL_ANGLE_RAD:
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0          # (1 - cos th) / th^2
        c = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0  # (th - sin th) / th^3
        sh = 0.5 - th2 / 48.0 + th2 * th2 / 3840.0        # sin(th / 2) / th
        ch = math.cos(0.5 * th)
    else:
        s2 = math.sin(0.5 * th)
        b = 2.0 * s2 * s2 / th2
        c = (th - math.sin(th)) / (th2 * th)
        sh = s2 / th
        ch = math.cos(0.5 * th)
    # t = V(w) dv_lin, V = I + b [w]x + c [w]x^2.
    lx, ly, lz = dv[0], dv[1], dv[2]
    cx = wy * lz - wz * ly
    cy = wz * lx - wx * lz
    cz = wx * ly - wy * lx
    ccx = wy * cz - wz * cy
    ccy = wz * cx - wx * cz
    ccz = wx * cy - wy * cx
    tx = lx + b * cx + c * ccx
    ty = ly + b * cy + c * ccy
    tz = lz + b * cz + c * ccz
    x, y, z, w = q[3], q[4], q[5], q[6]
    out[0] = q[0] + ((1.0 - 2.0 * (y * y + z * z)) * tx + 2.0 * (x * y - z * w) * ty
                     + 2.0 * (x * z + y * w) * tz)
    out[1] = q[1] + (2.0 * (x * y + z * w) * tx + (1.0 - 2.0 * (x * x + z * z)) * ty
                     + 2.0 * (y * z - x * w) * tz)
    out[2] = q[2] + (2.0 * (x * z - y * w) * tx + 2.0 * (y * z + x * w) * ty
                     + (1.0 - 2.0 * (x * x + y * y)) * tz)
    # Quaternion product q * (sh w, ch).
    ex, ey, ez = sh * wx, sh * wy, sh * wz
    nx = w * ex + x * ch + y * ez - z * ey
    ny = w * ey - x * ez + y * ch + z * ex
    nz = w * ez + x * ey - y * ex + z * ch
    nw = w * ch - x * ex - y * ey - z * ez
    norm = math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
    out[3] = nx / norm
    out[4] = ny / norm
    out[5] = nz / norm
    out[6] = nw / norm


@njit(cache=True, nogil=True)
def tree_step(q: np.ndarray, v: np.ndarray, tau_free: np.ndarray, params: tuple, dt: float,
              substeps: int, rk4: bool) -> tuple:
    """Advance (q, v) by dt (s) in ``substeps`` equal steps; return (q_new, v_new, error code).

    The call shape of :func:`fes_sim.body.dynamics.hinge_step`: q (nq,), v
    (nv,), tau_free (n_free,) N m on the free joints, params of
    :func:`tree_parameters`; rk4 False selects semi-implicit Euler. Error
    codes: 0 ok, 1 q, 2 v, 3 tau not finite, 4 result not finite.
    """
    dims = params[5]
    nq, nv, base_nq, base_nv = dims[0], dims[1], dims[2], dims[3]
    n_free = nv - base_nv
    q_out = q.copy()
    v_out = v.copy()
    for k in range(nq):
        if not math.isfinite(q[k]):
            return q_out, v_out, 1
    for k in range(nv):
        if not math.isfinite(v[k]):
            return q_out, v_out, 2
    for k in range(n_free):
        if not math.isfinite(tau_free[k]):
            return q_out, v_out, 3
    if nv == 0:
        return q_out, v_out, 0
    joints, geo, gravity, passive, passive_idx = params[:5]
    bodies, points, law, work, rows, f_ext, base_stop = params[6:]
    rows[R_TAU, :] = 0.0
    f_ext[:, :] = 0.0
    # Stage s of RK4: velocity rows[R_VS + s], acceleration rows[R_ACC + s], its q rows[R_QS];
    # one call site of the right-hand side, so that numba inlines it once.
    qs, dq, tau, passive_out = rows[R_QS], rows[R_DQ], rows[R_TAU], rows[R_PASSIVE]
    h = dt / substeps
    n_stages = 4 if rk4 else 1
    for _ in range(substeps):
        for st in range(n_stages):
            if st == 0:
                for k in range(nq):
                    qs[k] = q_out[k]
                for k in range(nv):
                    rows[R_VS, k] = v_out[k]
            else:
                c = h if st == 3 else 0.5 * h
                for k in range(nv):
                    rows[R_VS + st, k] = v_out[k] + c * rows[R_ACC + st - 1, k]
                    dq[k] = c * rows[R_VS + st - 1, k]
                integrate_into(q_out, dq, nq, base_nq, base_nv, qs)
            _rhs(qs, rows[R_VS + st], tau_free, joints, geo, gravity, passive, passive_idx,
                 base_nq, base_nv, bodies, points, law, work, f_ext, tau, passive_out,
                 base_stop, rows[R_ACC + st])
        if rk4:
            for k in range(nv):
                dq[k] = h / 6.0 * (v_out[k] + 2.0 * rows[R_VS + 1, k] + 2.0 * rows[R_VS + 2, k]
                                   + rows[R_VS + 3, k])
                v_out[k] = v_out[k] + h / 6.0 * (rows[R_ACC, k] + 2.0 * rows[R_ACC + 1, k]
                                                 + 2.0 * rows[R_ACC + 2, k] + rows[R_ACC + 3, k])
        else:
            for k in range(nv):
                v_out[k] = v_out[k] + h * rows[R_ACC, k]
                dq[k] = h * v_out[k]
        integrate_into(q_out, dq, nq, base_nq, base_nv, qs)
        for k in range(nq):
            q_out[k] = qs[k]
    for k in range(nq):
        if not math.isfinite(q_out[k]):
            return q_out, v_out, 4
    for k in range(nv):
        if not math.isfinite(v_out[k]):
            return q_out, v_out, 4
    return q_out, v_out, 0


@njit(cache=True, nogil=True)
def tree_foot_wrenches(q: np.ndarray, v: np.ndarray, params: tuple, feet: np.ndarray,
                       foot_bodies: np.ndarray, origins: np.ndarray, rotations: np.ndarray,
                       out: np.ndarray, out_foot: np.ndarray) -> None:
    """Add the floor's wrench on each foot at every state (rows of q, v) into the outputs.

    q (n, nq), v (n, nv); feet (m,): the foot of each contact point of the
    params (0 .. n_feet - 1); foot_bodies (n_feet,), origins (n_feet, 3) m and
    rotations (n_feet, 3, 3): each foot frame's body, its origin and its axes
    in that body's frame. Force (N) and moment (N m) about the foot frame's
    origin: ``out`` (n, n_feet, 6) in world axes, ``out_foot`` (same shape)
    in the foot frame's axes.
    """
    work = tree_workspace(params)
    m = params[6].shape[0]
    n_feet = foot_bodies.shape[0]
    position, velocity, force = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    centre = np.empty((n_feet, 3))
    axes = np.empty((n_feet, 3, 3))
    for row in range(q.shape[0]):
        kinematics_into(q[row], v[row], params[0], params[1], work)
        tree_contact_forces_into(params, work, position, velocity, force)
        for f in range(n_feet):
            b = foot_bodies[f]
            x0, x1, x2, _, _, _ = _point(work, b, origins[f, 0], origins[f, 1], origins[f, 2])
            centre[f, 0] = x0
            centre[f, 1] = x1
            centre[f, 2] = x2
            # The foot frame's axes in the world: the body's rotation times the frame's.
            for a in range(3):
                for c in range(3):
                    if b < 0:
                        axes[f, a, c] = rotations[f, a, c]
                    else:
                        axes[f, a, c] = (work[b, W_ROT + 3 * a] * rotations[f, 0, c]
                                         + work[b, W_ROT + 3 * a + 1] * rotations[f, 1, c]
                                         + work[b, W_ROT + 3 * a + 2] * rotations[f, 2, c])
        start = out[row].copy()
        for k in range(m):
            f = feet[k]
            rx = position[k, 0] - centre[f, 0]
            ry = position[k, 1] - centre[f, 1]
            rz = position[k, 2] - centre[f, 2]
            fx, fy, fz = force[k, 0], force[k, 1], force[k, 2]
            out[row, f, 0] += fx
            out[row, f, 1] += fy
            out[row, f, 2] += fz
            out[row, f, 3] += ry * fz - rz * fy
            out[row, f, 4] += rz * fx - rx * fz
            out[row, f, 5] += rx * fy - ry * fx
        for f in range(n_feet):
            for c in range(3):
                for part in (0, 3):
                    out_foot[row, f, part + c] += (
                        axes[f, 0, c] * (out[row, f, part] - start[f, part])
                        + axes[f, 1, c] * (out[row, f, part + 1] - start[f, part + 1])
                        + axes[f, 2, c] * (out[row, f, part + 2] - start[f, part + 2]))


# The tree step as compiled loops take it (fes_sim.body.compiled_step).
TREE_STEP = BodyStep('tree', tree_step)
