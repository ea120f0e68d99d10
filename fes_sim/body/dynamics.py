"""Forward dynamics of the Human 36 body under gravity, muscle torques and passive moments.

A :class:`Body` is built from a :class:`BodyConfig`: the posture (standing, or
seated with the hips flexed 90 deg so the thighs are horizontal), the free
joints, and whether the pelvis is a 6-DOF free flyer (default: fixed, a
supported subject). Every joint that is not free is held: it is locked at the
posture angle with ``pinocchio.buildReducedModel``, so it cannot move; its
angle stays available (:meth:`Body.joint_positions`) for the muscle geometry,
which reports the muscle torque on it.

State: ``q`` (nq,) and ``v`` (nv,) of the reduced model. Without free flyer
q and v are the free joint angles (rad) and rates (rad/s) in the order of
``Body.free_joint_names``. With free flyer q starts with the pelvis position
(m) and orientation quaternion (x, y, z, w), v with its local spatial velocity
(m/s, rad/s), then the free joints. ``tau_muscle`` is (n_free,), N m, on the
free joints only (the base is never actuated). The equation of motion is
M(q) dv/dt + C(q, v) v + G(q) = tau_muscle + tau_passive(q, v)
(:mod:`fes_sim.body.passive`).

Integrators, per exchange step dt split in ``substeps`` equal steps h:
- RK4 (default): classical fourth order on (q, v); for the free-flyer base the
  stages compose in the local tangent space (the SE(3) exponential, as
  ``pinocchio.integrate``).
- semi-implicit (symplectic) Euler: v += h a(q, v); q += h v. First order,
  its energy error stays bounded instead of drifting.
Measured accuracy (seated right-knee pendulum released from horizontal, about
1.64 rad amplitude, no passive moment, dt = 1 ms, 1 substep, against RK4 at
0.1 ms; test/unit/test_body_dynamics.py checks the bounds):
- RK4: knee angle error 7e-11 rad after 10 s, relative energy drift 5e-12
  over 10 s (halving dt divides both by about 16-20);
- semi-implicit Euler: knee angle error 1.3e-3 rad after 10 s (a phase lag),
  relative energy error 2.3e-3, bounded (first order: n substeps divide both
  by n).
Relative energy error is |E(t) - E(0)| / (E(0) - E_rest), E_rest the potential
energy at the hanging equilibrium. ENERGY_DRIFT_BOUND_10S holds these bounds.

Compiled steps, chosen once when the Body is built (``Body.compiled_dynamics``,
the :class:`fes_sim.body.compiled_step.CompiledDynamics` that :meth:`Body.step`
runs and the engine's compiled loops take):

- :data:`HINGE_STEP` (:func:`hinge_step`), when the base is fixed and no free
  joint is an ancestor of another (e.g. one knee, or both knees): each free
  joint moves a rigid subtree about a fixed axis. Its equation is then
  exactly I dv/dt = tau - G0 cos q - G1 sin q + tau_passive, with I (kg m^2)
  the constant mass-matrix diagonal and G0, G1 (N m) the generalized gravity
  at q = 0 and q = pi/2, all read from the Pinocchio model at build time (the
  mass matrix is diagonal and constant there, so there are no Coriolis terms).
- :data:`fes_sim.body.tree.TREE_STEP` otherwise: the articulated-body
  algorithm over the reduced model, fixed or floating base, compiled.

With ``BodyConfig.compiled`` false, ``Body.compiled_dynamics`` is None and
:meth:`Body.step` is :meth:`Body.reference_step`: the same equations
integrated with ``pinocchio.aba`` called from Python, the reference the tests
compare both compiled steps with (and the slow path the benchmarks compare
them to).
"""

from dataclasses import dataclass, field, fields, replace
import enum
from functools import lru_cache
import math
from typing import Any, Mapping, Optional

from numba import njit
import numpy as np

from fes_sim.body.anthropometry import Anthropometry, DEFAULT_HEIGHT_M, DEFAULT_MASS_KG
from fes_sim.body.compiled_step import BodyStep, CompiledDynamics
from fes_sim.body.contact import (contact_force, contact_substeps, ContactConfig, foot_link,
                                  foot_rotation_effective_mass_kg)
from fes_sim.body.passive import (andersen_knee_ligament_moment, FRAME_STOP_DAMPING_N_S_PER_M,
                                  frame_stop_force, FRAME_STOP_STIFFNESS_N_PER_M,
                                  PassiveConfig, riener_edrich_knee_moment, seat_moment)
from fes_sim.body.tree import (body_point, N_PASSIVE, PASSIVE_DAMPING, PASSIVE_LIGAMENT,
                               PASSIVE_RE_ANKLE, PASSIVE_RE_ANKLE_Q, PASSIVE_RE_C,
                               PASSIVE_RE_HIP, PASSIVE_RE_HIP_Q, PASSIVE_RIENER, PASSIVE_SEAT,
                               PASSIVE_SEAT_Q, tree_foot_wrenches, tree_parameters,
                               TREE_STEP)
from fes_sim.body.urdf import human36_urdf, JOINT_NAMES

# Gravity (m/s^2): Pinocchio's default 9.81 (standard gravity is 9.80665).
GRAVITY_M_S2 = 9.81
# Exchange step of the co-simulation (s) [project design: 1 kHz lockstep].
DEFAULT_DT_S = 1e-3

# Bounds of the relative energy error over 10 s of the seated knee pendulum at
# dt = 1 ms, 1 substep (module docstring): measured 5e-12 (RK4) and 2.3e-3
# (semi-implicit Euler), rounded up.
ENERGY_DRIFT_BOUND_10S = {'rk4': 1e-10, 'semi_implicit_euler': 5e-3}


class Posture(enum.Enum):
    """Reference posture: held joints keep it, free joints start from it."""

    STANDING = 'standing'   # all joint angles 0: upright, legs straight
    SEATED = 'seated'       # hips flexed pi/2 (thighs horizontal), knees at a given angle


class Integrator(enum.Enum):
    """Time integrator of the body step."""

    RK4 = 'rk4'
    SEMI_IMPLICIT_EULER = 'semi_implicit_euler'


@dataclass(frozen=True)
class BodyConfig:
    """Configuration of a :class:`Body`. Units in the field names.

    joint_angles_rad overrides posture angles by joint name (rad).
    free_joints: joints that move; every other joint is held at its posture
    angle. seated_knee_flexion_rad: both knees in the seated posture, before
    overrides. hinge_fast_path: allow the compiled independent-hinge step.
    compiled: step with compiled dynamics (the hinge step where it applies,
    the tree step otherwise); false: ``pinocchio.aba`` from Python, the
    reference (module docstring). free_flyer: the pelvis is a 6-DOF free
    flyer. pelvis_vertical: the pelvis slides along the world's vertical,
    held horizontal and in rotation (a standing frame or parallel bars that
    stop the body falling over and carry none of its weight); at most one
    of the two. contact: the foot-floor contact (:mod:`fes_sim.body.contact`;
    None: no floor), which needs a moving base; a free flyer on a floor
    starts pitched so that the right foot is flat. drop_height_m: with a
    floor, the initial height of the lowest contact point above it (m; 0:
    touching). frame_stop_m: with pelvis_vertical, how far (m) below its
    upright height the standing frame's stop catches the pelvis
    (:func:`fes_sim.body.passive.frame_stop_force`; None: no stop); the
    upright height is the pelvis height with every joint at 0, the soles
    touching the floor (without a floor: the standing hip height).
    """

    posture: Posture = Posture.STANDING
    seated_knee_flexion_rad: float = 0.5 * math.pi
    joint_angles_rad: Mapping[str, float] = field(default_factory=dict)
    free_joints: tuple[str, ...] = ('right_knee',)
    free_flyer: bool = False
    height_m: float = DEFAULT_HEIGHT_M
    mass_kg: float = DEFAULT_MASS_KG
    gravity_m_s2: float = GRAVITY_M_S2
    dt_s: float = DEFAULT_DT_S
    integrator: Integrator = Integrator.RK4
    substeps: int = 1
    passive: PassiveConfig = field(default_factory=PassiveConfig)
    hinge_fast_path: bool = True
    compiled: bool = True
    pelvis_vertical: bool = False
    contact: Optional[ContactConfig] = None
    drop_height_m: float = 0.0
    frame_stop_m: Optional[float] = None

    def validated(self) -> 'BodyConfig':
        """Return a normalised copy (enums, tuples), or raise ValueError naming the field."""
        posture = _enum(Posture, self.posture, 'posture')
        integrator = _enum(Integrator, self.integrator, 'integrator')
        _finite('seated_knee_flexion_rad', self.seated_knee_flexion_rad)
        for name in ('height_m', 'mass_kg', 'dt_s'):
            if _finite(name, getattr(self, name)) <= 0.0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)!r}')
        if _finite('gravity_m_s2', self.gravity_m_s2) < 0.0:
            raise ValueError(f'gravity_m_s2 must be >= 0, got {self.gravity_m_s2!r}')
        if (isinstance(self.substeps, bool) or not isinstance(self.substeps, (int, np.integer))
                or self.substeps < 1):
            raise ValueError(f'substeps must be an integer >= 1, got {self.substeps!r}')
        if not isinstance(self.joint_angles_rad, Mapping):
            raise ValueError(f'joint_angles_rad must be a mapping, got {self.joint_angles_rad!r}')
        angles = {}
        for name, value in self.joint_angles_rad.items():
            _known_joint(name, 'joint_angles_rad')
            angles[name] = _finite(f'joint_angles_rad.{name}', value)
        if isinstance(self.free_joints, str):
            raise ValueError(f'free_joints must be a list of joint names, '
                             f'got {self.free_joints!r}')
        free = tuple(self.free_joints)
        for name in free:
            _known_joint(name, 'free_joints')
        if len(set(free)) != len(free):
            raise ValueError(f'free_joints lists a joint twice: {list(free)}')
        for name in ('free_flyer', 'hinge_fast_path', 'compiled', 'pelvis_vertical'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'{name} must be true or false, got {getattr(self, name)!r}')
        if self.free_flyer and self.pelvis_vertical:
            raise ValueError('free_flyer and pelvis_vertical: choose one base')
        contact = self.contact
        if contact is not None:
            if not isinstance(contact, ContactConfig):
                raise ValueError(f'contact must be a ContactConfig, got {contact!r}')
            contact = contact.validated()
            if not (self.free_flyer or self.pelvis_vertical):
                raise ValueError('contact: feet on the floor need a moving base '
                                 '(free_flyer or pelvis_vertical true)')
        if _finite('drop_height_m', self.drop_height_m) < 0.0:
            raise ValueError(f'drop_height_m must be >= 0, got {self.drop_height_m!r}')
        stop = self.frame_stop_m
        if stop is not None:
            if not self.pelvis_vertical:
                raise ValueError("frame_stop_m: a standing frame's stop needs pelvis_vertical "
                                 'true')
            if _finite('frame_stop_m', stop) <= 0.0:
                raise ValueError(f'frame_stop_m must be > 0, got {stop!r}')
            stop = float(stop)
        if not isinstance(self.passive, PassiveConfig):
            raise ValueError(f'passive must be a PassiveConfig, got {self.passive!r}')
        if self.passive.seat and posture != Posture.SEATED:
            raise ValueError(f'passive.seat: a seat needs posture seated, got '
                             f'{posture.value!r}')
        return replace(self, posture=posture, integrator=integrator, joint_angles_rad=angles,
                       free_joints=free, substeps=int(self.substeps),
                       passive=self.passive.validated(), contact=contact,
                       drop_height_m=float(self.drop_height_m), frame_stop_m=stop)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> 'BodyConfig':
        """Build a BodyConfig from a configuration mapping (YAML); ValueError names bad keys."""
        if not isinstance(data, Mapping):
            raise ValueError(f'body configuration must be a mapping, got {data!r}')
        known = {f.name for f in fields(cls)}
        values = {}
        for key, value in data.items():
            if key not in known:
                raise ValueError(f'body configuration key {key!r} unknown; known: {sorted(known)}')
            values[key] = value
        if 'passive' in values:
            values['passive'] = PassiveConfig.from_mapping(values['passive'])
        if 'contact' in values:
            # true: the floor with the default constants; a mapping: ContactConfig keys.
            spec = values['contact']
            if spec is True:
                values['contact'] = ContactConfig()
            elif spec is None or spec is False:
                values['contact'] = None
            elif isinstance(spec, Mapping):
                values['contact'] = ContactConfig.from_mapping(spec)
            else:
                raise ValueError(f'contact must be true, false or a mapping of contact '
                                 f'constants, got {spec!r}')
        if 'free_joints' in values and isinstance(values['free_joints'], (list, tuple)):
            values['free_joints'] = tuple(values['free_joints'])
        return cls(**values).validated()


def _enum(kind: type, value: Any, name: str) -> Any:
    if isinstance(value, kind):
        return value
    try:
        return kind(str(value).lower())
    except ValueError:
        raise ValueError(f'{name} {value!r} unknown; use one of '
                         f'{[m.value for m in kind]}') from None


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f'{name} must be a number, got {value!r}')
    if not math.isfinite(float(value)):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return float(value)


def _known_joint(name: str, where: str) -> None:
    if name not in JOINT_NAMES:
        raise ValueError(f'{where}: joint {name!r} unknown; known: {list(JOINT_NAMES)}')


def posture_angles(config: BodyConfig) -> dict[str, float]:
    """All 36 joint angles (rad) of the configured posture, by joint name."""
    angles = dict.fromkeys(JOINT_NAMES, 0.0)
    if config.posture == Posture.SEATED:
        for side in ('right', 'left'):
            angles[f'{side}_hip_flexion'] = 0.5 * math.pi
            angles[f'{side}_knee'] = float(config.seated_knee_flexion_rad)
    angles.update(config.joint_angles_rad)
    return angles


@dataclass(frozen=True)
class PendulumParameters:
    """A rigid body swinging about a fixed horizontal axis under gravity.

    inertia_kg_m2: about the axis. gravity_moment_n_m: m g d, the largest
    gravity moment (d = axis-to-COM distance). equilibrium_rad: the joint
    angle where the COM hangs straight below the axis.
    """

    inertia_kg_m2: float
    gravity_moment_n_m: float
    equilibrium_rad: float

    def small_amplitude_period_s(self) -> float:
        """T0 = 2 pi sqrt(I / (m g d)) (s)."""
        return 2.0 * math.pi * math.sqrt(self.inertia_kg_m2 / self.gravity_moment_n_m)

    def period_s(self, amplitude_rad: float) -> float:
        """Exact period at amplitude theta0 < pi (s): T0 (2/pi) K(sin^2(theta0/2))."""
        from scipy.special import ellipk
        if not 0.0 <= amplitude_rad < math.pi:
            raise ValueError(f'amplitude_rad must be in [0, pi), got {amplitude_rad!r}')
        m = math.sin(0.5 * amplitude_rad) ** 2
        return self.small_amplitude_period_s() * 2.0 / math.pi * float(ellipk(m))


def knee_pendulum(anthropometry: Anthropometry, side: str = 'right',
                  hip_flexion_rad: float = 0.5 * math.pi,
                  gravity_m_s2: float = GRAVITY_M_S2) -> PendulumParameters:
    """Shank + foot (ankle at 0) swinging about the knee, from the segment table alone.

    Independent of the URDF and Pinocchio (parallel-axis theorem on the
    anthropometry), so tests can check the dynamics against it. The thigh is
    pitched forward by hip_flexion_rad (pi/2 = seated, thigh horizontal).
    """
    if side not in ('right', 'left'):
        raise ValueError(f'side must be "right" or "left", got {side!r}')
    shank = anthropometry.segment(f'{side}_shank')
    foot = anthropometry.segment(f'{side}_foot')
    ankle = foot.joint_origin_m
    parts = ((shank.mass_kg, shank.com_m, shank.inertia_kg_m2[1]),
             (foot.mass_kg, tuple(a + c for a, c in zip(ankle, foot.com_m)),
              foot.inertia_kg_m2[1]))
    mass = sum(p[0] for p in parts)
    cx = sum(p[0] * p[1][0] for p in parts) / mass
    cz = sum(p[0] * p[1][2] for p in parts) / mass
    inertia = sum(iyy + m * (c[0] ** 2 + c[2] ** 2) for m, c, iyy in parts)
    return PendulumParameters(
        inertia_kg_m2=inertia,
        gravity_moment_n_m=mass * gravity_m_s2 * math.hypot(cx, cz),
        equilibrium_rad=hip_flexion_rad + math.atan2(cx, -cz))


# ---- compiled independent-hinge step -----------------------------------------
# Columns of the per-joint parameter matrix of hinge_step (Body.hinge_parameters).
# _P_LIGAMENT: the factor on the knee ligament moment (0 = none: not a knee, or switched off).
# _P_SEAT: 1 where a seat supports the joint (a hip flexion), at the angle _P_SEAT_Q (rad).
(_P_INERTIA, _P_G_COS, _P_G_SIN, _P_DAMPING, _P_LIGAMENT, _P_RIENER, _P_RE_HIP, _P_RE_ANKLE,
 _P_RE_C, _P_SEAT, _P_SEAT_Q) = range(11)
_N_P = 11
_STEP_ERRORS = ('', 'q', 'v', 'tau_muscle', 'result')


def step_error_name(err: int) -> str:
    """Return the name of what a :func:`hinge_step` error code found not finite.

    One of q, v, tau_muscle or result.
    """
    return _STEP_ERRORS[err]


@njit(cache=True, nogil=True)
def joint_state_into_compiled(q, v, tau_free, tau_held, base_q, base_v, free, held, posture,
                              dst):
    """Body.joint_state_into compiled."""
    for j in range(len(held)):
        dst[0, held[j]] = posture[held[j]]
        dst[1, held[j]] = 0.0
        dst[2, held[j]] = tau_held[j]
    for j in range(len(free)):
        dst[0, free[j]] = q[base_q + j]
        dst[1, free[j]] = v[base_v + j]
        dst[2, free[j]] = tau_free[j]


@njit(cache=True, nogil=True)
def _hinge_acceleration(q: float, v: float, tau: float, p: np.ndarray) -> float:
    t = tau - p[_P_G_COS] * math.cos(q) - p[_P_G_SIN] * math.sin(q) - p[_P_DAMPING] * v
    if p[_P_LIGAMENT] != 0.0:
        t += p[_P_LIGAMENT] * andersen_knee_ligament_moment(q)
    if p[_P_RIENER] != 0.0:
        t += riener_edrich_knee_moment(p[_P_RE_HIP], q, p[_P_RE_ANKLE], p[_P_RE_C])
    if p[_P_SEAT] != 0.0:
        t += seat_moment(q, v, p[_P_SEAT_Q])
    return t / p[_P_INERTIA]


@njit(cache=True, nogil=True)
def hinge_step(q: np.ndarray, v: np.ndarray, tau: np.ndarray, params: np.ndarray, dt: float,
               substeps: int, rk4: bool) -> tuple:
    """Advance independent hinges by dt (s); return (q_new, v_new, error code).

    Compiled kernel of :meth:`Body.step` on the fast path, callable from other
    numba code: params is ``Body.hinge_parameters`` (n, 11); q, v, tau (n,) in
    rad, rad/s, N m; rk4 False selects semi-implicit Euler. Error codes: 0 ok,
    1 q, 2 v, 3 tau not finite, 4 result not finite.
    """
    n = q.shape[0]
    q_out = np.empty(n)
    v_out = np.empty(n)
    h = dt / substeps
    for j in range(n):
        qj = q[j]
        vj = v[j]
        tj = tau[j]
        if not math.isfinite(qj):
            return q_out, v_out, 1
        if not math.isfinite(vj):
            return q_out, v_out, 2
        if not math.isfinite(tj):
            return q_out, v_out, 3
        p = params[j]
        for _ in range(substeps):
            if rk4:
                a1 = _hinge_acceleration(qj, vj, tj, p)
                v2 = vj + 0.5 * h * a1
                a2 = _hinge_acceleration(qj + 0.5 * h * vj, v2, tj, p)
                v3 = vj + 0.5 * h * a2
                a3 = _hinge_acceleration(qj + 0.5 * h * v2, v3, tj, p)
                v4 = vj + h * a3
                a4 = _hinge_acceleration(qj + h * v3, v4, tj, p)
                qj += h / 6.0 * (vj + 2.0 * v2 + 2.0 * v3 + v4)
                vj += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            else:
                vj += h * _hinge_acceleration(qj, vj, tj, p)
                qj += h * vj
        if not (math.isfinite(qj) and math.isfinite(vj)):
            return q_out, v_out, 4
        q_out[j] = qj
        v_out[j] = vj
    return q_out, v_out, 0


# The hinge step as compiled loops take it (fes_sim.body.compiled_step).
HINGE_STEP = BodyStep('hinge', hinge_step)


@lru_cache(maxsize=16)
def _full_model(anthropometry: Anthropometry, base: str) -> Any:
    """Return the Pinocchio model of the whole body (every joint), parsed once per subject.

    base: 'fixed', 'free_flyer' or 'vertical' (the pelvis on a vertical
    prismatic joint). Shared: callers take a ``copy()``.
    """
    import pinocchio as pin
    xml = human36_urdf(anthropometry)
    if base == 'free_flyer':
        return pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
    if base == 'vertical':
        return pin.buildModelFromXML(xml, pin.JointModelPZ())
    return pin.buildModelFromXML(xml)


class Body:
    """The Human 36 body with its held and free joints; see the module docstring.

    Attributes: ``config`` (validated), ``anthropometry``, ``model`` (reduced
    Pinocchio model, only free joints), ``full_model`` (all 36 joints, plus
    the free flyer if configured), ``free_joint_names`` (order of the free
    joints in q, v and tau_muscle: the reduced model's order, which may differ
    from ``config.free_joints``), ``held_joint_names``,
    ``held_positions_rad`` (n_held,), ``free_joint_index`` and
    ``held_joint_index`` (their positions in JOINT_NAMES, int arrays),
    ``nq``, ``nv``, ``n_free``, ``uses_hinge_fast_path``, ``hinge_parameters``
    (the packed (n_free, 11) matrix of :func:`hinge_step`, or None),
    ``compiled_dynamics`` (the compiled step that :meth:`step` runs and
    compiled loops take, :class:`fes_sim.body.compiled_step.CompiledDynamics`:
    the hinge step or the tree step; None when ``config.compiled`` is false:
    :meth:`step` is :meth:`reference_step`, ``pinocchio.aba`` from Python).
    An ``anthropometry`` argument replaces the subject of config.height_m and
    config.mass_kg.
    """

    def __init__(self, config: Optional[BodyConfig] = None,
                 anthropometry: Optional[Anthropometry] = None) -> None:
        import pinocchio as pin
        cfg = (config if config is not None else BodyConfig()).validated()
        anthro = (anthropometry if anthropometry is not None else
                  Anthropometry.from_subject(cfg.height_m, cfg.mass_kg))
        self.config = cfg
        self.anthropometry = anthro
        self._dt = cfg.dt_s
        self._substeps = cfg.substeps
        self._rk4 = cfg.integrator == Integrator.RK4
        base = ('free_flyer' if cfg.free_flyer else 'vertical' if cfg.pelvis_vertical
                else 'fixed')
        full = _full_model(anthro, base).copy()
        full.gravity.linear = np.array([0.0, 0.0, -cfg.gravity_m_s2])
        self.full_model = full
        self._base_nq, self._base_nv = {'free_flyer': (7, 6), 'vertical': (1, 1),
                                        'fixed': (0, 0)}[base]
        # Index of the pelvis height in q (the world's z), or -1 with a fixed base.
        self.base_height_index = {'free_flyer': 2, 'vertical': 0, 'fixed': -1}[base]

        angles = posture_angles(cfg)
        self._posture_rad = np.array([angles[n] for n in JOINT_NAMES])
        q_full = pin.neutral(full)
        for name in JOINT_NAMES:
            q_full[full.joints[full.getJointId(name)].idx_q] = angles[name]
        if cfg.free_flyer and cfg.contact is not None:
            q_full[3:7] = self._level_foot_orientation(full, q_full)
        if self.base_height_index >= 0:
            # Pelvis origin at standing hip height above z = 0; with a floor, at the height
            # where the lowest contact point is drop_height_m above it.
            q_full[self.base_height_index] = (
                anthro.leg_length_m if cfg.contact is None
                else cfg.drop_height_m - self._lowest_contact_point(full, q_full, anthro))
        # The pelvis height of the upright posture (every joint at 0) on the floor (m), and
        # the height of the frame's stop (-inf: none).
        self.upright_height_m = math.nan
        if self.base_height_index >= 0:
            upright = pin.neutral(full)
            self.upright_height_m = (anthro.leg_length_m if cfg.contact is None
                                     else -self._lowest_contact_point(full, upright, anthro))
        self.frame_stop_height_m = (-math.inf if cfg.frame_stop_m is None
                                    else self.upright_height_m - cfg.frame_stop_m)
        free = set(cfg.free_joints)
        lock_ids = [full.getJointId(n) for n in JOINT_NAMES if n not in free]
        model = pin.buildReducedModel(full, lock_ids, q_full) if lock_ids else full.copy()
        model.gravity.linear = np.array([0.0, 0.0, -cfg.gravity_m_s2])
        self.model = model
        self._data = model.createData()
        first = 2 if self._base_nq else 1
        self.free_joint_names: tuple[str, ...] = tuple(model.names[first:])
        self.held_joint_names: tuple[str, ...] = tuple(n for n in JOINT_NAMES if n not in free)
        self.held_positions_rad = np.array([angles[n] for n in self.held_joint_names])
        self.nq = model.nq
        self.nv = model.nv
        self.n_free = len(self.free_joint_names)
        # Positions of the free and held joints in JOINT_NAMES (for 36-vectors).
        self.free_joint_index = np.array([JOINT_NAMES.index(n) for n in self.free_joint_names],
                                         dtype=np.int64)
        self.held_joint_index = np.array([JOINT_NAMES.index(n) for n in self.held_joint_names],
                                         dtype=np.int64)
        self._q0 = pin.neutral(model)
        self._q0[:self._base_nq] = q_full[:self._base_nq]
        for k, name in enumerate(self.free_joint_names):
            self._q0[self._base_nq + k] = angles[name]
        self._knees = self._knee_terms(angles)
        # Per free hip flexion on a seat: (its index among the free joints, seated angle).
        self._seats = ([(k, angles[n]) for k, n in enumerate(self.free_joint_names)
                        if n.endswith('_hip_flexion')] if cfg.passive.seat else [])
        self._tau_buffer = np.zeros(self.nv)

        self.uses_hinge_fast_path = (cfg.compiled and cfg.hinge_fast_path
                                     and self._independent_hinges())
        self._hinge_params = self._build_hinge_params() if self.uses_hinge_fast_path else None
        self.hinge_parameters = self._hinge_params
        self._tree_params: Optional[tuple] = None
        self._contact_terms = self._contact_points() if cfg.contact is not None else None
        self.substeps = self._substeps = self._contact_substeps()
        self.compiled_dynamics: Optional[CompiledDynamics] = None
        if self.uses_hinge_fast_path:
            self.compiled_dynamics = CompiledDynamics(HINGE_STEP, self._hinge_params, cfg.dt_s,
                                                      self._substeps, self._rk4)
        elif cfg.compiled:
            self.compiled_dynamics = CompiledDynamics(TREE_STEP, self.tree_parameters(),
                                                      cfg.dt_s, self._substeps, self._rk4)
        # Chosen once: step is the compiled step or the reference, never a branch per call.
        self.step = (self._step_compiled if self.compiled_dynamics is not None  # type: ignore
                     else self.reference_step)

    # ---- construction helpers ----
    @staticmethod
    def _level_foot_orientation(full: Any, q_full: np.ndarray) -> np.ndarray:
        """Return the base quaternion (x, y, z, w) that levels the right foot's sole.

        A free flyer on a floor starts pitched (about the world's y) so that
        the right foot is flat: a posture with the ankles dorsiflexed leans
        the whole body forward over its feet.
        """
        import pinocchio as pin
        data = full.createData()
        q = q_full.copy()
        q[3:7] = (0.0, 0.0, 0.0, 1.0)
        pin.framesForwardKinematics(full, data, q)
        rotation = data.oMf[full.getFrameId(foot_link('right'))].rotation
        pitch = math.atan2(rotation[0, 2], rotation[2, 2])
        return np.array([0.0, math.sin(-0.5 * pitch), 0.0, math.cos(-0.5 * pitch)])

    def _lowest_contact_point(self, full: Any, q_full: np.ndarray,
                              anthro: Anthropometry) -> float:
        """Return the lowest contact point's height (m) at q_full, base height 0."""
        import pinocchio as pin
        data = full.createData()
        q = q_full.copy()
        q[self.base_height_index] = 0.0
        pin.framesForwardKinematics(full, data, q)
        lowest = math.inf
        for side in ('right', 'left'):
            placement = data.oMf[full.getFrameId(foot_link(side))]
            for point in self.config.contact.foot_points_m(anthro, side):
                lowest = min(lowest, float(placement.act(point)[2]))
        return lowest

    def _contact_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                       np.ndarray, np.ndarray]:
        """Return the floor contact's arrays: per point body, point (m), foot; per foot frame.

        (bodies (m,), points in the bodies' frames (m, 3) m, foot of each point
        (m,) 0 right 1 left, each foot frame's body (2,), origin (2, 3) m and
        axes (2, 3, 3) in that body's frame.)
        """
        contact = self.config.contact
        bodies, points, feet, foot_bodies, origins, rotations = [], [], [], [], [], []
        for f, side in enumerate(('right', 'left')):
            link = foot_link(side)
            b, origin = body_point(self.model, link)
            foot_bodies.append(b)
            origins.append(origin)
            rotations.append(np.array(self.model.frames[self.model.getFrameId(link)]
                                      .placement.rotation))
            for point in contact.foot_points_m(self.anthropometry, side):
                b, local = body_point(self.model, link, point)
                bodies.append(b)
                points.append(local)
                feet.append(f)
        return (np.array(bodies, dtype=np.int64), np.array(points), np.array(feet, dtype=np.int64),
                np.array(foot_bodies, dtype=np.int64), np.array(origins), np.array(rotations))

    def _contact_substeps(self) -> int:
        """Return the body's substeps: config.substeps, more if the floor contact needs them.

        The rule of :func:`fes_sim.body.contact.contact_substeps`: the
        effective mass of a contact point is the whole body's share if no leg
        joint is free (the body moves as one), else that of a foot turning
        about its ankle (:func:`fes_sim.body.contact.foot_rotation_effective_mass_kg`,
        the smaller over dorsiflexion and, if free, inversion): the lightest
        part that moves a contact point, so a bound on the others.
        """
        cfg = self.config
        if cfg.contact is None:
            return cfg.substeps
        legs = [n for n in self.free_joint_names if n.startswith(('right_', 'left_'))
                and ('hip' in n or 'knee' in n or 'ankle' in n)]
        effective = None
        if legs:
            axes = ['dorsiflexion'] + (['inversion'] if any('inversion' in n for n in legs)
                                       else [])
            effective = min(foot_rotation_effective_mass_kg(cfg.contact, self.anthropometry, a)
                            for a in axes)
        return max(cfg.substeps, contact_substeps(cfg.dt_s, cfg.contact,
                                                  self.anthropometry.mass_kg, effective,
                                                  gravity_m_s2=max(cfg.gravity_m_s2, 1e-9)))

    def _independent_hinges(self) -> bool:
        if self._base_nq:
            return False
        ids = {self.full_model.getJointId(n) for n in self.free_joint_names}
        for jid in ids:
            parent = self.full_model.parents[jid]
            while parent != 0:
                if parent in ids:
                    return False
                parent = self.full_model.parents[parent]
        return True

    def _knee_terms(self, angles: Mapping[str, float]) -> list[tuple[int, int, float, int, float]]:
        """Per free knee: (v index, hip q index or -1, held hip, ankle q index or -1, ankle)."""
        terms = []
        for k, name in enumerate(self.free_joint_names):
            if not name.endswith('_knee'):
                continue
            side = name[:-len('_knee')]
            hip, ankle = f'{side}_hip_flexion', f'{side}_ankle_dorsiflexion'
            hip_i = (self._base_nq + self.free_joint_names.index(hip)
                     if hip in self.free_joint_names else -1)
            ankle_i = (self._base_nq + self.free_joint_names.index(ankle)
                       if ankle in self.free_joint_names else -1)
            terms.append((k, hip_i, angles[hip], ankle_i, angles[ankle]))
        return terms

    def _build_hinge_params(self) -> np.ndarray:
        import pinocchio as pin
        n = self.n_free
        params = np.zeros((n, _N_P))
        q = self._q0.copy()
        inertia = np.diag(pin.crba(self.model, self._data, q)).copy()
        zero = np.zeros(n)
        half_pi = np.full(n, 0.5 * math.pi)
        g_cos = pin.computeGeneralizedGravity(self.model, self._data, zero).copy()
        g_sin = pin.computeGeneralizedGravity(self.model, self._data, half_pi).copy()
        passive = self.config.passive
        params[:, _P_INERTIA] = inertia
        params[:, _P_G_COS] = g_cos
        params[:, _P_G_SIN] = g_sin
        params[:, _P_DAMPING] = passive.damping_n_m_s_per_rad
        params[:, _P_RE_C] = passive.riener_edrich_c_per_deg
        for k, _hip_i, hip, _ankle_i, ankle in self._knees:
            params[k, _P_LIGAMENT] = passive.knee_ligament_scale if passive.knee_ligament else 0.0
            params[k, _P_RIENER] = 1.0 if passive.riener_edrich else 0.0
            params[k, _P_RE_HIP] = hip
            params[k, _P_RE_ANKLE] = ankle
        for k, seat in self._seats:
            params[k, _P_SEAT] = 1.0
            params[k, _P_SEAT_Q] = seat
        return params

    def tree_parameters(self) -> tuple:
        """Return the params of :func:`fes_sim.body.tree.tree_step` for this body (built once).

        Also for a body on the hinge step or the reference (tests compare them).
        """
        if self._tree_params is None:
            n = self.n_free
            passive = np.zeros((n, N_PASSIVE))
            passive_idx = np.full((n, 2), -1, dtype=np.int64)
            cfg = self.config.passive
            passive[:, PASSIVE_DAMPING] = cfg.damping_n_m_s_per_rad
            passive[:, PASSIVE_RE_C] = cfg.riener_edrich_c_per_deg
            for k, hip_i, hip, ankle_i, ankle in self._knees:
                passive[k, PASSIVE_LIGAMENT] = (cfg.knee_ligament_scale if cfg.knee_ligament
                                                else 0.0)
                passive[k, PASSIVE_RIENER] = 1.0 if cfg.riener_edrich else 0.0
                passive[k, PASSIVE_RE_HIP] = hip
                passive[k, PASSIVE_RE_ANKLE] = ankle
                passive_idx[k, PASSIVE_RE_HIP_Q] = hip_i
                passive_idx[k, PASSIVE_RE_ANKLE_Q] = ankle_i
            for k, seat in self._seats:
                passive[k, PASSIVE_SEAT] = 1.0
                passive[k, PASSIVE_SEAT_Q] = seat
            contact = (() if self._contact_terms is None else
                       (self._contact_terms[0], self._contact_terms[1],
                        self.config.contact.params()))
            stop = (None if self.frame_stop_height_m == -math.inf else
                    np.array([self.frame_stop_height_m, FRAME_STOP_STIFFNESS_N_PER_M,
                              FRAME_STOP_DAMPING_N_S_PER_M]))
            self._tree_params = tree_parameters(self.model, passive, passive_idx, *contact,
                                                base_stop=stop)
        return self._tree_params

    @property
    def has_floor(self) -> bool:
        """Whether the feet meet a floor (``config.contact``)."""
        return self._contact_terms is not None

    def contact_wrenches(self, q: np.ndarray, v: np.ndarray, axes: str = 'world') -> np.ndarray:
        """Return the floor's wrench on each foot at every state: (n, 2, 6), feet right, left.

        q (n, nq), v (n, nv): states (rows). Per foot: the force (N) and its
        moment (N m) about the foot frame's origin (the ankle centre), in world
        axes (z up; ``axes='world'``) or in the axes of the foot frame
        (``{side}_foot``, ``axes='foot'``: as a force/torque sensor in the foot
        reports it). Zeros without a floor.
        """
        if axes not in ('world', 'foot'):
            raise ValueError(f"contact_wrenches: axes must be 'world' or 'foot', got {axes!r}")
        return self.contact_wrenches_both(q, v)[0 if axes == 'world' else 1]

    def contact_wrenches_both(self, q: np.ndarray, v: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray]:
        """Return :meth:`contact_wrenches` in world axes and in the foot's, from one pass."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        v = np.atleast_2d(np.asarray(v, dtype=float))
        world = np.zeros((q.shape[0], 2, 6))
        foot = np.zeros((q.shape[0], 2, 6))
        if self._contact_terms is not None:
            _, _, feet, foot_bodies, origins, rotations = self._contact_terms
            tree_foot_wrenches(q, v, self.tree_parameters(), feet, foot_bodies, origins,
                               rotations, world, foot)
        return world, foot

    def body_point(self, frame: str, point_m: Any = (0.0, 0.0, 0.0)) -> tuple[int, np.ndarray]:
        """Return (body index, position (3,) m in its frame) of a point fixed in link ``frame``.

        The body index of :mod:`fes_sim.body.tree` (-1: the point does not
        move); see :func:`fes_sim.body.tree.body_point`.
        """
        return body_point(self.model, frame, point_m)

    # ---- state ----
    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, v0): the posture at rest, shapes (nq,) and (nv,)."""
        return self._q0.copy(), np.zeros(self.nv)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """All 36 joint angles (rad) in JOINT_NAMES order: held ones at the posture."""
        out = self._posture_rad.copy()
        out[self.free_joint_index] = q[self._base_nq:]
        return out

    def joint_velocities(self, v: np.ndarray) -> np.ndarray:
        """All 36 joint rates (rad/s) in JOINT_NAMES order: held ones 0."""
        out = np.zeros(len(JOINT_NAMES))
        out[self.free_joint_index] = v[self._base_nv:]
        return out

    def joint_state_into(self, q: np.ndarray, v: np.ndarray, tau_free: np.ndarray,
                         tau_held: np.ndarray, dst: np.ndarray) -> None:
        """Write all 36 joints into the rows of ``dst`` (3, 36), in JOINT_NAMES order.

        The rows are :meth:`joint_positions` (rad), :meth:`joint_velocities`
        (rad/s), and the torques ``tau_free``, ``tau_held`` (N m) on the free
        and held joints. One compiled call: the body node fills its JointState
        with it.
        """
        joint_state_into_compiled(q, v, tau_free, tau_held, self._base_nq, self._base_nv,
                                  self.free_joint_index, self.held_joint_index,
                                  self._posture_rad, dst)

    # ---- dynamics ----
    def passive_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Passive moments on the free joints (n_free,), N m."""
        passive = self.config.passive
        out = -passive.damping_n_m_s_per_rad * v[self._base_nv:]
        for k, hip_i, hip, ankle_i, ankle in self._knees:
            knee = q[self._base_nq + k]
            if passive.knee_ligament:
                out[k] += passive.knee_ligament_scale * andersen_knee_ligament_moment(knee)
            if passive.riener_edrich:
                out[k] += riener_edrich_knee_moment(
                    q[hip_i] if hip_i >= 0 else hip, knee,
                    q[ankle_i] if ankle_i >= 0 else ankle, passive.riener_edrich_c_per_deg)
        for k, seat in self._seats:
            out[k] += seat_moment(q[self._base_nq + k], v[self._base_nv + k], seat)
        return out

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau_muscle: np.ndarray) -> np.ndarray:
        """dv/dt (nv,) from pinocchio.aba: muscle + passive torques, floor contact (reference)."""
        import pinocchio as pin
        tau = self._tau_buffer
        tau[self._base_nv:] = tau_muscle + self.passive_torque(q, v)
        if self.frame_stop_height_m > -math.inf:
            tau[0] = frame_stop_force(q[0], v[0], self.frame_stop_height_m)
        if self._contact_terms is None:
            return pin.aba(self.model, self._data, q, v, tau)
        return pin.aba(self.model, self._data, q, v, tau, self._contact_forces(q, v))

    def _contact_forces(self, q: np.ndarray, v: np.ndarray) -> list:
        """Return the floor contact as Pinocchio's fext: per joint, in its frame, about its origin.

        The reference of the compiled contact (``fes_sim.body.tree``).
        """
        import pinocchio as pin
        model, data = self.model, self._data
        pin.forwardKinematics(model, data, q, v)
        law = self.config.contact.params()
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        bodies, points = self._contact_terms[:2]
        for b, local in zip(bodies, points):
            if b < 0:
                continue
            placement, twist = data.oMi[int(b) + 1], data.v[int(b) + 1]
            position = placement.act(local)
            velocity = placement.rotation @ (twist.linear + np.cross(twist.angular, local))
            force_local = placement.rotation.T @ contact_force(position, velocity, law)
            fext[int(b) + 1] += pin.Force(force_local, np.cross(local, force_local))
        return fext

    def step(self, q: np.ndarray, v: np.ndarray, tau_muscle: np.ndarray,
             dt: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
        """Advance (q, v) by dt (s, default config.dt_s) under tau_muscle (n_free,), N m.

        Returns new arrays (q_new, v_new). ValueError names a non-finite input
        or result. The Body replaces this method when it is built: the
        compiled step (``compiled_dynamics``), or :meth:`reference_step`.
        """
        return self.reference_step(q, v, tau_muscle, dt)

    def reference_step(self, q: np.ndarray, v: np.ndarray, tau_muscle: np.ndarray,
                       dt: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
        """Advance (q, v) like :meth:`step` with ``pinocchio.aba`` from Python (the reference).

        Returns new arrays (q_new, v_new). ValueError names a non-finite input.
        """
        import pinocchio as pin
        dt = self._dt if dt is None else dt
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))
                and np.all(np.isfinite(tau_muscle))):
            for name, x in (('q', q), ('v', v), ('tau_muscle', tau_muscle)):
                if not np.all(np.isfinite(x)):
                    raise ValueError(f'body step: {name} is not finite: {x}')
        if self.nv == 0:
            return q.copy(), v.copy()
        h = dt / self._substeps
        model = self.model
        for _ in range(self._substeps):
            if self._rk4:
                a1 = self.acceleration(q, v, tau_muscle)
                v2 = v + 0.5 * h * a1
                a2 = self.acceleration(pin.integrate(model, q, 0.5 * h * v), v2, tau_muscle)
                v3 = v + 0.5 * h * a2
                a3 = self.acceleration(pin.integrate(model, q, 0.5 * h * v2), v3, tau_muscle)
                v4 = v + h * a3
                a4 = self.acceleration(pin.integrate(model, q, h * v3), v4, tau_muscle)
                q = pin.integrate(model, q, h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4))
                v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            else:
                v = v + h * self.acceleration(q, v, tau_muscle)
                q = pin.integrate(model, q, h * v)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise ValueError('body step: result is not finite (tau_muscle too large for dt?)')
        return q, v

    def _step_compiled(self, q: np.ndarray, v: np.ndarray, tau_muscle: np.ndarray,
                       dt: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
        """Advance (q, v) by dt like :meth:`step`, with the compiled dynamics."""
        dynamics = self.compiled_dynamics
        q_new, v_new, err = dynamics.step.function(q, v, tau_muscle, dynamics.params,
                                                   self._dt if dt is None else dt,
                                                   dynamics.substeps, dynamics.rk4)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')
        return q_new, v_new

    def hinge_acceleration(self, q: np.ndarray, v: np.ndarray,
                           tau_muscle: np.ndarray) -> np.ndarray:
        """dv/dt (n_free,) of the compiled hinge equations (fast path only; for tests)."""
        if self._hinge_params is None:
            raise ValueError('hinge_acceleration: this body does not use the hinge fast path')
        return np.array([_hinge_acceleration(q[k], v[k], tau_muscle[k], self._hinge_params[k])
                         for k in range(self.n_free)])

    # ---- energy and pendulum ----
    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """1/2 v^T M(q) v (J)."""
        import pinocchio as pin
        return float(pin.computeKineticEnergy(self.model, self._data, q, v))

    def potential_energy(self, q: np.ndarray) -> float:
        """Return the gravitational potential energy of the moving bodies (J).

        Zero at z = 0: the pelvis origin with a fixed base, the floor with a free flyer.
        """
        import pinocchio as pin
        return float(pin.computePotentialEnergy(self.model, self._data, q))

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Return the total mechanical energy in J: kinetic plus gravitational potential.

        Passive elastic terms (ligaments, Riener-Edrich) are not included.
        """
        return self.kinetic_energy(q, v) + self.potential_energy(q)

    def pendulum_parameters(self, joint: str) -> PendulumParameters:
        """Describe the free hinge ``joint`` as a pendulum, read from the Pinocchio model.

        Needs a fixed base and no other free joint on the same branch.
        """
        if joint not in self.free_joint_names:
            raise ValueError(f'pendulum_parameters: joint {joint!r} is not free')
        if not self._independent_hinges():
            raise ValueError('pendulum_parameters: needs a fixed base and independent hinges')
        params = (self._hinge_params if self._hinge_params is not None
                  else self._build_hinge_params())
        k = self.free_joint_names.index(joint)
        g0, g1 = params[k, _P_G_COS], params[k, _P_G_SIN]
        # G(q) = R cos(q - phi); I dv/dt = -G is stable where dG/dq > 0.
        return PendulumParameters(inertia_kg_m2=float(params[k, _P_INERTIA]),
                                  gravity_moment_n_m=math.hypot(g0, g1),
                                  equilibrium_rad=math.remainder(
                                      math.atan2(g1, g0) - 0.5 * math.pi, 2.0 * math.pi))
