"""Compliant foot-floor contact: Hunt-Crossley normal force, regularised Coulomb friction.

The floor is the plane z = 0 of the world frame (REP 103: z up); a contact
point fixed in a foot segment penetrates it by d = -z >= 0 at the rate
d' = -z' (m, m/s). On each point (:func:`contact_force`):

- normal force (N), Hunt & Crossley 1975 as Simbody's ``HuntCrossleyForce``
  writes it, f = k x^n (1 + 3/2 c v) [Simbody], clamped so that damping
  never pulls the foot down:
  F_n = k d^n max(0, 1 + 3/2 c d') for d > 0, else 0;
- friction (N), Coulomb regularised with tanh, opposite to the sliding
  velocity v_t (the horizontal part of the point's velocity):
  F_t = -mu F_n tanh(|v_t| / v_0) v_t / |v_t| (0 when v_t = 0); it reaches
  0.76 mu F_n at |v_t| = v_0 and saturates at mu F_n. Its slope at rest,
  mu F_n / v_0, is a viscous creep: a tangential load f < mu F_n lets the
  point slide at v_0 atanh(f / (mu F_n)).

Both forces are continuous: F_n -> 0 as d -> 0 (n > 0), and F_t is a
multiple of F_n. The force acts on the foot at the contact point itself
(the body point, d below the floor surface).

Constants (:class:`ContactConfig` defaults), each with its unit and source:

- exponent n = 1.5 (1): Hertz's sphere on a plane, the value Simbody's
  HuntCrossleyForce uses [Simbody].
- stiffness k = 5e5 N/m^1.5 [chosen by us: 3 mm static penetration of each
  of the 8 points of a 73 kg subject standing on both feet, even share
  89.5 N per point, k = 89.5 / 0.003^1.5 = 5.4e5, rounded; it gives 3.2 mm].
  The contact sphere of [Falisse] (radius 0.032 m, plane-strain modulus
  1e6 N/m^2, k = (4/3) sqrt(R) (E^(2/3) / 2)^(3/2) = 8.4e4 N/m^1.5 by
  Simbody's SmoothSphereHalfSpaceForce) would sink 10 mm under that share.
- dissipation c = 2.0 s/m [Falisse, confirmed in PredSim.cpp].
- friction coefficient mu = 0.8 [Falisse: static and dynamic friction 0.8,
  confirmed in PredSim.cpp; their viscous friction 0.5 s/m is left out].
- transition speed v_0 = 0.05 m/s [chosen by us, between OpenSim's and
  Simbody's default transition velocity 0.01 m/s (opensim-core
  HuntCrossleyForce.cpp, confirmed) and Falisse's 0.2 m/s (confirmed):
  a round value that keeps the friction's time constant v_0 / (mu g) at the
  peak load of a 2 cm landing (:data:`PEAK_LOAD_FACTOR` times the weight)
  at 0.98 ms, twice what one RK4 step of 1 ms needs (:func:`contact_substeps`),
  so that a body whose joints are held lands and stands with one step per
  1 ms exchange step; 0.01 m/s would need three].
- Ackermann & van den Bogert 2010 (J Biomech 43:1055) use a cubic spring
  with linear damping (csu-hmc/gait2d ``algait2de/contact.a``); gait2d's
  example constants are 5e7 N/m^3, 0.85 s/m, mu 1.0, 0.01 m/s (its
  ``data/example_constants.yml``, confirmed there; not checked against the
  paper). Set ``exponent: 3`` and those values to use that spring.

Contact points (:data:`DEFAULT_POINTS`): heel, first and fifth metatarsal
heads and toe tip, on the sole of the foot segment (``{side}_foot``, origin
the ankle centre; :mod:`fes_sim.body.anthropometry`), scaled with the
subject: a point at ``forward_fraction`` a and ``lateral_fraction`` b sits
at x = -HEEL H + a FOOT_LENGTH H, y = -/+ b FOOT_LENGTH H (right/left foot:
lateral is -y on the right, +y on the left), z = -FOOT_HEIGHT H. The
fractions place the contact sphere centres of [Falisse] (3dpredictsim
``PredSim.cpp``, right calcaneus frame, m: heel (0.0019, -0.0038),
medial forefoot (0.1484, -0.0287), lateral forefoot (0.1330, 0.0516),
hallux on the toes (0.2234, -0.0178); x forward, second number lateral)
on Human 36's foot, by our mapping: the heel sphere at Human 36's heel
(HEEL behind the ankle [H36 xheel]), the hallux sphere at its toe tip
(FOOT_LENGTH ahead of the heel [de Leva 1996]), the two forefoot spheres
(the first and fifth metatarsal heads) in proportion along and across the
foot, lengths relative to the heel-to-hallux distance 0.2215 m.

Standing penetration (default constants, 73 kg, half the weight, 358 N, on
each foot): 3.2 mm at an even share; with the load through the ankle centre
(a free ankle carries no moment) the rigid foot tilts and the heel takes
74 %: heel 6.5 mm, first metatarsal head 2.6 mm, fifth 1.5 mm, toe tip
0.06 mm (:func:`rigid_foot_loads`). :data:`STANDING_PENETRATION_BAND_M`
bounds the even share and the deepest point.

Compiled functions (numba, callable from other compiled code, e.g. inside
the stages of a body step) take ``params``, the float64 array of
:meth:`ContactConfig.params` (layout: the ``PARAM_*`` indices below). They
do not check their inputs: a NaN in gives a NaN out, for the caller's
finiteness check.

Sources:
[Simbody] simbody/simbody ``Simbody/include/simbody/internal/HuntCrossleyForce.h``
(Hunt & Crossley 1975, ASME J Appl Mech, June 1975, 440-445; Sherman, Seth & Delp 2011,
Procedia IUTAM 2:241) and ``Simbody/src/SmoothSphereHalfSpaceForce.cpp``.
[Falisse] Falisse et al. 2019, J R Soc Interface 16:20190402; constants and
sphere locations read in antoinefalisse/3dpredictsim
``ExternalFunctions/PredSim.cpp``.
"""

from dataclasses import dataclass, fields, replace
import math
from typing import Any, Mapping, Optional, Sequence

from numba import njit
import numpy as np

from fes_sim.body.anthropometry import (Anthropometry, FOOT_HEIGHT, FOOT_LENGTH, HEEL,
                                        SIDES)
from fes_sim.keys import refuse_unknown

# Gravity (m/s^2): the body's (fes_sim.body.dynamics.GRAVITY_M_S2, Pinocchio's default).
GRAVITY_M_S2 = 9.81

# Layout of the params array of the compiled functions (ContactConfig.params).
PARAM_STIFFNESS = 0          # k, N/m^exponent
PARAM_EXPONENT = 1           # n, 1
PARAM_DAMPING = 2            # c, s/m
PARAM_FRICTION = 3           # mu, 1
PARAM_TRANSITION_SPEED = 4   # v_0, m/s
N_PARAMS = 5

# Largest contact load of a landing, in multiples of the static load [measured: a
# point mass carrying its 1/8 share of 73 kg, dropped from 2 cm onto one point with
# the default constants, peaks at 6.2 times its weight; test_body_contact checks it].
PEAK_LOAD_FACTOR = 6.5
# Sub-step rule (contact_substeps) [chosen]: RK4 steps per period of the linearised
# normal oscillation (at h omega = 0.31 RK4's amplitude error is 7e-6 per step), and
# the largest h lambda on a decaying mode (RK4 damps monotonically for h lambda below
# 2.785; 2 keeps a margin).
STEPS_PER_PERIOD = 20
DECAY_STEP_LIMIT = 2.0

# Static penetration of a foot standing with half the weight of the default subject:
# the documented band (m) for the even share and the rigid foot loaded through the
# ankle (module docstring).
STANDING_PENETRATION_BAND_M = (1e-3, 8e-3)


@dataclass(frozen=True)
class ContactPoint:
    """A contact point on the sole, scaled with the subject (module docstring).

    forward_fraction: from the heel towards the toe tip, in foot lengths (0 at
    the heel, 1 at the toe tip). lateral_fraction: across the foot, in foot
    lengths, positive towards the little toe, negative towards the big toe.
    """

    name: str
    forward_fraction: float
    lateral_fraction: float


# [Falisse] sphere centres mapped onto the Human 36 foot (module docstring).
DEFAULT_POINTS: tuple[ContactPoint, ...] = (
    ContactPoint('heel', 0.0, 0.0),
    ContactPoint('first_metatarsal_head', 0.661, -0.112),
    ContactPoint('fifth_metatarsal_head', 0.592, 0.250),
    ContactPoint('toe_tip', 1.0, -0.063),
)

_POINT_KEYS = ('forward_fraction', 'lateral_fraction')


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f'{where} must be a number, got {value!r}')
    if not math.isfinite(float(value)):
        raise ValueError(f'{where} must be finite, got {value!r}')
    return float(value)


@dataclass(frozen=True)
class ContactConfig:
    """Constants of the foot-floor contact and its points; units in the field names.

    stiffness_n_per_m_exponent: k (N/m^exponent). exponent: n (1, >= 1).
    damping_s_per_m: Hunt-Crossley dissipation c (s/m). friction_coefficient:
    mu (1). transition_speed_m_s: v_0 of the friction (m/s). points: the
    contact points of each foot (the left foot mirrors the right). Defaults
    and sources: module docstring.
    """

    stiffness_n_per_m_exponent: float = 5e5
    exponent: float = 1.5
    damping_s_per_m: float = 2.0
    friction_coefficient: float = 0.8
    transition_speed_m_s: float = 0.05
    points: tuple[ContactPoint, ...] = DEFAULT_POINTS

    def validated(self) -> 'ContactConfig':
        """Return a normalised copy, or raise ValueError naming the bad field."""
        values = {}
        for name, low, strict in (('stiffness_n_per_m_exponent', 0.0, True),
                                  ('exponent', 1.0, False),
                                  ('damping_s_per_m', 0.0, False),
                                  ('friction_coefficient', 0.0, False),
                                  ('transition_speed_m_s', 0.0, True)):
            value = _number(f'contact.{name}', getattr(self, name))
            if value < low or (strict and value == low):
                raise ValueError(f'contact.{name} must be {">" if strict else ">="} {low:g}, '
                                 f'got {value!r}')
            values[name] = value
        if isinstance(self.points, (str, bytes)) or not isinstance(self.points, Sequence):
            raise ValueError(f'contact.points must be a list of ContactPoint, got {self.points!r}')
        points = []
        for point in self.points:
            if not isinstance(point, ContactPoint):
                raise ValueError(f'contact.points: {point!r} is not a ContactPoint')
            where = f'contact.points.{point.name}'
            forward = _number(f'{where}.forward_fraction', point.forward_fraction)
            lateral = _number(f'{where}.lateral_fraction', point.lateral_fraction)
            if not 0.0 <= forward <= 1.0:
                raise ValueError(f'{where}.forward_fraction must be in [0, 1] (heel to toe '
                                 f'tip), got {forward!r}')
            if not -0.5 <= lateral <= 0.5:
                raise ValueError(f'{where}.lateral_fraction must be in [-0.5, 0.5] foot '
                                 f'lengths, got {lateral!r}')
            points.append(ContactPoint(str(point.name), forward, lateral))
        if not points:
            raise ValueError('contact.points: a foot needs at least one contact point')
        names = [p.name for p in points]
        if len(set(names)) != len(names):
            raise ValueError(f'contact.points names a point twice: {names}')
        return replace(self, points=tuple(points), **values)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> 'ContactConfig':
        """Build from a scenario's ``contact:`` block; ValueError names a bad or unknown key.

        ``points`` (optional) maps each point's name to its
        ``forward_fraction`` and ``lateral_fraction``; it replaces the default
        points.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f'contact must be a mapping, got {data!r}')
        refuse_unknown('contact', data, [f.name for f in fields(cls)])
        values = dict(data)
        if 'points' in values:
            values['points'] = _points_from_mapping(values['points'])
        return cls(**values).validated()

    def params(self) -> np.ndarray:
        """Return the float64 array (N_PARAMS,) of the compiled functions, PARAM_* layout."""
        out = np.empty(N_PARAMS)
        out[PARAM_STIFFNESS] = self.stiffness_n_per_m_exponent
        out[PARAM_EXPONENT] = self.exponent
        out[PARAM_DAMPING] = self.damping_s_per_m
        out[PARAM_FRICTION] = self.friction_coefficient
        out[PARAM_TRANSITION_SPEED] = self.transition_speed_m_s
        return out

    @property
    def point_names(self) -> tuple[str, ...]:
        """Return the names of a foot's contact points, in the order of :meth:`foot_points_m`."""
        return tuple(p.name for p in self.points)

    def foot_points_m(self, anthropometry: Anthropometry, side: str) -> np.ndarray:
        """Contact points (n, 3) in the frame of the ``{side}_foot`` segment (m).

        The frame's origin is the ankle centre, x forward, y left, z up
        (:mod:`fes_sim.body.urdf`); every point lies on the sole.
        """
        if side not in SIDES:
            raise ValueError(f'side must be one of {list(SIDES)}, got {side!r}')
        h = anthropometry.height_m
        foot = FOOT_LENGTH * h
        medial_to_y = -1.0 if side == 'right' else 1.0
        out = np.empty((len(self.points), 3))
        for i, point in enumerate(self.points):
            out[i, 0] = -HEEL * h + point.forward_fraction * foot
            out[i, 1] = medial_to_y * point.lateral_fraction * foot
            out[i, 2] = -FOOT_HEIGHT * h
        return out


def foot_link(side: str) -> str:
    """Return the URDF link (and segment) whose frame holds a foot's contact points."""
    if side not in SIDES:
        raise ValueError(f'side must be one of {list(SIDES)}, got {side!r}')
    return f'{side}_foot'


def _points_from_mapping(data: Any) -> tuple[ContactPoint, ...]:
    if not isinstance(data, Mapping):
        raise ValueError(f'contact.points must be a mapping of point names to '
                         f'{{forward_fraction, lateral_fraction}}, got {data!r}')
    points = []
    for name, spec in data.items():
        where = f'contact.points.{name}'
        if not isinstance(spec, Mapping):
            raise ValueError(f'{where} must be a mapping with keys {list(_POINT_KEYS)}, '
                             f'got {spec!r}')
        refuse_unknown(where, spec, _POINT_KEYS)
        for key in _POINT_KEYS:
            if key not in spec:
                raise ValueError(f'{where}.{key} missing')
        points.append(ContactPoint(str(name), spec['forward_fraction'], spec['lateral_fraction']))
    return tuple(points)


# ---- compiled force law ------------------------------------------------------

@njit(cache=True, nogil=True)
def contact_force_components(px: float, py: float, pz: float, vx: float, vy: float,
                             vz: float, params: np.ndarray) -> tuple:
    """Contact force (fx, fy, fz) in N on one point at (px, py, pz) m moving at (vx, vy, vz) m/s.

    World coordinates, floor z = 0; the law of the module docstring. Scalar
    form of :func:`contact_force`, for compiled callers (no allocation).
    """
    d = -pz
    if d <= 0.0:
        return 0.0, 0.0, 0.0
    n = params[PARAM_EXPONENT]
    # d^1.5 as d sqrt(d): a square root costs a fraction of a general power.
    spring = d * math.sqrt(d) if n == 1.5 else d ** n
    fn = params[PARAM_STIFFNESS] * spring * (1.0 - 1.5 * params[PARAM_DAMPING] * vz)
    if fn < 0.0:
        fn = 0.0
    slip = math.sqrt(vx * vx + vy * vy)
    if slip == 0.0:
        return 0.0, 0.0, fn
    scale = params[PARAM_FRICTION] * fn * math.tanh(slip / params[PARAM_TRANSITION_SPEED]) / slip
    return -scale * vx, -scale * vy, fn


@njit(cache=True, nogil=True)
def contact_force(position: np.ndarray, velocity: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Contact force (3,) in N on one point: position (3,) m, velocity (3,) m/s, world frame."""
    fx, fy, fz = contact_force_components(position[0], position[1], position[2],
                                          velocity[0], velocity[1], velocity[2], params)
    out = np.empty(3)
    out[0] = fx
    out[1] = fy
    out[2] = fz
    return out


@njit(cache=True, nogil=True)
def _add_point_wrench(out: np.ndarray, rx: float, ry: float, rz: float, fx: float, fy: float,
                      fz: float) -> None:
    """Add a force (fx, fy, fz) acting at arm (rx, ry, rz) to the wrench ``out`` (6,)."""
    out[0] += fx
    out[1] += fy
    out[2] += fz
    out[3] += ry * fz - rz * fy
    out[4] += rz * fx - rx * fz
    out[5] += rx * fy - ry * fx


@njit(cache=True, nogil=True)
def foot_wrench_into(positions: np.ndarray, velocities: np.ndarray, params: np.ndarray,
                     reference: np.ndarray, out: np.ndarray) -> None:
    """Write a foot's total contact wrench into ``out`` (6,): force (N), moment (N m).

    positions, velocities: (n, 3) world coordinates (m, m/s) of the foot's
    contact points. The moment is about the world point ``reference`` (3,),
    sum of (p_i - reference) x f_i; force and moment in world axes.
    """
    out[:] = 0.0
    for i in range(positions.shape[0]):
        fx, fy, fz = contact_force_components(positions[i, 0], positions[i, 1],
                                              positions[i, 2], velocities[i, 0],
                                              velocities[i, 1], velocities[i, 2], params)
        _add_point_wrench(out, positions[i, 0] - reference[0], positions[i, 1] - reference[1],
                          positions[i, 2] - reference[2], fx, fy, fz)


@njit(cache=True, nogil=True)
def foot_wrench(positions: np.ndarray, velocities: np.ndarray, params: np.ndarray,
                reference: np.ndarray) -> np.ndarray:
    """Return :func:`foot_wrench_into`'s wrench (6,) as a new array."""
    out = np.empty(6)
    foot_wrench_into(positions, velocities, params, reference, out)
    return out


@njit(cache=True, nogil=True)
def foot_wrench_from_pose_into(rotation: np.ndarray, origin: np.ndarray,
                               linear_velocity: np.ndarray, angular_velocity: np.ndarray,
                               points_local: np.ndarray, params: np.ndarray,
                               out: np.ndarray) -> None:
    """Write the contact wrench (6,) of a foot from its frame's pose and velocity into ``out``.

    rotation (3, 3): the foot frame's axes in the world (world = rotation @
    local). origin (3,): its origin in the world (m). linear_velocity (3,):
    the origin's velocity (m/s), angular_velocity (3,): the frame's (rad/s),
    both in world axes. points_local (n, 3): the contact points in the foot
    frame (:meth:`ContactConfig.foot_points_m`). Force (N) and moment (N m)
    about the frame origin, in world axes (:func:`wrench_in_frame` turns
    them into the foot's axes).
    """
    out[:] = 0.0
    wx, wy, wz = angular_velocity[0], angular_velocity[1], angular_velocity[2]
    for i in range(points_local.shape[0]):
        lx, ly, lz = points_local[i, 0], points_local[i, 1], points_local[i, 2]
        rx = rotation[0, 0] * lx + rotation[0, 1] * ly + rotation[0, 2] * lz
        ry = rotation[1, 0] * lx + rotation[1, 1] * ly + rotation[1, 2] * lz
        rz = rotation[2, 0] * lx + rotation[2, 1] * ly + rotation[2, 2] * lz
        fx, fy, fz = contact_force_components(
            origin[0] + rx, origin[1] + ry, origin[2] + rz,
            linear_velocity[0] + wy * rz - wz * ry,
            linear_velocity[1] + wz * rx - wx * rz,
            linear_velocity[2] + wx * ry - wy * rx, params)
        _add_point_wrench(out, rx, ry, rz, fx, fy, fz)


@njit(cache=True, nogil=True)
def wrench_in_frame(wrench: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Return the wrench (6,) given in world axes in the axes of a frame (world = R @ local).

    Same point of reference; force and moment are each rotated by R^T.
    """
    out = np.empty(6)
    for row in range(3):
        out[row] = (rotation[0, row] * wrench[0] + rotation[1, row] * wrench[1]
                    + rotation[2, row] * wrench[2])
        out[3 + row] = (rotation[0, row] * wrench[3] + rotation[1, row] * wrench[4]
                        + rotation[2, row] * wrench[5])
    return out


# ---- statics and the sub-step rule ---------------------------------------------

def _positive(name: str, value: Any) -> float:
    value = _number(name, value)
    if value <= 0.0:
        raise ValueError(f'{name} must be > 0, got {value!r}')
    return value


def static_penetration_m(config: ContactConfig, load_n: float) -> float:
    """Penetration (m) of each point of a foot that carries ``load_n`` (N) shared evenly.

    d = (load / (n_points k))^(1 / exponent), damping and friction idle at rest.
    """
    cfg = config.validated()
    load = _positive('load_n', load_n)
    share = load / len(cfg.points)
    return (share / cfg.stiffness_n_per_m_exponent) ** (1.0 / cfg.exponent)


def rigid_foot_loads(config: ContactConfig, points_m: np.ndarray, load_n: float,
                     centre_of_pressure_m: Sequence[float] = (0.0, 0.0),
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Return the normal forces (n,) N and penetrations (n,) m of a rigid foot at rest.

    points_m (n, 3): the points in a frame with z vertical (e.g. the foot
    frame of a level foot, :meth:`ContactConfig.foot_points_m`); the vertical
    load ``load_n`` (N) acts at ``centre_of_pressure_m`` (x, y) in that frame
    (the origin: under the ankle centre). The foot sinks and tilts by small
    angles until the point forces k d_i^n balance the load and its moments
    (Newton's method on sink and the two tilts). ValueError if the centre of
    pressure lies outside the points' support.
    """
    cfg = config.validated()
    load = _positive('load_n', load_n)
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise ValueError(f'points_m must be (n >= 3, 3), got shape {pts.shape}')
    cx, cy = (_number('centre_of_pressure_m', c) for c in centre_of_pressure_m)
    k, n = cfg.stiffness_n_per_m_exponent, cfg.exponent
    # Penetration of point i: d_i = s + a x_i + b y_i, s the sink at the pressure centre.
    arms = np.column_stack([np.ones(len(pts)), pts[:, 0] - cx, pts[:, 1] - cy])
    target = np.array([load, 0.0, 0.0])
    unknowns = np.array([(load / (len(pts) * k)) ** (1.0 / n), 0.0, 0.0])

    def residual(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        depth = np.maximum(arms @ u, 0.0)
        return arms.T @ (k * depth ** n) - target, depth

    res, depth = residual(unknowns)
    for _ in range(100):
        if np.max(np.abs(res)) <= 1e-12 * load:
            break
        slope = n * k * depth ** (n - 1.0)
        jac = arms.T @ (slope[:, None] * arms)
        if np.linalg.matrix_rank(jac) < 3:
            raise ValueError(f'centre_of_pressure_m {(cx, cy)} lies outside the support of '
                             f'the contact points (fewer than 3 points carry load)')
        step = np.linalg.solve(jac, -res)
        # Halve the step until the residual falls (the force law is stiff near lift-off).
        for _ in range(40):
            trial, trial_depth = residual(unknowns + step)
            if np.max(np.abs(trial)) < np.max(np.abs(res)):
                break
            step *= 0.5
        unknowns = unknowns + step
        res, depth = trial, trial_depth
    else:
        raise ValueError(f'centre_of_pressure_m {(cx, cy)}: the foot finds no rest on its '
                         f'points (outside their support?)')
    return k * depth ** n, depth


def contact_time_scales(config: ContactConfig, mass_kg: float,
                        effective_mass_kg: Optional[float] = None,
                        load_factor: float = PEAK_LOAD_FACTOR,
                        gravity_m_s2: float = GRAVITY_M_S2) -> tuple[float, float, float]:
    """Return the contact's time scales (s): (normal period, friction decay, normal decay).

    Both feet share the weight mass_kg g (kg, m/s^2) evenly over their
    points; each point carries load_factor times its share F. Each point
    moves an effective mass m (kg; default mass_kg over all points).
    Linearised about the penetration d of F (:func:`static_penetration_m`):
    normal stiffness k_lin = n F / d, period 2 pi sqrt(m / k_lin); friction
    slope mu F / v_0, decay time m v_0 / (mu F); normal damping 3/2 c F,
    decay time m / (3/2 c F) (inf without damping).
    """
    cfg = config.validated()
    mass = _positive('mass_kg', mass_kg)
    factor = _positive('load_factor', load_factor)
    gravity = _positive('gravity_m_s2', gravity_m_s2)
    n_points = 2 * len(cfg.points)
    m_eff = (mass / n_points if effective_mass_kg is None
             else _positive('effective_mass_kg', effective_mass_kg))
    load = factor * mass * gravity / n_points
    depth = (load / cfg.stiffness_n_per_m_exponent) ** (1.0 / cfg.exponent)
    k_lin = cfg.exponent * load / depth
    period = 2.0 * math.pi * math.sqrt(m_eff / k_lin)
    friction_decay = (m_eff * cfg.transition_speed_m_s / (cfg.friction_coefficient * load)
                      if cfg.friction_coefficient > 0.0 else math.inf)
    normal_decay = (m_eff / (1.5 * cfg.damping_s_per_m * load) if cfg.damping_s_per_m > 0.0
                    else math.inf)
    return period, friction_decay, normal_decay


def foot_rotation_effective_mass_kg(config: ContactConfig, anthropometry: Anthropometry,
                                    axis: str) -> float:
    """Return the effective mass (kg) at each contact point of a foot turning alone.

    The foot turns about its ankle centre, ``axis`` 'dorsiflexion' (about y)
    or 'inversion' (about x), with the shank still: sole friction resists
    the turn through the depth of the sole below the ankle, FOOT_HEIGHT H,
    so each of the foot's points moves tangentially as a mass I / (FOOT_HEIGHT
    H)^2 / n_points, I the foot's moment of inertia about that axis through
    the ankle (kg m^2). The effective_mass_kg of :func:`contact_substeps` for
    a free ankle: the smaller of its free axes'.
    """
    axes = {'dorsiflexion': 1, 'inversion': 0}
    if axis not in axes:
        raise ValueError(f'axis must be one of {list(axes)}, got {axis!r}')
    cfg = config.validated()
    foot = anthropometry.segment('right_foot')
    k = axes[axis]
    arm_sq = sum(c * c for i, c in enumerate(foot.com_m) if i != k)
    inertia = foot.mass_kg * (foot.gyration_m[k] ** 2 + arm_sq)
    depth = FOOT_HEIGHT * anthropometry.height_m
    return inertia / (depth * depth) / len(cfg.points)


def contact_substeps(dt: float, config: ContactConfig, mass_kg: float,
                     effective_mass_kg: Optional[float] = None,
                     load_factor: float = PEAK_LOAD_FACTOR,
                     gravity_m_s2: float = GRAVITY_M_S2) -> int:
    """Return the RK4 sub-steps per body step dt (s) that the contact needs (>= 1).

    The smallest n with h = dt / n within both limits, at the time scales of
    :func:`contact_time_scales` (same arguments):
    h <= period / STEPS_PER_PERIOD (the normal oscillation, resolved) and
    h <= DECAY_STEP_LIMIT x each decay time (the friction's creep and the
    normal damping: RK4 damps them without oscillation). The default
    effective mass, the body mass per contact point, is right for a body
    that moves as one; a lighter part that moves its points alone (a foot on
    a free ankle) is faster: pass the smallest operational-space mass of a
    contact point, (J M^-1 J^T)^-1 over its tangential and normal directions,
    or for a free ankle :func:`foot_rotation_effective_mass_kg`.
    """
    step = _positive('dt', dt)
    period, friction_decay, normal_decay = contact_time_scales(
        config, mass_kg, effective_mass_kg, load_factor, gravity_m_s2)
    h_max = min(period / STEPS_PER_PERIOD, DECAY_STEP_LIMIT * friction_decay,
                DECAY_STEP_LIMIT * normal_decay)
    # A relative tolerance keeps dt an exact multiple of h_max at n, not n + 1.
    return max(1, math.ceil(step / h_max * (1.0 - 1e-12)))
