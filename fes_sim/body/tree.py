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

Parameters ``params`` (:func:`tree_parameters`), a tuple of arrays, n =
n_bodies, n_free = free joints:

====  ===========  ==================  ================================================
 k    name         shape, dtype        content
====  ===========  ==================  ================================================
 0    parent       (n,) int64          parent body, -1 = the world
 1    kind         (n,) int64          JOINT_REVOLUTE (0), JOINT_FREE_FLYER (1) or
                                       JOINT_PRISMATIC (2)
 2    idx_q        (n,) int64          first index of the joint in q
 3    idx_v        (n,) int64          first index of the joint in v
 4    axis         (n, 3) float64      unit axis of a revolute or prismatic joint, in
                                       its frame
 5    place_rot    (n, 3, 3) float64   joint placement in the parent frame: rotation
 6    place_pos    (n, 3) float64      and position (m) of the joint frame
 7    mass         (n,) float64        body mass (kg)
 8    com          (n, 3) float64      centre of mass (m), body frame
 9    inertia_com  (n, 3, 3) float64   rotational inertia about the centre of mass
                                       (kg m^2), body frame axes
 10   gravity      (6,) float64        spatial gravity (m/s^2), world frame
 11   passive      (n_free, 8) float64 passive moments, columns PASSIVE_* below
 12   passive_idx  (n_free, 2) int64   q index of the hip and ankle of a knee's
                                       Riener-Edrich moment, -1 = held (angle in
                                       PASSIVE_RE_HIP / PASSIVE_RE_ANKLE)
 13   dims         (4,) int64          nq, nv, base_nq, base_nv (7, 6: free flyer;
                                       1, 1: prismatic base; 0, 0: fixed)
 14   contact_body (m,) int64          body of each floor contact point (m may be 0)
 15   contact_pt   (m, 3) float64      the point (m) in its body's frame
 16   contact      (5,) float64        the contact law's constants
                                       (:meth:`fes_sim.body.contact.ContactConfig.params`)
 17   scratch      tuple of arrays     work arrays the step overwrites (below)
====  ===========  ==================  ================================================

Floor contact: each point's force (:func:`fes_sim.body.contact.contact_force_components`,
the floor the plane z = 0 of the world frame) acts on its body at the point,
in every stage of the step (:func:`tree_contact_forces_into`).

The scratch arrays (entry 17) hold nothing from one call to the next (every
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
from fes_sim.body.passive import (andersen_knee_ligament_moment, riener_edrich_knee_moment,
                                  seat_moment)

JOINT_REVOLUTE = 0
JOINT_FREE_FLYER = 1
# A prismatic root joint: the base slides along one axis (e.g. a pelvis held in a
# standing frame, free to move vertically).
JOINT_PRISMATIC = 2

# Columns of the passive-moment matrix (params[11]).
(PASSIVE_DAMPING, PASSIVE_LIGAMENT, PASSIVE_RIENER, PASSIVE_RE_HIP, PASSIVE_RE_ANKLE,
 PASSIVE_RE_C, PASSIVE_SEAT, PASSIVE_SEAT_Q) = range(8)
N_PASSIVE = 8
# Columns of params[12].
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
    """Passive-moment arrays (params[11], params[12]) with every moment off."""
    return np.zeros((n_free, N_PASSIVE)), np.full((n_free, 2), -1, dtype=np.int64)


def tree_parameters(model: Any, passive: Optional[np.ndarray] = None,
                    passive_idx: Optional[np.ndarray] = None,
                    contact_body: Optional[np.ndarray] = None,
                    contact_point: Optional[np.ndarray] = None,
                    contact: Optional[np.ndarray] = None) -> tuple:
    """Return the params tuple of a Pinocchio model (module docstring), read once.

    ``model``: a pinocchio.Model whose joints are revolute (RX, RY, RZ,
    RevoluteUnaligned) and at most a free flyer as the first joint.
    ``passive`` (n_free, N_PASSIVE) and ``passive_idx`` (n_free, 2): the
    passive moments on the free joints (default none, :func:`no_passive`).
    ``contact_body`` (m,), ``contact_point`` (m, 3) m and ``contact``
    (N_PARAMS,): the floor contact points (:func:`body_point`) and the
    contact law (default: no contact). ValueError names an unsupported joint
    or a bad shape.
    """
    n = model.njoints - 1
    parent = np.empty(n, dtype=np.int64)
    kind = np.empty(n, dtype=np.int64)
    idx_q = np.empty(n, dtype=np.int64)
    idx_v = np.empty(n, dtype=np.int64)
    axis = np.zeros((n, 3))
    place_rot = np.empty((n, 3, 3))
    place_pos = np.empty((n, 3))
    mass = np.empty(n)
    com = np.empty((n, 3))
    inertia_com = np.empty((n, 3, 3))
    for i in range(n):
        joint = model.joints[i + 1]
        name = joint.shortname()
        if name == 'JointModelFreeFlyer':
            if i != 0:
                raise ValueError(f'tree_parameters: joint {model.names[i + 1]!r}: a free '
                                 f'flyer must be the first joint')
            kind[i] = JOINT_FREE_FLYER
        elif name in _PRISMATIC_AXES:
            if i != 0:
                raise ValueError(f'tree_parameters: joint {model.names[i + 1]!r}: a '
                                 f'prismatic joint must be the first joint (the base)')
            kind[i] = JOINT_PRISMATIC
            axis[i] = _PRISMATIC_AXES[name]
        elif name in _AXES:
            kind[i] = JOINT_REVOLUTE
            axis[i] = _AXES[name]
        elif name == 'JointModelRevoluteUnaligned':
            kind[i] = JOINT_REVOLUTE
            a = np.asarray(joint.extract().axis, dtype=float)
            axis[i] = a / np.linalg.norm(a)
        else:
            raise ValueError(f'tree_parameters: joint {model.names[i + 1]!r} is a {name}; '
                             f'supported: revolute (RX, RY, RZ, RevoluteUnaligned), and '
                             f'a free flyer or prismatic (PX, PY, PZ) base')
        parent[i] = model.parents[i + 1] - 1
        idx_q[i] = joint.idx_q
        idx_v[i] = joint.idx_v
        placement = model.jointPlacements[i + 1]
        place_rot[i] = placement.rotation
        place_pos[i] = placement.translation
        body = model.inertias[i + 1]
        mass[i] = body.mass
        com[i] = body.lever
        inertia_com[i] = body.inertia
    base_nq, base_nv = 0, 0
    if n > 0 and kind[0] == JOINT_FREE_FLYER:
        base_nq, base_nv = 7, 6
    elif n > 0 and kind[0] == JOINT_PRISMATIC:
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
    scratch = _scratch(n, model.nq, model.nv, n_free, m)
    return (parent, kind, idx_q, idx_v, axis, place_rot, place_pos, mass, com, inertia_com,
            gravity, passive, passive_idx, dims, contact_body, contact_point, contact, scratch)


def _scratch(n: int, nq: int, nv: int, n_free: int, m: int) -> tuple:
    """Return the step's work arrays (params entry 17): n bodies, m contact points.

    (the :func:`tree_workspace` arrays, then tau (nv,), passive (n_free,),
    f_ext (n, 6), the RK4 stages' velocities and accelerations (4, nv), dq
    (nv,), a stage's q (nq,), the contact points' positions and velocities
    (m, 3)).
    """
    return (np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 6)), np.zeros((n, 6, 6)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros(n), np.zeros(n), np.zeros((n, 6)), np.zeros((3, 3, 3)), np.zeros((6, 6)),
            np.zeros((6, 6)), np.zeros(nv), np.zeros(n_free), np.zeros((n, 6)),
            np.zeros((4, nv)), np.zeros((4, nv)), np.zeros(nv), np.zeros(nq), np.zeros((m, 3)),
            np.zeros((m, 3)))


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
# add into their parents without a coordinate transform.

@njit(cache=True, nogil=True)
def tree_workspace(params: tuple) -> tuple:
    """Return the scratch arrays of :func:`tree_kinematics` and :func:`tree_aba_into`.

    Views of one buffer: (rot (n, 3, 3), pos (n, 3) m: each body frame's
    orientation and origin in the world frame; vel (n, 6) m/s, rad/s: its
    spatial velocity in the world frame at the world origin; then the
    algorithm's intermediate terms): new arrays (the step uses those of the params).
    """
    n = params[0].shape[0]
    buf = np.empty(86 * n + 99)
    e = 86 * n
    return (buf[:9 * n].reshape((n, 3, 3)), buf[9 * n:12 * n].reshape((n, 3)),
            buf[12 * n:18 * n].reshape((n, 6)), buf[18 * n:24 * n].reshape((n, 6)),
            buf[24 * n:30 * n].reshape((n, 6)), buf[30 * n:66 * n].reshape((n, 6, 6)),
            buf[66 * n:72 * n].reshape((n, 6)), buf[72 * n:78 * n].reshape((n, 6)),
            buf[78 * n:79 * n], buf[79 * n:80 * n], buf[80 * n:e].reshape((n, 6)),
            buf[e:e + 27].reshape((3, 3, 3)), buf[e + 27:e + 63].reshape((6, 6)),
            buf[e + 63:e + 99].reshape((6, 6)))


@njit(cache=True, nogil=True, inline='always')
def _matmul3(a, b, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@njit(cache=True, nogil=True, inline='always')
def _axis_rotation(axis, angle, out):
    """Rotation matrix of ``angle`` (rad) about the unit ``axis`` (Rodrigues)."""
    s = math.sin(angle)
    c = math.cos(angle)
    t = 1.0 - c
    x, y, z = axis[0], axis[1], axis[2]
    out[0, 0] = c + t * x * x
    out[0, 1] = t * x * y - s * z
    out[0, 2] = t * x * z + s * y
    out[1, 0] = t * x * y + s * z
    out[1, 1] = c + t * y * y
    out[1, 2] = t * y * z - s * x
    out[2, 0] = t * x * z - s * y
    out[2, 1] = t * y * z + s * x
    out[2, 2] = c + t * z * z


@njit(cache=True, nogil=True, inline='always')
def _quaternion_rotation(x, y, z, w, out):
    """Rotation matrix of the unit quaternion (x, y, z, w)."""
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - z * w)
    out[0, 2] = 2.0 * (x * z + y * w)
    out[1, 0] = 2.0 * (x * y + z * w)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - x * w)
    out[2, 0] = 2.0 * (x * z - y * w)
    out[2, 1] = 2.0 * (y * z + x * w)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, nogil=True, inline='always')
def _cross_motion(m, u, out):
    """Write m x u into out (spatial motion cross product, [linear, angular])."""
    out[0] = m[4] * u[2] - m[5] * u[1] + m[1] * u[5] - m[2] * u[4]
    out[1] = m[5] * u[0] - m[3] * u[2] + m[2] * u[3] - m[0] * u[5]
    out[2] = m[3] * u[1] - m[4] * u[0] + m[0] * u[4] - m[1] * u[3]
    out[3] = m[4] * u[5] - m[5] * u[4]
    out[4] = m[5] * u[3] - m[3] * u[5]
    out[5] = m[3] * u[4] - m[4] * u[3]


@njit(cache=True, nogil=True, inline='always')
def tree_kinematics(q: np.ndarray, v: np.ndarray, params: tuple, work: tuple) -> None:
    """Forward kinematics of every body at (q, v), into ``work`` (:func:`tree_workspace`).

    Fills each body frame's orientation and origin in the world frame, its
    spatial velocity (world frame, at the world origin), its joint's motion
    subspace and velocity-product acceleration.
    """
    parent, kind, idx_q, idx_v, axis, place_rot, place_pos = params[:7]
    rot, pos, vel, sub, bias = work[:5]
    t = work[11]
    rel = t[0]
    for i in range(parent.shape[0]):
        p = parent[i]
        if kind[i] == JOINT_REVOLUTE:
            _axis_rotation(axis[i], q[idx_q[i]], t[1])
            _matmul3(place_rot[i], t[1], rel)
            if p < 0:
                for a in range(3):
                    pos[i, a] = place_pos[i, a]
                    for b in range(3):
                        rot[i, a, b] = rel[a, b]
            else:
                _matmul3(rot[p], rel, rot[i])
                for a in range(3):
                    pos[i, a] = (pos[p, a] + rot[p, a, 0] * place_pos[i, 0]
                                 + rot[p, a, 1] * place_pos[i, 1]
                                 + rot[p, a, 2] * place_pos[i, 2])
            # Motion subspace in the world frame: (o x a_w, a_w), a_w the world axis.
            ax = axis[i]
            r = rot[i]
            s = sub[i]
            for a in range(3):
                s[3 + a] = r[a, 0] * ax[0] + r[a, 1] * ax[1] + r[a, 2] * ax[2]
            s[0] = pos[i, 1] * s[5] - pos[i, 2] * s[4]
            s[1] = pos[i, 2] * s[3] - pos[i, 0] * s[5]
            s[2] = pos[i, 0] * s[4] - pos[i, 1] * s[3]
            rate = v[idx_v[i]]
            for a in range(6):
                vel[i, a] = (vel[p, a] if p >= 0 else 0.0) + s[a] * rate
            _cross_motion(vel[i], s, bias[i])
            for a in range(6):
                bias[i, a] *= rate
        elif kind[i] == JOINT_PRISMATIC:
            # The root slides along its axis: motion subspace (a_w, 0), no rotation.
            ax = axis[i]
            r = rot[i]
            s = sub[i]
            x = q[idx_q[i]]
            rate = v[idx_v[i]]
            for a in range(3):
                s[a] = (place_rot[i, a, 0] * ax[0] + place_rot[i, a, 1] * ax[1]
                        + place_rot[i, a, 2] * ax[2])
                s[3 + a] = 0.0
                pos[i, a] = place_pos[i, a] + s[a] * x
                for b in range(3):
                    r[a, b] = place_rot[i, a, b]
            for a in range(6):
                vel[i, a] = s[a] * rate
                bias[i, a] = 0.0
        else:
            # The free flyer (the root): v = [linear, angular] in the base frame.
            k = idx_q[i]
            _quaternion_rotation(q[k + 3], q[k + 4], q[k + 5], q[k + 6], t[1])
            _matmul3(place_rot[i], t[1], rot[i])
            for a in range(3):
                pos[i, a] = (place_pos[i, a] + place_rot[i, a, 0] * q[k]
                             + place_rot[i, a, 1] * q[k + 1] + place_rot[i, a, 2] * q[k + 2])
            j = idx_v[i]
            r = rot[i]
            for a in range(3):
                vel[i, a] = r[a, 0] * v[j] + r[a, 1] * v[j + 1] + r[a, 2] * v[j + 2]
                vel[i, 3 + a] = r[a, 0] * v[j + 3] + r[a, 1] * v[j + 4] + r[a, 2] * v[j + 5]
            # Linear part at the world origin: v_o + o x omega.
            o = pos[i]
            w = vel[i]
            vel[i, 0] += o[1] * w[5] - o[2] * w[4]
            vel[i, 1] += o[2] * w[3] - o[0] * w[5]
            vel[i, 2] += o[0] * w[4] - o[1] * w[3]
            for a in range(6):
                bias[i, a] = 0.0
                sub[i, a] = 0.0


@njit(cache=True, nogil=True, inline='always')
def _world_inertia(params, work, i, out):
    """Spatial inertia (6, 6) of body i in the world frame at the world origin."""
    mass, com, inertia_com = params[7], params[8], params[9]
    rot, pos = work[0], work[1]
    t = work[11]
    m = mass[i]
    r = rot[i]
    c = com[i]
    cx = pos[i, 0] + r[0, 0] * c[0] + r[0, 1] * c[1] + r[0, 2] * c[2]
    cy = pos[i, 1] + r[1, 0] * c[0] + r[1, 1] * c[1] + r[1, 2] * c[2]
    cz = pos[i, 2] + r[2, 0] * c[0] + r[2, 1] * c[1] + r[2, 2] * c[2]
    ic = inertia_com[i]
    for a in range(3):
        for b in range(3):
            t[1, a, b] = r[a, 0] * ic[0, b] + r[a, 1] * ic[1, b] + r[a, 2] * ic[2, b]
    for a in range(3):
        for b in range(3):
            t[2, a, b] = t[1, a, 0] * r[b, 0] + t[1, a, 1] * r[b, 1] + t[1, a, 2] * r[b, 2]
    cc = cx * cx + cy * cy + cz * cz
    cw = (cx, cy, cz)
    for a in range(3):
        for b in range(3):
            out[a, b] = m if a == b else 0.0
            out[3 + a, 3 + b] = t[2, a, b] + m * ((cc if a == b else 0.0) - cw[a] * cw[b])
    mx, my, mz = m * cx, m * cy, m * cz
    # Lower-left block m [c]x, upper-right its transpose.
    out[3, 0] = 0.0
    out[3, 1] = -mz
    out[3, 2] = my
    out[4, 0] = mz
    out[4, 1] = 0.0
    out[4, 2] = -mx
    out[5, 0] = -my
    out[5, 1] = mx
    out[5, 2] = 0.0
    for a in range(3):
        for b in range(3):
            out[a, 3 + b] = out[3 + b, a]


@njit(cache=True, nogil=True, inline='always')
def _solve_spd6(a, b, out, chol):
    """Solve a x = b for a symmetric positive definite 6x6 a (Cholesky); chol: scratch."""
    for j in range(6):
        s = a[j, j]
        for k in range(j):
            s -= chol[j, k] * chol[j, k]
        d = math.sqrt(s)
        chol[j, j] = d
        for i in range(j + 1, 6):
            s = a[i, j]
            for k in range(j):
                s -= chol[i, k] * chol[j, k]
            chol[i, j] = s / d
    for i in range(6):
        s = b[i]
        for k in range(i):
            s -= chol[i, k] * out[k]
        out[i] = s / chol[i, i]
    for i in range(5, -1, -1):
        s = out[i]
        for k in range(i + 1, 6):
            s -= chol[k, i] * out[k]
        out[i] = s / chol[i, i]


@njit(cache=True, nogil=True, inline='always')
def tree_aba_into(tau: np.ndarray, f_ext: np.ndarray, params: tuple, work: tuple,
                  dv: np.ndarray) -> None:
    """Write dv/dt (nv,) into ``dv``: the articulated-body algorithm after :func:`tree_kinematics`.

    tau (nv,): generalized forces (N m on the joints; the free flyer's entries
    a wrench on the base in its frame, N and N m: zero when unactuated).
    f_ext (n_bodies, 6): external spatial forces, world frame, about the world
    origin (module docstring).
    """
    parent, kind, idx_v = params[0], params[1], params[3]
    gravity = params[10]
    rot, pos, vel, sub, bias, ia, pa, u_vec, d_inv, u_sc, acc = work[:11]
    chol = work[12]
    vec = work[13]
    n = parent.shape[0]
    for i in range(n):
        _world_inertia(params, work, i, ia[i])
        h = vec[0]
        w = vel[i]
        for a in range(6):
            s = 0.0
            for b in range(6):
                s += ia[i, a, b] * w[b]
            h[a] = s
        # pa = vel x* (I vel) - f_ext (force cross product).
        pa[i, 0] = w[4] * h[2] - w[5] * h[1] - f_ext[i, 0]
        pa[i, 1] = w[5] * h[0] - w[3] * h[2] - f_ext[i, 1]
        pa[i, 2] = w[3] * h[1] - w[4] * h[0] - f_ext[i, 2]
        pa[i, 3] = w[4] * h[5] - w[5] * h[4] + w[1] * h[2] - w[2] * h[1] - f_ext[i, 3]
        pa[i, 4] = w[5] * h[3] - w[3] * h[5] + w[2] * h[0] - w[0] * h[2] - f_ext[i, 4]
        pa[i, 5] = w[3] * h[4] - w[4] * h[3] + w[0] * h[1] - w[1] * h[0] - f_ext[i, 5]
    for i in range(n - 1, -1, -1):
        if kind[i] == JOINT_FREE_FLYER:
            continue           # the free flyer is the root: nothing to pass on
        s = sub[i]
        ii = ia[i]
        ui = u_vec[i]
        dd = 0.0
        us = tau[idx_v[i]]
        for a in range(6):
            x = 0.0
            for b in range(6):
                x += ii[a, b] * s[b]
            ui[a] = x
            dd += s[a] * x
            us -= s[a] * pa[i, a]
        d_inv[i] = 1.0 / dd
        u_sc[i] = us
        p = parent[i]
        if p < 0:
            continue
        # Parent += I^A - U U^T / D and p^A + I^A c + U (u - U.c) / D.
        c = bias[i]
        uc = 0.0
        for a in range(6):
            uc += ui[a] * c[a]
        g = (us - uc) * d_inv[i]
        for a in range(6):
            x = pa[i, a] + ui[a] * g
            for b in range(6):
                x += ii[a, b] * c[b]
                ia[p, a, b] += ii[a, b] - ui[a] * ui[b] * d_inv[i]
            pa[p, a] += x
    for i in range(n):
        p = parent[i]
        if kind[i] != JOINT_FREE_FLYER:
            ai = acc[i]
            x = u_sc[i]
            for a in range(6):
                ai[a] = (acc[p, a] if p >= 0 else -gravity[a]) + bias[i, a]
                x -= u_vec[i, a] * ai[a]
            qdd = x * d_inv[i]
            dv[idx_v[i]] = qdd
            for a in range(6):
                ai[a] += sub[i, a] * qdd
        else:
            # Free flyer: I^A a = X^-T tau_base - p^A; dv = X^-1 (a + g), X: base to world.
            r = rot[i]
            o = pos[i]
            k = idx_v[i]
            rhs = vec[1]
            for a in range(3):
                rhs[a] = r[a, 0] * tau[k] + r[a, 1] * tau[k + 1] + r[a, 2] * tau[k + 2]
                rhs[3 + a] = r[a, 0] * tau[k + 3] + r[a, 1] * tau[k + 4] + r[a, 2] * tau[k + 5]
            rhs[3] += o[1] * rhs[2] - o[2] * rhs[1]
            rhs[4] += o[2] * rhs[0] - o[0] * rhs[2]
            rhs[5] += o[0] * rhs[1] - o[1] * rhs[0]
            for a in range(6):
                rhs[a] -= pa[i, a]
            _solve_spd6(ia[i], rhs, acc[i], chol)
            m = vec[2]
            for a in range(6):
                m[a] = acc[i, a] + gravity[a]
            # Linear part at the base origin: a_o - o x alpha; then both into the base frame.
            lx = m[0] - (o[1] * m[5] - o[2] * m[4])
            ly = m[1] - (o[2] * m[3] - o[0] * m[5])
            lz = m[2] - (o[0] * m[4] - o[1] * m[3])
            for a in range(3):
                dv[k + a] = r[0, a] * lx + r[1, a] * ly + r[2, a] * lz
                dv[k + 3 + a] = r[0, a] * m[3] + r[1, a] * m[4] + r[2, a] * m[5]


@njit(cache=True, nogil=True)
def tree_aba(q: np.ndarray, v: np.ndarray, tau: np.ndarray, f_ext: np.ndarray,
             params: tuple) -> np.ndarray:
    """Return dv/dt (nv,) at (q, v) under tau (nv,) and f_ext (n_bodies, 6): as pinocchio.aba."""
    work = tree_workspace(params)
    dv = np.empty(v.shape[0])
    tree_kinematics(q, v, params, work)
    tree_aba_into(tau, f_ext, params, work, dv)
    return dv


@njit(cache=True, nogil=True)
def tree_point_kinematics(work: tuple, bodies: np.ndarray, points: np.ndarray,
                          position: np.ndarray, velocity: np.ndarray) -> None:
    """World position (m) and velocity (m/s) of points fixed in bodies, after tree_kinematics.

    bodies (m,) int64: body of each point (-1 = the world: a point that does
    not move); points (m, 3): positions in the body frames (m). Writes
    ``position`` and ``velocity`` (m, 3), both in the world frame.
    """
    rot, pos, vel = work[0], work[1], work[2]
    for k in range(bodies.shape[0]):
        b = bodies[k]
        r = points[k]
        if b < 0:
            for a in range(3):
                position[k, a] = r[a]
                velocity[k, a] = 0.0
            continue
        for a in range(3):
            position[k, a] = (pos[b, a] + rot[b, a, 0] * r[0] + rot[b, a, 1] * r[1]
                              + rot[b, a, 2] * r[2])
        x = position[k]
        w = vel[b]
        # The spatial velocity at the world origin, moved to the point: v_o + omega x x.
        velocity[k, 0] = w[0] + w[4] * x[2] - w[5] * x[1]
        velocity[k, 1] = w[1] + w[5] * x[0] - w[3] * x[2]
        velocity[k, 2] = w[2] + w[3] * x[1] - w[4] * x[0]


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

@njit(cache=True, nogil=True, inline='always')
def tree_passive_into(q: np.ndarray, v: np.ndarray, params: tuple, out: np.ndarray) -> None:
    """Write the passive moments (N m) on the free joints into out (n_free,)."""
    passive, passive_idx, dims = params[11], params[12], params[13]
    base_nq, base_nv = dims[2], dims[3]
    for k in range(passive.shape[0]):
        p = passive[k]
        qk = q[base_nq + k]
        m = -p[PASSIVE_DAMPING] * v[base_nv + k]
        if p[PASSIVE_LIGAMENT] != 0.0:
            m += p[PASSIVE_LIGAMENT] * andersen_knee_ligament_moment(qk)
        if p[PASSIVE_RIENER] != 0.0:
            hip_i = passive_idx[k, PASSIVE_RE_HIP_Q]
            ankle_i = passive_idx[k, PASSIVE_RE_ANKLE_Q]
            m += riener_edrich_knee_moment(q[hip_i] if hip_i >= 0 else p[PASSIVE_RE_HIP], qk,
                                           q[ankle_i] if ankle_i >= 0 else p[PASSIVE_RE_ANKLE],
                                           p[PASSIVE_RE_C])
        if p[PASSIVE_SEAT] != 0.0:
            m += seat_moment(qk, v[base_nv + k], p[PASSIVE_SEAT_Q])
        out[k] = m


@njit(cache=True, nogil=True)
def tree_contact_forces_into(params: tuple, work: tuple, position: np.ndarray,
                             velocity: np.ndarray, force: np.ndarray) -> None:
    """Floor contact of every contact point after :func:`tree_kinematics` (m points).

    Writes each point's world position (m) and velocity (m/s) into
    ``position`` and ``velocity`` (m, 3) and the floor's force on it (N,
    world frame) into ``force`` (m, 3).
    """
    bodies, points, law = params[14], params[15], params[16]
    tree_point_kinematics(work, bodies, points, position, velocity)
    for k in range(bodies.shape[0]):
        fx, fy, fz = contact_force_components(position[k, 0], position[k, 1], position[k, 2],
                                              velocity[k, 0], velocity[k, 1], velocity[k, 2],
                                              law)
        force[k, 0] = fx
        force[k, 1] = fy
        force[k, 2] = fz


@njit(cache=True, nogil=True, inline='always')
def _rhs(q, v, tau_free, params, work, tau, passive, f_ext, dv, position, velocity):
    """dv/dt under tau_free, the passive moments and the floor contact (if any)."""
    base_nv = params[13][3]
    tree_passive_into(q, v, params, passive)
    for k in range(passive.shape[0]):
        tau[base_nv + k] = tau_free[k] + passive[k]
    tree_kinematics(q, v, params, work)
    bodies = params[14]
    if bodies.shape[0] > 0:
        law = params[16]
        f_ext[:] = 0.0
        tree_point_kinematics(work, bodies, params[15], position, velocity)
        for k in range(bodies.shape[0]):
            fx, fy, fz = contact_force_components(position[k, 0], position[k, 1],
                                                  position[k, 2], velocity[k, 0],
                                                  velocity[k, 1], velocity[k, 2], law)
            b = bodies[k]
            if b >= 0 and fz != 0.0:
                x = position[k]
                f_ext[b, 0] += fx
                f_ext[b, 1] += fy
                f_ext[b, 2] += fz
                f_ext[b, 3] += x[1] * fz - x[2] * fy
                f_ext[b, 4] += x[2] * fx - x[0] * fz
                f_ext[b, 5] += x[0] * fy - x[1] * fx
    tree_aba_into(tau, f_ext, params, work, dv)


@njit(cache=True, nogil=True)
def tree_acceleration(q: np.ndarray, v: np.ndarray, tau_free: np.ndarray,
                      params: tuple) -> np.ndarray:
    """dv/dt (nv,) under tau_free (n_free,) N m, the passive moments and the floor contact.

    What :func:`tree_step` integrates.
    """
    nv = params[13][1]
    n_free = params[11].shape[0]
    m = params[14].shape[0]
    dv = np.empty(nv)
    _rhs(q, v, tau_free, params, tree_workspace(params), np.zeros(nv), np.empty(n_free),
         np.zeros((params[0].shape[0], 6)), dv, np.empty((m, 3)), np.empty((m, 3)))
    return dv


@njit(cache=True, nogil=True)
def tree_integrate(q: np.ndarray, dv: np.ndarray, params: tuple, out: np.ndarray) -> None:
    """Write q (+) dv into out, as pinocchio.integrate: joints add, the base composes exp(dv).

    Free flyer: position p + R V(w) dv_lin, orientation quaternion q * exp(w/2)
    (normalised), with R the orientation and w = dv_ang, both in the base frame.
    """
    nq, base_nq, base_nv = params[13][0], params[13][2], params[13][3]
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
    nq, nv = params[13][0], params[13][1]
    n_free = params[11].shape[0]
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
    scratch = params[17]
    work = scratch[:14]
    tau, passive, f_ext = scratch[14], scratch[15], scratch[16]
    # Stage s of RK4: velocity vs[s], acceleration acc[s]; one call site of the right-hand
    # side, so that numba inlines it once.
    vs, acc, dq, qs = scratch[17], scratch[18], scratch[19], scratch[20]
    position, velocity = scratch[21], scratch[22]
    tau[:] = 0.0
    f_ext[:] = 0.0
    h = dt / substeps
    n_stages = 4 if rk4 else 1
    for _ in range(substeps):
        for st in range(n_stages):
            if st == 0:
                qs[:] = q_out
                vs[0, :] = v_out
            else:
                c = h if st == 3 else 0.5 * h
                for k in range(nv):
                    vs[st, k] = v_out[k] + c * acc[st - 1, k]
                    dq[k] = c * vs[st - 1, k]
                tree_integrate(q_out, dq, params, qs)
            _rhs(qs, vs[st], tau_free, params, work, tau, passive, f_ext, acc[st], position,
                 velocity)
        if rk4:
            for k in range(nv):
                dq[k] = h / 6.0 * (v_out[k] + 2.0 * vs[1, k] + 2.0 * vs[2, k] + vs[3, k])
                v_out[k] = v_out[k] + h / 6.0 * (acc[0, k] + 2.0 * acc[1, k] + 2.0 * acc[2, k]
                                                 + acc[3, k])
        else:
            for k in range(nv):
                v_out[k] = v_out[k] + h * acc[0, k]
                dq[k] = h * v_out[k]
        tree_integrate(q_out, dq, params, qs)
        q_out[:] = qs
    for k in range(nq):
        if not math.isfinite(q_out[k]):
            return q_out, v_out, 4
    for k in range(nv):
        if not math.isfinite(v_out[k]):
            return q_out, v_out, 4
    return q_out, v_out, 0


@njit(cache=True, nogil=True)
def tree_foot_wrenches(q: np.ndarray, v: np.ndarray, params: tuple, feet: np.ndarray,
                       foot_bodies: np.ndarray, origins: np.ndarray, out: np.ndarray) -> None:
    """Add the floor's wrench on each foot at every state (rows of q, v) into ``out``.

    q (n, nq), v (n, nv); feet (m,): the foot of each contact point of the
    params (0 .. n_feet - 1); foot_bodies (n_feet,), origins (n_feet, 3) m:
    each foot frame's body and origin in that body's frame. out (n, n_feet,
    6): force (N) and moment (N m) about the foot frame's origin, world axes.
    """
    work = tree_workspace(params)
    m = params[14].shape[0]
    position, velocity, force = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    centre = np.empty((foot_bodies.shape[0], 1, 3))
    speed = np.empty((foot_bodies.shape[0], 1, 3))
    for row in range(q.shape[0]):
        tree_kinematics(q[row], v[row], params, work)
        tree_contact_forces_into(params, work, position, velocity, force)
        for f in range(foot_bodies.shape[0]):
            tree_point_kinematics(work, foot_bodies[f:f + 1], origins[f:f + 1], centre[f],
                                  speed[f])
        for k in range(m):
            f = feet[k]
            o = centre[f, 0]
            rx, ry, rz = position[k, 0] - o[0], position[k, 1] - o[1], position[k, 2] - o[2]
            fx, fy, fz = force[k, 0], force[k, 1], force[k, 2]
            w = out[row, f]
            w[0] += fx
            w[1] += fy
            w[2] += fz
            w[3] += ry * fz - rz * fy
            w[4] += rz * fx - rx * fz
            w[5] += rx * fy - ry * fx


# The tree step as compiled loops take it (fes_sim.body.compiled_step).
TREE_STEP = BodyStep('tree', tree_step)
