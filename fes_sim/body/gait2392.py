"""gait2392's own leg kinematics, written out from its .osim data: the validation reference.

The lower-limb paths of :mod:`fes_sim.body.paths` are those of OpenSim's
gait2392 mapped onto the Human 36 body. This module computes the same
muscles' lengths the way the source model does, in the source model's own
frames and joints, so that fes_sim's geometry can be compared with it
(``fes-sim validate``, test/unit/test_body_paths.py). It is plain
Python/numpy, evaluated point by point; OpenSim itself is not a dependency.

The kinematics of the right leg, from
``Models/Gait2392_Simbody/gait2392_thelen2003muscle.osim`` of
github.com/opensim-org/opensim-models (Delp et al. 1990, IEEE Trans Biomed
Eng 37:757; knee: Yamaguchi & Zajac 1989, J Biomech 22:1), with the numbers
of the ``source`` block of ``config/lower_limb.yaml`` (m, rad; OpenSim
frames: x forward, y up, z right):

- pelvis: the ground frame here (the pelvis does not move);
- femur_r: origin at the hip centre (hip_r in the pelvis); hip angles 0;
- tibia_r (knee_r, a CustomJoint): origin at t(theta) in the femur frame,
  rotated by Rz(theta), with theta = knee_angle_r (negative in flexion) and
  t = (x(theta), y(theta), 0) the knee translation splines;
- talus_r (ankle_r, a CustomJoint): origin at the ankle centre (0,
  -tibia_length, 0) in the tibia frame, rotated by ankle_angle_r
  (dorsiflexion positive) about the ankle axis ``ankle_axis`` (unit vector in
  the tibia frame; gait2392's oblique ankle axis, 11.7 deg off the
  tibia's z axis);
- calcn_r (subtalar_r): origin at ``talus_to_calcn_m`` in the talus frame;
  the subtalar angle 0.

Conditional points are on the path while their coordinate (hip flexion at
0, knee_angle, ankle_angle in source signs) is in their closed range; moving
points follow their splines of knee_angle. Splines are OpenSim's SimmSpline
(:func:`fes_sim.body.paths.spline.fmm_spline`), evaluated here in Python, linear
beyond the knots.

Moment arms (:func:`moment_arm`) are central differences of the length in
fes_sim's joint angles and sign convention: r = -dL/dq with q the knee
flexion (= -knee_angle_r, so r = dL/dtheta) or the ankle dorsiflexion
(= ankle_angle_r, so r = -dL/d ankle_angle_r). OpenSim's own moment arm
about knee_angle_r is -dL/dtheta, the negative of ours.
"""

import math
from typing import Any, Mapping, Sequence

import numpy as np

from fes_sim.body.paths.spline import fmm_spline

# fes_sim joint (without side) -> (source coordinate, sign: fes_sim angle = sign * source angle).
JOINTS = {'knee': ('knee_angle', -1.0), 'ankle_dorsiflexion': ('ankle_angle', 1.0)}
# Central-difference step of :func:`moment_arm` (rad): truncation h^2 |L'''| / 6 ~ 1e-13 m,
# rounding ~ 1e-16 L / h ~ 1e-10 m [chosen].
STEP_RAD = 1e-6


def _spline(data: Mapping[str, Sequence[float]], t: float) -> float:
    """Value at t of the SimmSpline given by its knots and values (linear beyond them)."""
    x = np.asarray(data['knots'], dtype=float)
    y = np.asarray(data['values'], dtype=float)
    b, c, d = fmm_spline(x, y)
    if t <= x[0]:
        return float(y[0] + (t - x[0]) * b[0])
    if t >= x[-1]:
        return float(y[-1] + (t - x[-1]) * b[-1])
    i = int(np.searchsorted(x, t, side='right')) - 1
    dt = t - x[i]
    return float(y[i] + dt * (b[i] + dt * (c[i] + dt * d[i])))


def _rotation(axis: Sequence[float], angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about the unit vector ``axis`` (Rodrigues)."""
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _muscle(config: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    muscles = config['muscles']
    if name not in muscles or 'points' not in muscles[name]:
        known = ', '.join(m for m in muscles if 'points' in muscles[m])
        raise ValueError(f'muscle {name!r} is not a right-leg muscle of the file; known: {known}')
    return muscles[name]


def ankle_axis(config: Mapping[str, Any]) -> np.ndarray:
    """gait2392's ankle axis (unit vector, tibia frame) from ``source.ankle_axis``.

    ValueError names the field if it is missing or not three finite numbers
    of non-zero length.
    """
    value = config['source'].get('ankle_axis')
    if value is None:
        raise ValueError('source.ankle_axis is missing (gait2392 ankle_r axis in the tibia)')
    try:
        axis = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'source.ankle_axis must be 3 numbers, got {value!r}') from None
    if axis.shape != (3,) or not np.all(np.isfinite(axis)) or not np.linalg.norm(axis) > 0.0:
        raise ValueError(f'source.ankle_axis must be 3 finite numbers, not all 0, got {value!r}')
    return axis / np.linalg.norm(axis)


def path_points(config: Mapping[str, Any], name: str, knee_angle_rad: float = 0.0,
                ankle_angle_rad: float = 0.0) -> list[np.ndarray]:
    """Active points (m, source pelvis frame) of right-leg muscle ``name`` of the file.

    Hip and subtalar angles 0; ``knee_angle_rad`` = knee_angle_r (negative
    in flexion), ``ankle_angle_rad`` = ankle_angle_r (dorsiflexion positive).
    """
    src = config['source']
    for field, value in (('knee_angle_rad', knee_angle_rad),
                         ('ankle_angle_rad', ankle_angle_rad)):
        if not math.isfinite(value):
            raise ValueError(f'{field} must be finite, got {value!r}')
    coords = {'knee_angle': knee_angle_rad, 'ankle_angle': ankle_angle_rad, 'hip_flexion': 0.0}
    hip = np.asarray(src['hip_midpoint_m'], dtype=float) + [0.0, 0.0, 0.5 * src['hip_width_m']]
    knee_t = np.array([_spline(src['knee_translation']['x'], knee_angle_rad),
                       _spline(src['knee_translation']['y'], knee_angle_rad), 0.0])
    knee_r = _rotation((0.0, 0.0, 1.0), knee_angle_rad)
    ankle = np.array([0.0, -src['tibia_length_m'], 0.0])
    ankle_r = _rotation(ankle_axis(config), ankle_angle_rad)
    calcn = np.asarray(src['talus_to_calcn_m'], dtype=float)
    out = []
    for p in _muscle(config, name)['points']:
        if 'active_when' in p:
            low, high = p['range_rad']
            if not low <= coords[p['active_when']] <= high:
                continue
        if 'moving_with' in p:
            t = coords[p['moving_with']]
            local = np.array([_spline(p[axis], t) for axis in 'xyz'])
        else:
            local = np.asarray(p['location_m'], dtype=float)
        if p['body'] == 'pelvis':
            out.append(local)
        elif p['body'] == 'femur':
            out.append(hip + local)
        elif p['body'] == 'tibia':
            out.append(hip + knee_t + knee_r @ local)
        else:   # calcn
            out.append(hip + knee_t + knee_r @ (ankle + ankle_r @ (calcn + local)))
    return out


def muscle_length(config: Mapping[str, Any], name: str, knee_angle_rad: float = 0.0,
                  ankle_angle_rad: float = 0.0) -> float:
    """Muscle-tendon length (m) of right-leg muscle ``name`` in gait2392's own kinematics.

    ``config``: the lower-limb file as read (:func:`fes_sim.body.paths.config.read_config`);
    angles in the source's coordinates (see :func:`path_points`).
    """
    xs = path_points(config, name, knee_angle_rad, ankle_angle_rad)
    return sum(float(np.linalg.norm(b - a)) for a, b in zip(xs, xs[1:]))


def _switches(config: Mapping[str, Any], name: str, coordinate: str) -> list[float]:
    """Source angles (rad) where a conditional point of ``name`` on ``coordinate`` switches."""
    return [float(x) for p in _muscle(config, name)['points']
            if p.get('active_when') == coordinate for x in p['range_rad']]


def moment_arm(config: Mapping[str, Any], name: str, joint: str, angle_rad: float,
               knee_flexion_rad: float = 0.0, step_rad: float = STEP_RAD) -> float:
    """Moment arm (m) of right-leg muscle ``name`` at ``joint`` in gait2392, fes_sim's sign.

    ``joint``: 'knee' (``angle_rad`` the knee flexion, positive in flexion)
    or 'ankle_dorsiflexion' (``angle_rad`` the dorsiflexion, positive up,
    about gait2392's ankle axis; the knee flexed by ``knee_flexion_rad``).
    r = -dL/dq by a central difference of :func:`muscle_length` with step
    ``step_rad``; within a step of a conditional point's switch, where L
    has a kink, a one-sided difference on the side of ``angle_rad`` away
    from the switch.
    """
    if joint not in JOINTS:
        raise ValueError(f'joint {joint!r} unknown; known: {", ".join(JOINTS)}')
    if not step_rad > 0.0:
        raise ValueError(f'step_rad must be > 0, got {step_rad!r}')
    coordinate, sign = JOINTS[joint]

    def length(q: float) -> float:
        if joint == 'knee':
            return muscle_length(config, name, sign * q, 0.0)
        return muscle_length(config, name, -knee_flexion_rad, sign * q)
    low, high = angle_rad - step_rad, angle_rad + step_rad
    for s in _switches(config, name, coordinate):
        s_q = sign * s
        if abs(angle_rad - s_q) < step_rad:
            low, high = (angle_rad, high) if angle_rad >= s_q else (low, angle_rad)
    return -(length(high) - length(low)) / (high - low)
