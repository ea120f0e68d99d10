"""Muscle paths: muscle length, strain and strain rate from joint angles; torques from forces.

Each muscle crosses one or more joints. At joint j it has a signed moment arm
r_j(theta) (m), positive when a pulling (positive) muscle force turns the
joint in its positive direction (:mod:`fes_sim.body.urdf`; at the knee,
positive = flexion). By virtual work the muscle length then falls as the joint
turns that way:

    L(theta) = L0 - sum_j integral_{theta_ref,j}^{theta_j} r_j(s) ds      (m)
    eps = (L - L0) / L0,  deps/dt = -(1/L0) sum_j r_j(theta_j) dtheta_j/dt
    tau_j = sum_m r_mj(theta_j) F_m                                        (N m)

so eps = 0 at the reference angles. With a constant moment arm d this is the
pattern L = L_ref + d (theta_ref - theta) of Benoussaad et al. 2013 (their
ankle models, d = 3.7 cm). r_j may be a polynomial in theta (rad):
r(theta) = c0 + c1 theta + c2 theta^2 + ...

So a quadriceps (r_knee < 0: it extends the knee) lengthens with knee flexion,
and a hamstring (r_knee > 0: it flexes it) shortens. Configuration comes from
a mapping (``config/muscles.yaml``), see :meth:`MuscleGeometry.from_config`.
Arrays: q, v over ``joint_names`` (n_joints,), rad and rad/s; per-muscle
outputs (n_muscles,) in ``muscle_names`` order.
"""

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Mapping, Protocol, Sequence

from numba import njit
import numpy as np

from fes_sim.body.urdf import JOINT_NAMES


@njit(cache=True, nogil=True)
def affine_kinematics(e0, a, q, v, base_q, base_v):
    """Compiled eps = e0 + A q_free, deps/dt = A v_free (constant moment arms).

    Tiny matrices: a compiled loop costs a fraction of two numpy matmul calls.
    """
    n_m, n_f = a.shape
    eps = np.empty(n_m)
    deps = np.empty(n_m)
    for i in range(n_m):
        e = e0[i]
        d = 0.0
        for j in range(n_f):
            e += a[i, j] * q[base_q + j]
            d += a[i, j] * v[base_v + j]
        eps[i] = e
        deps[i] = d
    return eps, deps


@njit(cache=True, nogil=True)
def matvec(m, x):
    """Compiled m @ x for small matrices."""
    out = np.zeros(m.shape[0])
    for i in range(m.shape[0]):
        acc = 0.0
        for j in range(m.shape[1]):
            acc += m[i, j] * x[j]
        out[i] = acc
    return out


@dataclass(frozen=True)
class JointCrossing:
    """A muscle's moment arm at one joint.

    moment_arm_m: polynomial coefficients (c0 m, c1 m/rad, c2 m/rad^2, ...).
    reference_angle_rad: joint angle of the reference posture, where eps = 0.
    """

    joint: str
    moment_arm_m: tuple[float, ...]
    reference_angle_rad: float

    def moment_arm(self, theta_rad: float) -> float:
        """r(theta) (m)."""
        return float(sum(c * theta_rad ** k for k, c in enumerate(self.moment_arm_m)))

    def excursion(self, theta_rad: float) -> float:
        """Integral of r from the reference angle to theta (m): L0 - L contribution."""
        def prim(x: float) -> float:
            return sum(c * x ** (k + 1) / (k + 1) for k, c in enumerate(self.moment_arm_m))
        return float(prim(theta_rad) - prim(self.reference_angle_rad))


@dataclass(frozen=True)
class MusclePath:
    """One muscle: name, rest length L0 (m) and the joints it crosses."""

    name: str
    rest_length_m: float
    crossings: tuple[JointCrossing, ...]


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f'{where} must be a number, got {value!r}')
    if not math.isfinite(float(value)):
        raise ValueError(f'{where} must be finite, got {value!r}')
    return float(value)


def parse_muscle(name: str, data: Mapping[str, Any],
                 joint_names: Sequence[str] = JOINT_NAMES) -> MusclePath:
    """Parse one muscle's configuration mapping into a MusclePath; ValueError names the field.

    Keys: ``rest_length_m`` (L0 > 0), ``joints``: {joint name: {``moment_arm_m``:
    number or list of polynomial coefficients, ``reference_angle_rad``: number}}.
    """
    where = f'muscles.{name}'
    if not isinstance(data, Mapping):
        raise ValueError(f'{where} must be a mapping, got {data!r}')
    for key in data:
        if key not in ('rest_length_m', 'joints'):
            raise ValueError(f'{where}.{key} unknown; known: joints, rest_length_m')
    if 'rest_length_m' not in data:
        raise ValueError(f'{where}.rest_length_m is missing')
    l0 = _number(f'{where}.rest_length_m', data['rest_length_m'])
    if l0 <= 0.0:
        raise ValueError(f'{where}.rest_length_m must be > 0, got {l0!r}')
    joints = data.get('joints')
    if not isinstance(joints, Mapping) or not joints:
        raise ValueError(f'{where}.joints must map at least one joint name to its moment arm')
    crossings = []
    for joint, spec in joints.items():
        jw = f'{where}.joints.{joint}'
        if joint not in joint_names:
            raise ValueError(f'{jw}: joint {joint!r} unknown; known: {list(joint_names)}')
        if not isinstance(spec, Mapping):
            raise ValueError(f'{jw} must be a mapping, got {spec!r}')
        for key in spec:
            if key not in ('moment_arm_m', 'reference_angle_rad'):
                raise ValueError(f'{jw}.{key} unknown; known: moment_arm_m, reference_angle_rad')
        for key in ('moment_arm_m', 'reference_angle_rad'):
            if key not in spec:
                raise ValueError(f'{jw}.{key} is missing')
        arm = spec['moment_arm_m']
        coeffs = (arm,) if not isinstance(arm, (list, tuple)) else tuple(arm)
        if not coeffs:
            raise ValueError(f'{jw}.moment_arm_m must not be empty')
        coeffs = tuple(_number(f'{jw}.moment_arm_m', c) for c in coeffs)
        crossings.append(JointCrossing(joint, coeffs,
                                       _number(f'{jw}.reference_angle_rad',
                                               spec['reference_angle_rad'])))
    return MusclePath(name, l0, tuple(crossings))


class _BodyLike(Protocol):
    """What :meth:`MuscleGeometry.for_body` needs of a fes_sim.body.dynamics.Body."""

    free_joint_names: tuple[str, ...]
    held_joint_names: tuple[str, ...]
    held_positions_rad: np.ndarray
    nq: int
    nv: int

    def joint_positions(self, q: np.ndarray) -> np.ndarray: ...

    def joint_velocities(self, v: np.ndarray) -> np.ndarray: ...


class MuscleGeometry:
    """Vectorised muscle paths over a fixed joint ordering.

    Constant moment arms reduce to a moment-arm matrix R (n_muscles,
    n_joints): eps = eps_0 - (R / L0) q, deps/dt = -(R / L0) v, tau = R^T F.
    Polynomial arms evaluate per (muscle, joint) pair.
    """

    def __init__(self, muscles: Sequence[MusclePath],
                 joint_names: Sequence[str] = JOINT_NAMES) -> None:
        self.joint_names: tuple[str, ...] = tuple(joint_names)
        self.muscle_names: tuple[str, ...] = tuple(m.name for m in muscles)
        if not muscles:
            raise ValueError('muscles: at least one muscle is needed')
        if len(set(self.muscle_names)) != len(self.muscle_names):
            raise ValueError(f'muscles: a name is repeated in {list(self.muscle_names)}')
        self.muscles: tuple[MusclePath, ...] = tuple(muscles)
        n_m, n_j = len(muscles), len(self.joint_names)
        self.rest_length_m = np.array([m.rest_length_m for m in muscles])
        for m in muscles:
            if not (math.isfinite(m.rest_length_m) and m.rest_length_m > 0.0):
                raise ValueError(f'muscles.{m.name}.rest_length_m must be > 0 and finite, '
                                 f'got {m.rest_length_m!r}')
            if not m.crossings:
                raise ValueError(f'muscles.{m.name}.joints: the muscle crosses no joint')
            for c in m.crossings:
                if c.joint not in self.joint_names:
                    raise ValueError(f'muscles.{m.name}.joints: joint {c.joint!r} is not in '
                                     f'the geometry joint list')
        pairs = [(i, self.joint_names.index(c.joint), c) for i, m in enumerate(muscles)
                 for c in m.crossings if c.joint in self.joint_names]
        degree = max(len(c.moment_arm_m) for _, _, c in pairs) - 1
        self.constant_moment_arms = degree == 0
        # Constant path: dense matrices.
        self._r = np.zeros((n_m, n_j))
        offset = np.zeros(n_m)
        for i, j, c in pairs:
            if self.constant_moment_arms:
                self._r[i, j] += c.moment_arm_m[0]
                offset[i] += c.moment_arm_m[0] * c.reference_angle_rad
        self._r_over_l0 = self._r / self.rest_length_m[:, None]
        self._eps_offset = offset / self.rest_length_m   # eps = offset/L0 - (R/L0) q
        self._r_t = np.ascontiguousarray(self._r.T)
        # Polynomial path: per pair, coefficients padded to degree + 1.
        self._pair_muscle = np.array([i for i, _, _ in pairs], dtype=np.int64)
        self._pair_joint = np.array([j for _, j, _ in pairs], dtype=np.int64)
        self._coeffs = np.zeros((len(pairs), degree + 1))
        for p, (_, _, c) in enumerate(pairs):
            self._coeffs[p, :len(c.moment_arm_m)] = c.moment_arm_m
        powers = np.arange(degree + 1)
        self._powers = powers
        self._int_coeffs = self._coeffs / (powers + 1)
        ref = np.array([c.reference_angle_rad for _, _, c in pairs])
        self._ref_excursion = (self._int_coeffs * ref[:, None] ** (powers + 1)).sum(axis=1)
        # Pair -> muscle and pair -> joint incidence matrices.
        self._s = np.zeros((n_m, len(pairs)))
        self._s[self._pair_muscle, np.arange(len(pairs))] = 1.0
        self._t = np.zeros((n_j, len(pairs)))
        self._t[self._pair_joint, np.arange(len(pairs))] = 1.0

    @classmethod
    def from_config(cls, config: Mapping[str, Any],
                    joint_names: Sequence[str] = JOINT_NAMES) -> 'MuscleGeometry':
        """From a mapping with a ``muscles`` key ({name: muscle mapping}), e.g. muscles.yaml."""
        if not isinstance(config, Mapping) or not isinstance(config.get('muscles'), Mapping):
            raise ValueError('muscle geometry configuration needs a "muscles" mapping')
        return cls([parse_muscle(name, data, JOINT_NAMES)
                    for name, data in config['muscles'].items()], joint_names)

    @classmethod
    def from_yaml(cls, path: 'str | Path',
                  joint_names: Sequence[str] = JOINT_NAMES) -> 'MuscleGeometry':
        """From a YAML file such as config/muscles.yaml."""
        import yaml  # only needed for files
        with open(path, encoding='utf-8') as stream:
            return cls.from_config(yaml.safe_load(stream), joint_names)

    def _pair_arms(self, q: np.ndarray) -> np.ndarray:
        theta = q[self._pair_joint]
        return (self._coeffs * theta[:, None] ** self._powers).sum(axis=1)

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """Moment-arm matrix (n_muscles, n_joints), m, at joint angles q (rad)."""
        if self.constant_moment_arms:
            return self._r.copy()
        out = np.zeros_like(self._r)
        np.add.at(out, (self._pair_muscle, self._pair_joint), self._pair_arms(q))
        return out

    def lengths(self, q: np.ndarray) -> np.ndarray:
        """Muscle lengths L (n_muscles,), m."""
        return self.rest_length_m * (1.0 + self.strains(q))

    def strains(self, q: np.ndarray) -> np.ndarray:
        """Return eps = (L - L0) / L0 (n_muscles,), dimensionless."""
        if self.constant_moment_arms:
            return self._eps_offset - self._r_over_l0 @ q
        theta = q[self._pair_joint]
        excursion = (self._int_coeffs * theta[:, None] ** (self._powers + 1)).sum(axis=1)
        return -(self._s @ (excursion - self._ref_excursion)) / self.rest_length_m

    def strain_rates(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """deps/dt (n_muscles,), 1/s, at angles q (rad) and rates v (rad/s)."""
        if self.constant_moment_arms:
            return -(self._r_over_l0 @ v)
        return -(self._s @ (self._pair_arms(q) * v[self._pair_joint])) / self.rest_length_m

    def kinematics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt), both (n_muscles,): what the muscle model needs per step."""
        return self.strains(q), self.strain_rates(q, v)

    def joint_torques(self, forces_n: np.ndarray, q: 'np.ndarray | None' = None) -> np.ndarray:
        """Joint torques (n_joints,), N m, from muscle forces (n_muscles,), N.

        q (rad) is needed only for polynomial moment arms.
        """
        if self.constant_moment_arms:
            return self._r_t @ forces_n
        if q is None:
            raise ValueError('joint_torques: q is needed for angle-dependent moment arms')
        return self._t @ (self._pair_arms(q) * forces_n[self._pair_muscle])

    def for_body(self, body: _BodyLike) -> 'BodyGeometry':
        """Bind this geometry to a Body's state vectors (see :class:`BodyGeometry`)."""
        return BodyGeometry(self, body)


class BodyGeometry:
    """A :class:`MuscleGeometry` bound to one Body: takes its q, v directly.

    The geometry must be over JOINT_NAMES. With constant moment arms the held
    joints fold into constants, so a step costs a few small matrix products:
    eps = e0 + A q_free, deps/dt = A v_free, tau_free = R_free^T F,
    tau_held = R_held^T F. ``free_joint_names`` / ``held_joint_names`` give
    the order of the torque vectors (the Body's own).
    """

    def __init__(self, geometry: MuscleGeometry, body: _BodyLike) -> None:
        if geometry.joint_names != JOINT_NAMES:
            raise ValueError('BodyGeometry: the geometry must be built over JOINT_NAMES')
        self.geometry = geometry
        self.body = body
        self.muscle_names = geometry.muscle_names
        self.free_joint_names = body.free_joint_names
        self.held_joint_names = body.held_joint_names
        self._base_nq = body.nq - len(body.free_joint_names)
        self._base_nv = body.nv - len(body.free_joint_names)
        free = [JOINT_NAMES.index(n) for n in body.free_joint_names]
        held = [JOINT_NAMES.index(n) for n in body.held_joint_names]
        self._constant = geometry.constant_moment_arms
        r = geometry.moment_arms(np.zeros(len(JOINT_NAMES))) if self._constant else None
        if r is not None:
            l0 = geometry.rest_length_m[:, None]
            self._a = np.ascontiguousarray(-r[:, free] / l0)
            q_held = np.zeros(len(JOINT_NAMES))
            q_held[held] = body.held_positions_rad
            self._e0 = geometry.strains(q_held)
            self._r_free_t = np.ascontiguousarray(r[:, free].T)
            self._r_held_t = np.ascontiguousarray(r[:, held].T)
        self._free = np.array(free, dtype=np.int64)
        self._held = np.array(held, dtype=np.int64)

    def affine_terms(self) -> 'tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None':
        """(e0, A, R_free^T, R_held^T) of the constant-moment-arm path, or None.

        For compiled callers: eps = e0 + A q_free, deps/dt = A v_free,
        tau_free = R_free^T F, tau_held = R_held^T F (the arithmetic of
        :meth:`kinematics` and :meth:`torques`).
        """
        if not self._constant:
            return None
        return self._e0, self._a, self._r_free_t, self._r_held_t

    def kinematics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eps, deps/dt), each (n_muscles,), from the Body's q (nq,) and v (nv,)."""
        if self._constant:
            return affine_kinematics(self._e0, self._a, q, v, self._base_nq, self._base_nv)
        return self.geometry.kinematics(self.body.joint_positions(q),
                                        self.body.joint_velocities(v))

    def torques(self, forces_n: np.ndarray,
                q: 'np.ndarray | None' = None) -> tuple[np.ndarray, np.ndarray]:
        """(tau on free joints (n_free,), tau on held joints (n_held,)), N m.

        q (the Body's, nq) is needed only for angle-dependent moment arms.
        """
        if self._constant:
            return matvec(self._r_free_t, forces_n), matvec(self._r_held_t, forces_n)
        if q is None:
            raise ValueError('torques: q is needed for angle-dependent moment arms')
        tau = self.geometry.joint_torques(forces_n, self.body.joint_positions(q))
        return tau[self._free], tau[self._held]
