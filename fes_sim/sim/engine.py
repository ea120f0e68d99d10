"""The in-process engine: a whole scenario (stimulation + muscles + body), no ROS.

It is the reference the co-simulation reproduces, and the fast path for sweeps
and tests. It calls the very step functions the nodes call:
:func:`muscle_exchange` (muscle node) and :func:`body_exchange` (body node).

Coupling scheme (one exchange step k, from t_k to t_k+1 = t_k + dt), a
parallel (Jacobi) co-simulation with zero-order hold; :class:`Coupling`
holds what both sides share:

1. stimulation settings due at t_k are applied (they hold until changed);
2. the muscles advance with the joint state at t_k (eps, deps/dt from the
   geometry, deps/dt held over the step) -> muscle states at t_k+1;
3. the body advances with the muscle forces at t_k (torques held over the
   step, plus its own passive moments) -> joint state at t_k+1.

Steps 2 and 3 read only data stamped t_k, so the nodes can run them in
parallel processes, in any message order, and get the same numbers.
"""

from dataclasses import dataclass, field
import time
from typing import Callable, Optional, Sequence

from numba import njit
import numpy as np

from fes_sim.body.dynamics import (Body, hinge_step, Integrator, joint_state_into_compiled,
                                   step_error_name)
from fes_sim.body.geometry import affine_kinematics, BodyGeometry, matvec
from fes_sim.body.paths.binding import BodyPaths
from fes_sim.body.paths.kernels import (arm_torques, path_joint_torques, path_kinematics_into,
                                        path_strains, path_work, strains_of_lengths, unpack)
from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.muscle import kernel
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.stimulation.protocols import latest_per_channel, Schedule, Setting
from fes_sim.stimulation.protocols import TIME_TOL as STIMULATION_TIME_TOL


def apply_settings(muscles: MuscleSet, settings: 'list[Setting]') -> None:
    """Hold the latest of ``settings`` per channel on the muscles."""
    latest = latest_per_channel(settings)
    if latest:
        channels = list(latest)
        muscles.set_stimulation(channels, [latest[c].pulse_width for c in channels],
                                [latest[c].intensity for c in channels],
                                [latest[c].frequency for c in channels])


class Coupling:
    """What both sides of an exchange need: the body and its bound muscle geometry.

    Built from a scenario by the engine, the muscle node and the body node
    alike, so that all three compute eps, deps/dt and joint torques with the
    same arithmetic. q, v are the body's state vectors (free joints, in
    ``body.free_joint_names`` order).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.body = Body(scenario.body)
        self.geometry: 'BodyGeometry | BodyPaths' = scenario.geometry.for_body(self.body)
        self.free_joint_names = self.body.free_joint_names
        self.held_joint_names = self.body.held_joint_names
        affine = self.geometry.affine_terms()
        # Path geometry (lower_limb.yaml): the compiled path sides (:func:`_path_muscle_side`,
        # :func:`_path_body_side`); fused where the body uses the hinge fast path.
        self.path_terms: 'tuple | None' = (self.geometry.path_terms
                                           if isinstance(self.geometry, BodyPaths) else None)
        self.path_fused = self.path_terms is not None and self.body.uses_hinge_fast_path
        # Both sides of the exchange run compiled (:func:`_muscle_side`, :func:`_body_side`)
        # with constant moment arms and independent hinges.
        self.compiled = self.body.uses_hinge_fast_path and affine is not None
        # _body_side's arguments besides the state and forces, fixed for the run.
        self.body_terms: 'tuple | None' = None
        if self.compiled:
            cfg = self.body.config
            self.body_terms = (affine[2], affine[3], self.body.hinge_parameters, cfg.dt_s,
                               cfg.substeps, cfg.integrator == Integrator.RK4)
        self._rows_cache: 'tuple | None' = None
        self._path_rows_cache: 'tuple | None' = None
        self._moving_parts: 'tuple | None' = None
        # Every muscle of the scenario, in its order (the rows of a MuscleSet of all of them).
        self.all_rows = np.arange(len(scenario.muscle_names))
        body = self.body
        self._q0, self._v0 = body.initial_state()
        self._base_q = body.nq - body.n_free
        self._base_v = body.nv - body.n_free
        self._free_index = body.free_joint_index
        # Where the 36-joint state puts the free and the held joints, the held posture (rad).
        self.joint_terms = (body.free_joint_index, body.held_joint_index,
                            body.joint_positions(self._q0))

    def moving_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Path geometry: :meth:`BodyPaths.moving_parts` (computed once)."""
        if self._moving_parts is None:
            self._moving_parts = self.geometry.moving_parts()
        return self._moving_parts

    def path_rows(self, rows: np.ndarray) -> np.ndarray:
        """``rows`` as the int64 array the compiled path sides take (cached per rows object)."""
        cached = self._path_rows_cache
        if cached is None or cached[0] is not rows:
            cached = (rows, np.ascontiguousarray(rows, dtype=np.int64))
            self._path_rows_cache = cached
        return cached[1]

    def state_of_joints(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the body's (q, v) of the 36-joint state ``joints`` (new arrays).

        ``joints``: rows position (rad) and velocity (rad/s), JOINT_NAMES order;
        the base (if any) at its initial pose. What the muscles need of a joint
        state: their kinematics read only the free joints.
        """
        position, velocity = joints[0], joints[1]
        if self._base_q == 0 and self._base_v == 0:
            return position[self._free_index], velocity[self._free_index]
        q = self._q0.copy()
        v = self._v0.copy()
        q[self._base_q:] = position[self._free_index]
        v[self._base_v:] = velocity[self._free_index]
        return q, v

    def new_muscles(self, names: 'Sequence[str] | None' = None) -> MuscleSet:
        """Relaxed muscles (all of the scenario's, or ``names``) at the initial posture."""
        names = list(self.scenario.muscle_names if names is None else names)
        q, v = self.body.initial_state()
        eps, _ = self.geometry.kinematics(q, v)
        rows = [self.scenario.muscle_names.index(n) for n in names]
        return MuscleSet(names, [self.scenario.muscle_params[r] for r in rows],
                         eps=eps[rows])

    def muscle_terms(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
        """(e0, A, base_q, base_v) of the compiled kinematics for the muscles ``rows``.

        The rows of the scenario's e0 and A, so each muscle's eps and deps/dt
        are the same sums as for all muscles at once. Cached for the last rows
        object asked for (each caller keeps its own).
        """
        cached = self._rows_cache
        if cached is None or cached[0] is not rows:
            e0, a, _, _ = self.geometry.affine_terms()
            body = self.body
            cached = (rows, (np.ascontiguousarray(e0[rows]), np.ascontiguousarray(a[rows]),
                             body.nq - body.n_free, body.nv - body.n_free))
            self._rows_cache = cached
        return cached[1]


@njit(cache=True, nogil=True)
def _muscle_side(state, table, pw, amp, freq, out, e0, a, q, v, base_q, base_v, t0, dt):
    """Advance the muscles compiled, constant moment arms; return the kernel's code.

    eps, deps/dt from (q, v), then the muscle kernel in place; 0 is ok.
    """
    eps, deps = affine_kinematics(e0, a, q, v, base_q, base_v)
    return kernel.step(state, table, pw, amp, freq, eps, deps, t0, dt, out)


@njit(cache=True, nogil=True)
def _body_side(forces, r_free_t, r_held_t, q, v, hinge_params, dt, substeps, rk4):
    """Advance the body compiled, constant moment arms.

    The joint torques of the forces, then the hinge step. Returns (q, v,
    tau_free, tau_held, error code).
    """
    tau_free = matvec(r_free_t, forces)
    tau_held = matvec(r_held_t, forces)
    q_new, v_new, err = hinge_step(q, v, tau_free, hinge_params, dt, substeps, rk4)
    return q_new, v_new, tau_free, tau_held, err


@njit(cache=True, nogil=True)
def _muscle_side_joints(state, table, pw, amp, freq, out, e0, a, joints, free, t0, dt, signals,
                        states):
    """Run :func:`_muscle_side` on the 36-joint state; return the kernel's error code.

    ``joints``: rows position, velocity; the free joints at columns ``free``.
    Then the published signals into ``signals``
    (:func:`fes_sim.muscle.kernel.signals_into`) and every muscle's own states
    into the flat ``states`` (:func:`fes_sim.muscle.kernel.model_states_into`).
    """
    n = free.shape[0]
    q = np.empty(n)
    v = np.empty(n)
    for j in range(n):
        q[j] = joints[0, free[j]]
        v[j] = joints[1, free[j]]
    code = _muscle_side(state, table, pw, amp, freq, out, e0, a, q, v, 0, 0, t0, dt)
    if code == 0:
        kernel.signals_into(state, out, signals)
        kernel.model_states_into(state, table, states)
    return code


@njit(cache=True, nogil=True, inline='always')
def _take_body_step(q_new, v_new, tf_new, th_new, err, q, v, tau_free, tau_held, free, held,
                    posture, joints):
    """Copy a body step's result into q, v, tau_free, tau_held and the 36-joint ``joints``.

    Returns ``err``; on an error (nonzero) nothing is changed.
    """
    if err != 0:
        return err
    q[:] = q_new
    v[:] = v_new
    tau_free[:] = tf_new
    tau_held[:] = th_new
    joint_state_into_compiled(q, v, tau_free, tau_held, 0, 0, free, held, posture, joints)
    return 0


@njit(cache=True, nogil=True)
def _body_side_joints(forces, r_free_t, r_held_t, q, v, tau_free, tau_held, hinge_params, dt,
                      substeps, rk4, free, held, posture, joints):
    """Run :func:`_body_side` in place; return the error code (0: ok).

    q, v, tau_free, tau_held get the new values (a returned array would cost a
    Python object each), then the 36-joint state goes into ``joints`` (as
    :meth:`fes_sim.body.dynamics.Body.joint_state_into`, fixed base). On an
    error nothing is changed.
    """
    q_new, v_new, tf_new, th_new, err = _body_side(forces, r_free_t, r_held_t, q, v,
                                                   hinge_params, dt, substeps, rk4)
    return _take_body_step(q_new, v_new, tf_new, th_new, err, q, v, tau_free, tau_held, free,
                           held, posture, joints)


# The compiled functions the nodes call on the constant-moment-arm geometry (what they call is
# compiled into them): fes-sim run says so when numba's cache does not hold them yet
# (fes_sim.numba_cache.kernels_cached).
NODE_KERNELS = (_muscle_side_joints, _body_side_joints, kernel.step, kernel.signals_into,
                joint_state_into_compiled)


# ---- Path geometry (fes_sim.body.paths): moment arms that depend on every joint angle ----

@njit(cache=True, nogil=True)
def _path_muscle_side(state, table, pw, amp, freq, out, ints, floats, l0, rows, position,
                      velocity, t0, dt):
    """Advance the muscles compiled, path geometry; return the kernel's error code.

    eps, deps/dt of the muscles ``rows`` (positions in the scenario's list, l0
    over all of them) from all 36 joint angles and rates, then the muscle
    kernel in place. 0 is ok; paths that fail give non-finite eps, which the
    kernel refuses.
    """
    n_all = l0.shape[0]
    eps_all = np.empty(n_all)
    deps_all = np.empty(n_all)
    arms = np.zeros((n_all, position.shape[0]))
    if path_strains(ints, floats, l0, position, velocity, eps_all, deps_all, arms) != 0:
        eps_all[:] = np.nan
    n = rows.shape[0]
    eps = np.empty(n)
    deps = np.empty(n)
    for i in range(n):
        eps[i] = eps_all[rows[i]]
        deps[i] = deps_all[rows[i]]
    return kernel.step(state, table, pw, amp, freq, eps, deps, t0, dt, out)


@njit(cache=True, nogil=True)
def _path_muscle_side_joints(state, table, pw, amp, freq, out, ints, floats, l0, rows, joints,
                             t0, dt, signals, states):
    """Run :func:`_path_muscle_side` on the 36-joint state; return the kernel's code.

    ``joints``: rows position, velocity. Then the published signals into
    ``signals`` and the muscles' own states into ``states`` (as
    :func:`_muscle_side_joints`).
    """
    code = _path_muscle_side(state, table, pw, amp, freq, out, ints, floats, l0, rows,
                             np.ascontiguousarray(joints[0]), np.ascontiguousarray(joints[1]),
                             t0, dt)
    if code == 0:
        kernel.signals_into(state, out, signals)
        kernel.model_states_into(state, table, states)
    return code


@njit(cache=True, nogil=True)
def _path_positions(q, base_q, free, posture):
    """All 36 joint angles (rad): the held ones at the posture, the free ones from q."""
    position = posture.copy()
    for j in range(free.shape[0]):
        position[free[j]] = q[base_q + j]
    return position


@njit(cache=True, nogil=True)
def _path_torques(forces, ints, floats, free, held, posture, q, base_q):
    """Return the muscle torques (N m) on the free and held joints at the body's q.

    Path moment arms at q; non-finite (nan) torques if the paths fail.
    """
    tau_free = np.empty(free.shape[0])
    tau_held = np.empty(held.shape[0])
    if path_joint_torques(ints, floats, forces, _path_positions(q, base_q, free, posture),
                          free, held, tau_free, tau_held) != 0:
        tau_free[:] = np.nan
        tau_held[:] = np.nan
    return tau_free, tau_held


@njit(cache=True, nogil=True)
def _path_body_side(forces, ints, floats, free, held, posture, q, v, hinge_params, dt,
                    substeps, rk4):
    """Advance the body compiled, path geometry on independent hinges.

    The joint torques at q, then the hinge step. Returns (q, v, tau_free,
    tau_held, error code).
    """
    tau_free, tau_held = _path_torques(forces, ints, floats, free, held, posture, q, 0)
    q_new, v_new, err = hinge_step(q, v, tau_free, hinge_params, dt, substeps, rk4)
    return q_new, v_new, tau_free, tau_held, err


@njit(cache=True, nogil=True)
def _path_body_side_joints(forces, ints, floats, free, held, posture, q, v, tau_free, tau_held,
                           hinge_params, dt, substeps, rk4, joints):
    """Run :func:`_path_body_side` in place, then the 36-joint state into ``joints``.

    Returns the error code (0: ok; on an error nothing is changed).
    """
    q_new, v_new, tf_new, th_new, err = _path_body_side(forces, ints, floats, free, held,
                                                        posture, q, v, hinge_params, dt,
                                                        substeps, rk4)
    return _take_body_step(q_new, v_new, tf_new, th_new, err, q, v, tau_free, tau_held, free,
                           held, posture, joints)


def _path_muscle_exchange(muscles: MuscleSet, coupling: Coupling, rows: np.ndarray, t0: float,
                          dt: float, joints: np.ndarray, signals: 'np.ndarray | None',
                          states: 'np.ndarray | None' = None) -> None:
    """Run :func:`muscle_exchange` on path geometry, from the 36-joint state ``joints``.

    ``joints``: rows position (rad), velocity (rad/s). Also the signals at
    t0 + dt into ``signals`` and the muscles' own states into ``states`` if
    ``signals`` is given.
    """
    ints, floats, l0 = coupling.path_terms[:3]
    rows = coupling.path_rows(rows)
    if signals is None:
        code = _path_muscle_side(muscles.state, muscles.table, muscles.pulse_width,
                                 muscles.intensity, muscles.frequency, muscles.out, ints,
                                 floats, l0, rows, joints[0], joints[1], float(t0), float(dt))
    else:
        code = _path_muscle_side_joints(muscles.state, muscles.table, muscles.pulse_width,
                                        muscles.intensity, muscles.frequency, muscles.out, ints,
                                        floats, l0, rows, joints, float(t0), float(dt), signals,
                                        np.empty(len(muscles.model_state_labels))
                                        if states is None else states)
    if code:
        eps, deps = coupling.geometry.kinematics_of_joints(joints[0], joints[1])
        muscles.raise_step_error(code, t0, dt, eps[rows], deps[rows])


def _path_body_exchange(coupling: Coupling, q: np.ndarray, v: np.ndarray, forces: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Run :func:`body_exchange` on path geometry.

    Compiled on independent hinges, else the compiled torques and the Body's
    own (Pinocchio) step.
    """
    ints, floats, _, free, held, posture, base_q, _ = coupling.path_terms
    body = coupling.body
    forces = np.ascontiguousarray(forces, dtype=float)
    if coupling.path_fused:
        cfg = body.config
        q_new, v_new, tau_free, tau_held, err = _path_body_side(
            forces, ints, floats, free, held, posture, q, v, body.hinge_parameters, cfg.dt_s,
            cfg.substeps, cfg.integrator == Integrator.RK4)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')
        return q_new, v_new, tau_free, tau_held
    tau_free, tau_held = _path_torques(forces, ints, floats, free, held, posture, q, base_q)
    q_new, v_new = body.step(q, v, tau_free)
    return q_new, v_new, tau_free, tau_held


def muscle_exchange(muscles: MuscleSet, coupling: Coupling, rows: np.ndarray, t0: float,
                    dt: float, q: np.ndarray, v: np.ndarray) -> None:
    """Muscle side of one exchange step: joint state at t0 -> muscle states at t0 + dt.

    rows: the muscles' positions in the scenario's muscle list. Compiled in one
    call where ``Coupling.compiled`` or on path geometry (the same arithmetic: equal numbers).
    """
    if coupling.path_terms is not None:
        position, velocity = coupling.geometry.joint_vectors(q, v)
        _path_muscle_exchange(muscles, coupling, rows, t0, dt, np.stack([position, velocity]),
                              None)
        return
    if coupling.compiled:
        e0, a, base_q, base_v = coupling.muscle_terms(rows)
        code = _muscle_side(muscles.state, muscles.table, muscles.pulse_width,
                            muscles.intensity, muscles.frequency, muscles.out, e0, a, q, v,
                            base_q, base_v, float(t0), float(dt))
        if code:
            eps, deps = coupling.geometry.kinematics(q, v)
            muscles.raise_step_error(code, t0, dt, eps[rows], deps[rows])
        return
    eps, deps = coupling.geometry.kinematics(q, v)
    muscles.step(t0, dt, eps[rows], deps[rows])


def muscle_exchange_joints(muscles: MuscleSet, coupling: Coupling, rows: np.ndarray,
                           t0: float, dt: float, joints: np.ndarray, signals: np.ndarray,
                           states: 'np.ndarray | None' = None) -> None:
    """:func:`muscle_exchange` fed by the 36-joint state the muscle node receives.

    joints: (2, 36) rows position (rad) and velocity (rad/s), JOINT_NAMES order
    (:meth:`Coupling.state_of_joints`). Also writes the muscle states at t0 + dt
    into ``signals`` (len(SIGNALS), n), one row per signal
    (:meth:`MuscleSet.signals_into`), and the muscles' own states into ``states``
    (len(muscles.model_state_labels),; :meth:`MuscleSet.model_states_into`; None:
    into a scratch array). Where ``Coupling.compiled``, one compiled call with the
    arithmetic of :func:`muscle_exchange`: equal numbers.
    """
    if states is None:
        states = np.empty(len(muscles.model_state_labels))
    if coupling.path_terms is not None:
        _path_muscle_exchange(muscles, coupling, rows, t0, dt, joints, signals, states)
        return
    if coupling.compiled:
        e0, a, _, _ = coupling.muscle_terms(rows)
        code = _muscle_side_joints(muscles.state, muscles.table, muscles.pulse_width,
                                   muscles.intensity, muscles.frequency, muscles.out, e0, a,
                                   joints, coupling.body.free_joint_index, float(t0),
                                   float(dt), signals, states)
        if code:
            eps, deps = coupling.geometry.kinematics(*coupling.state_of_joints(joints))
            muscles.raise_step_error(code, t0, dt, eps[rows], deps[rows])
        return
    muscle_exchange(muscles, coupling, rows, t0, dt, *coupling.state_of_joints(joints))
    muscles.signals_into(signals)
    muscles.model_states_into(states)


def body_exchange(coupling: Coupling, q: np.ndarray, v: np.ndarray, forces: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Body side of one exchange step: (q, v) and muscle forces at t0 -> (q, v) at t0 + dt.

    forces (n_muscles,), N, in the scenario's muscle order. Also returns the
    muscle torques (N m) applied over the step on the free and the held joints:
    a held joint does not move, its torque is still reported (isometric case).
    Compiled in one call where ``Coupling.compiled`` or on path geometry.
    """
    if coupling.path_terms is not None:
        return _path_body_exchange(coupling, q, v, forces)
    if coupling.compiled:
        r_free_t, r_held_t, hinge_params, dt, substeps, rk4 = coupling.body_terms
        q_new, v_new, tau_free, tau_held, err = _body_side(
            forces, r_free_t, r_held_t, q, v, hinge_params, dt, substeps, rk4)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')
        return q_new, v_new, tau_free, tau_held
    tau_free, tau_held = coupling.geometry.torques(forces)
    q_new, v_new = coupling.body.step(q, v, tau_free)
    return q_new, v_new, tau_free, tau_held


def body_exchange_joints(coupling: Coupling, q: np.ndarray, v: np.ndarray, forces: np.ndarray,
                         tau_free: np.ndarray, tau_held: np.ndarray, joints: np.ndarray) -> None:
    """:func:`body_exchange` in place, also writing the 36-joint state into ``joints``.

    q, v get the state at t0 + dt, tau_free, tau_held the muscle torques (N m)
    applied over the step; ``joints`` (3, 36) the positions, velocities and
    torques of every joint, as :meth:`fes_sim.body.dynamics.Body.joint_state_into`
    (what the body node publishes). One compiled call where ``Coupling.compiled``,
    with the arithmetic of :func:`body_exchange`: equal numbers. On an error
    (ValueError) nothing has changed.
    """
    if coupling.path_fused:
        ints, floats, _, free, held, posture, _, _ = coupling.path_terms
        cfg = coupling.body.config
        err = _path_body_side_joints(np.ascontiguousarray(forces, dtype=float), ints, floats,
                                     free, held, posture, q, v, tau_free, tau_held,
                                     coupling.body.hinge_parameters, cfg.dt_s, cfg.substeps,
                                     cfg.integrator == Integrator.RK4, joints)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')
        return
    if coupling.compiled:
        r_free_t, r_held_t, hinge_params, dt, substeps, rk4 = coupling.body_terms
        free, held, posture = coupling.joint_terms
        err = _body_side_joints(forces, r_free_t, r_held_t, q, v, tau_free, tau_held,
                                hinge_params, dt, substeps, rk4, free, held, posture, joints)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')
        return
    q_new, v_new, tf_new, th_new = body_exchange(coupling, q, v, forces)
    q[:], v[:], tau_free[:], tau_held[:] = q_new, v_new, tf_new, th_new
    coupling.body.joint_state_into(q, v, tau_free, tau_held, joints)


@dataclass
class Result:
    """Every signal of a run, sampled at each exchange step boundary (n_steps + 1 rows).

    ``effort`` at t_k+1 is the muscle torque applied over the step ending there
    (from the muscle forces at t_k), as the body node stamps it; at t_0 it is
    the torque of the initial forces.
    """

    scenario: Scenario
    t: np.ndarray                  # (n+1,) s
    joint_names: tuple[str, ...]   # the 36 joints, JOINT_NAMES order
    position: np.ndarray           # (n+1, 36) rad
    velocity: np.ndarray           # (n+1, 36) rad/s
    effort: np.ndarray             # (n+1, 36) N m, muscle torque
    muscle_names: tuple[str, ...]
    muscle: dict[str, np.ndarray]  # signal -> (n+1, n_muscles), see wire.fields, and
    #                                'fatigue' (1): fraction of the rested maximal force left
    stimulation: dict[str, np.ndarray]  # pulse_width / intensity / frequency (n+1, n_muscles)
    wall_time_s: float
    # Every muscle's own states (kernel.model_state_labels): (muscle, state, unit)
    # per column of model_states (n+1, n_labels).
    model_state_labels: tuple[tuple[str, str, str], ...] = ()
    model_states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def joint(self, name: str) -> np.ndarray:
        """Position (rad) of one joint against t."""
        return self.position[:, self.joint_names.index(name)]

    def torque(self, name: str) -> np.ndarray:
        """Muscle torque on one joint against t (N m)."""
        return self.effort[:, self.joint_names.index(name)]

    def signal(self, muscle: str, name: str) -> np.ndarray:
        """One muscle signal against t (units as in fes_sim_msgs/MuscleStates; 'fatigue' 1)."""
        return self.muscle[name][:, self.muscle_names.index(muscle)]

    def model_state(self, muscle: str, name: str) -> tuple[np.ndarray, str]:
        """One of a muscle's own states against t, and its unit ('right_quadriceps', 'c_n')."""
        for column, (m, state, unit) in enumerate(self.model_state_labels):
            if m == muscle and state == name:
                return self.model_states[:, column], unit
        known = [s for m, s, _ in self.model_state_labels if m == muscle]
        raise ValueError(f'result: muscle {muscle!r} has no model state {name!r}; '
                         f'its states: {known}')

    @property
    def realtime_factor(self) -> float:
        return float(self.t[-1] / self.wall_time_s) if self.wall_time_s > 0 else float('inf')


class Engine:
    """A scenario's muscles, body and stimulation, advanced together step by step."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.coupling = Coupling(scenario)
        self.body = self.coupling.body
        self.dt = scenario.step_s
        self.schedule = Schedule(scenario.stimulation)
        self.q, self.v = self.body.initial_state()
        self.muscles = self.coupling.new_muscles()
        self.rows = self.coupling.all_rows
        self.tau_free, self.tau_held = self.coupling.geometry.torques(self.muscles.force)
        self.k = 0

    def step(self) -> None:
        """One exchange step, from t_k to t_k+1 (module docstring)."""
        t0 = self.k * self.dt
        due = self.schedule.due(t0)
        if due:
            apply_settings(self.muscles, due)
        forces = self.muscles.force.copy()          # muscle output at t_k
        muscle_exchange(self.muscles, self.coupling, self.rows, t0, self.dt, self.q, self.v)
        self.q, self.v, self.tau_free, self.tau_held = body_exchange(self.coupling, self.q,
                                                                     self.v, forces)
        self.k += 1


@njit(cache=True, nogil=True, inline='always')
def _apply_events(k, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw, amp, freq):
    """Hold every setting due at step k (the schedule as arrays, from ``ev_next`` on).

    Returns the index of the next event not yet applied.
    """
    while ev_next < ev_step.shape[0] and ev_step[ev_next] <= k:
        row = ev_row[ev_next]
        pw[row] = ev_pw[ev_next]
        amp[row] = ev_amp[ev_next]
        freq[row] = ev_freq[ev_next]
        ev_next += 1
    return ev_next


@njit(cache=True, nogil=True, inline='always')
def _log_step(row, q, v, tau_free, tau_held, state, out, q_log, v_log, tf_log, th_log,
              state_log, out_log):
    """Write the state after a step into row ``row`` of the run's logs."""
    q_log[row] = q
    v_log[row] = v
    tf_log[row] = tau_free
    th_log[row] = tau_held
    state_log[row] = state
    out_log[row] = out


@njit(cache=True, nogil=True)
def fused_steps(k_start, k_stop, dt, state, table, pw, amp, freq, out, q, v, e0, a,
                r_free_t, r_held_t, hinge_params, substeps, rk4, ev_step, ev_row, ev_pw,
                ev_amp, ev_freq, ev_next, q_log, v_log, tf_log, th_log, state_log, out_log,
                log=True):
    """Run steps k_start..k_stop-1 of :meth:`Engine.step` in one compiled loop.

    The same compiled sides as :func:`muscle_exchange` and :func:`body_exchange`
    in the same order, so the numbers equal the step-by-step path (and the
    nodes) exactly; only the Python call overhead between steps is gone.
    The schedule (ev_*: :func:`_event_arrays`; empty: the stimulation held in
    pw, amp, freq) is applied from event ev_next on; the state after step k
    goes into row k + 1 of the logs if ``log`` (else they are not touched).
    Returns (steps done, muscle error code, body error code, next event, q, v).
    """
    for k in range(k_start, k_stop):
        ev_next = _apply_events(k, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw, amp,
                                freq)
        forces = out[:, kernel.OUT_FORCE].copy()
        code = _muscle_side(state, table, pw, amp, freq, out, e0, a, q, v, 0, 0, k * dt, dt)
        if code != 0:
            return k, code, 0, ev_next, q, v
        q, v, tau_free, tau_held, err = _body_side(forces, r_free_t, r_held_t, q, v,
                                                   hinge_params, dt, substeps, rk4)
        if err != 0:
            return k, 0, err, ev_next, q, v
        if log:
            _log_step(k + 1, q, v, tau_free, tau_held, state, out, q_log, v_log, tf_log, th_log,
                      state_log, out_log)
    return k_stop, 0, 0, ev_next, q, v


@njit(cache=True, nogil=True)
def fused_path_steps(k_start, k_stop, dt, state, table, pw, amp, freq, out, q, v, ints, floats,
                     l0, rows, free, held, posture, moving_joints, moving_muscles, fixed_muscles,
                     hinge_params, substeps, rk4, ev_step, ev_row, ev_pw, ev_amp, ev_freq,
                     ev_next, q_log, v_log, tf_log, th_log, state_log, out_log, log=True):
    """Run :func:`fused_steps` on path geometry.

    The arithmetic of the compiled path sides of :func:`muscle_exchange` and
    :func:`body_exchange` in the same order (equal numbers), with the paths
    evaluated once per step for both (both sides read them at q_k). The joint
    frames and muscle paths that no free joint moves (``moving_parts``:
    moving_joints, moving_muscles, fixed_muscles) are computed once per
    chunk, the others each step: the same numbers, as the held joints keep
    their angles. Returns (steps done, muscle error code, body error code,
    next event, q, v).
    """
    n_all = l0.shape[0]
    a = unpack(ints, floats)
    # Work arrays, allocated once for the chunk (the step writes every entry it reads).
    work = path_work(a.j_q.shape[0])
    position = posture.copy()
    velocity = np.zeros(posture.shape[0])
    eps_all = np.empty(n_all)
    deps_all = np.empty(n_all)
    lengths = np.empty(n_all)
    rates = np.empty(n_all)
    arms = np.zeros((n_all, posture.shape[0]))
    eps = np.empty(rows.shape[0])
    deps = np.empty(rows.shape[0])
    forces = np.empty(out.shape[0])
    tau_free = np.empty(free.shape[0])
    tau_held = np.empty(held.shape[0])
    for j in range(free.shape[0]):
        position[free[j]] = q[j]
        velocity[free[j]] = v[j]
    fixed_status = path_kinematics_into(position, velocity, a, np.arange(a.j_q.shape[0]),
                                        fixed_muscles, work, lengths, rates, arms)
    for k in range(k_start, k_stop):
        ev_next = _apply_events(k, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw, amp,
                                freq)
        forces[:] = out[:, kernel.OUT_FORCE]
        for j in range(free.shape[0]):
            position[free[j]] = q[j]
            velocity[free[j]] = v[j]
        status = fixed_status | path_kinematics_into(position, velocity, a, moving_joints,
                                                     moving_muscles, work, lengths, rates, arms)
        strains_of_lengths(l0, lengths, rates, eps_all, deps_all)
        if status != 0:
            eps_all[:] = np.nan
        for i in range(rows.shape[0]):
            eps[i] = eps_all[rows[i]]
            deps[i] = deps_all[rows[i]]
        code = kernel.step(state, table, pw, amp, freq, eps, deps, k * dt, dt, out)
        if code != 0:
            return k, code, 0, ev_next, q, v
        if status != 0:
            tau_free[:] = np.nan
            tau_held[:] = np.nan
        else:
            arm_torques(arms, forces, free, held, tau_free, tau_held)
        q, v, err = hinge_step(q, v, tau_free, hinge_params, dt, substeps, rk4)
        if err != 0:
            return k, 0, err, ev_next, q, v
        if log:
            _log_step(k + 1, q, v, tau_free, tau_held, state, out, q_log, v_log, tf_log, th_log,
                      state_log, out_log)
    return k_stop, 0, 0, ev_next, q, v


def _event_arrays(engine: 'Engine') -> tuple[np.ndarray, ...]:
    """Return the schedule as arrays: step index of each setting, row, values."""
    dt = engine.dt
    events = engine.schedule.events
    steps = np.empty(len(events), dtype=np.int64)
    for i, e in enumerate(events):
        k = max(0, int(np.ceil((e.time - STIMULATION_TIME_TOL) / dt)))
        # The exact rule of Schedule.due: applied at the first k with e.time <= k dt + tol.
        while k > 0 and e.time <= (k - 1) * dt + STIMULATION_TIME_TOL:
            k -= 1
        while e.time > k * dt + STIMULATION_TIME_TOL:
            k += 1
        steps[i] = k
    names = engine.muscles.names
    rows = np.array([names.index(e.channel) for e in events], dtype=np.int64)
    values = np.array([[e.pulse_width, e.intensity, e.frequency] for e in events]).reshape(-1, 3)
    return steps, rows, values[:, 0].copy(), values[:, 1].copy(), values[:, 2].copy()


def can_fuse(engine: 'Engine') -> bool:
    """Return whether the compiled loop applies.

    It does on fixed-base hinges with constant moment arms or path geometry.
    """
    return engine.coupling.compiled or engine.coupling.path_fused


def _run_chunks(engine: 'Engine', n: int, dt: float, report_every: int, start: float,
                progress: Optional[Callable[[float, float], None]],
                chunk: Callable[..., tuple]) -> None:
    """Run the steps of :func:`run` in compiled chunks of ``report_every`` steps.

    chunk(k0, k1, ev_next, q, v) runs steps k0..k1-1 in a compiled loop and returns
    (steps done, muscle error code, body error code, next event, q, v).
    """
    muscles = engine.muscles
    q, v = engine.q, engine.v
    ev_next = 0
    for k0 in range(0, n, report_every):
        k1 = min(n, k0 + report_every)
        done, code, err, ev_next, q, v = chunk(k0, k1, ev_next, q, v)
        if code:
            muscles.raise_step_error(code, done * dt, dt,
                                     *engine.coupling.geometry.kinematics(q, v))
        if err:
            raise ValueError(f'engine: body step failed at t = {done * dt:g} s '
                             '(non-finite state)')
        if progress is not None and k1 % report_every == 0:
            progress(k1 * dt, time.perf_counter() - start)
    engine.q, engine.v, engine.k = q, v, n


def _fused_chunk(engine: 'Engine', dt: float, logs: tuple) -> Callable[..., tuple]:
    """Return the chunk function of :func:`_run_chunks` for the engine's geometry.

    Path geometry runs :func:`fused_path_steps`, constant moment arms
    :func:`fused_steps`; logs: (q, v, tau_free, tau_held, states, outs).
    """
    muscles, body = engine.muscles, engine.body
    ev = _event_arrays(engine)
    cfg = body.config
    rk4 = cfg.integrator == Integrator.RK4
    stimulation = (muscles.state, muscles.table, muscles.pulse_width, muscles.intensity,
                   muscles.frequency, muscles.out)
    if engine.coupling.path_fused:
        ints, floats, l0, free, held, posture, _, _ = engine.coupling.path_terms
        rows = engine.coupling.path_rows(engine.rows)
        parts = engine.coupling.moving_parts()

        def path_chunk(k0: int, k1: int, ev_next: int, q: np.ndarray, v: np.ndarray) -> tuple:
            return fused_path_steps(k0, k1, dt, *stimulation, q, v, ints, floats, l0, rows,
                                    free, held, posture, *parts, body.hinge_parameters,
                                    cfg.substeps, rk4, *ev, ev_next, *logs)
        return path_chunk
    e0, a, r_free_t, r_held_t = engine.coupling.geometry.affine_terms()

    def arm_chunk(k0: int, k1: int, ev_next: int, q: np.ndarray, v: np.ndarray) -> tuple:
        return fused_steps(k0, k1, dt, *stimulation, q, v, e0, a, r_free_t, r_held_t,
                           body.hinge_parameters, cfg.substeps, rk4, *ev, ev_next, *logs)
    return arm_chunk


# A schedule of no event and logs never written: the stimulation held in the muscles.
_NO_EVENTS = (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0),
              np.empty(0), np.empty(0))
_NO_LOGS = (np.empty((1, 1)), np.empty((1, 1)), np.empty((1, 1)), np.empty((1, 1)),
            np.empty((1, 1, 1)), np.empty((1, 1, 1)))


def advance_held(coupling: Coupling, muscles: MuscleSet, k0: int, n: int, q: np.ndarray,
                 v: np.ndarray) -> tuple:
    """Run exchange steps k0..k0+n-1 in the compiled loop of :func:`run`, nothing logged.

    The stimulation is the setting held in ``muscles`` (all of the scenario's,
    in its order); the muscles advance in place. Needs :func:`can_fuse`.
    Returns (steps done, muscle error code, body error code, q, v): on an
    error, the state of the last step that succeeded.
    """
    body = coupling.body
    cfg = body.config
    dt = coupling.scenario.step_s
    rk4 = cfg.integrator == Integrator.RK4
    stimulation = (muscles.state, muscles.table, muscles.pulse_width, muscles.intensity,
                   muscles.frequency, muscles.out)
    if coupling.path_fused:
        ints, floats, l0, free, held, posture, _, _ = coupling.path_terms
        rows = coupling.path_rows(coupling.all_rows)
        done, code, err, _, q, v = fused_path_steps(
            k0, k0 + n, dt, *stimulation, q, v, ints, floats, l0, rows, free, held,
            posture, *coupling.moving_parts(), body.hinge_parameters, cfg.substeps, rk4,
            *_NO_EVENTS, 0, *_NO_LOGS, False)
    else:
        e0, a, r_free_t, r_held_t = coupling.geometry.affine_terms()
        done, code, err, _, q, v = fused_steps(
            k0, k0 + n, dt, *stimulation, q, v, e0, a, r_free_t, r_held_t,
            body.hinge_parameters, cfg.substeps, rk4, *_NO_EVENTS, 0, *_NO_LOGS, False)
    return done, code, err, q, v


def run(scenario: Scenario, duration_s: Optional[float] = None,
        progress: Optional[Callable[[float, float], None]] = None,
        fused: Optional[bool] = None) -> Result:
    """Run a scenario in process and return every signal.

    progress(t, wall) is called about every simulated second. fused: run the
    compiled loop (default: whenever :func:`can_fuse`), or step by step in Python
    (False); both give identical numbers.
    """
    engine = Engine(scenario)
    if fused is None:
        fused = can_fuse(engine)
    elif fused and not can_fuse(engine):
        raise ValueError('engine: this scenario cannot use the compiled loop (free flyer, '
                         'chained free joints or polynomial moment arms)')
    body = engine.body
    dt = scenario.step_s
    n = scenario.n_steps if duration_s is None else int(round(duration_s / dt))
    n_m = len(scenario.muscle_names)
    q_log = np.empty((n + 1, body.nq))
    v_log = np.empty((n + 1, body.nv))
    tau_free_log = np.empty((n + 1, body.n_free))
    tau_held_log = np.empty((n + 1, len(body.held_joint_names)))
    states = np.empty((n + 1, n_m, kernel.N_STATE))
    outs = np.empty((n + 1, n_m, kernel.N_OUT))
    muscles = engine.muscles
    q_log[0], v_log[0] = engine.q, engine.v
    tau_free_log[0], tau_held_log[0] = engine.tau_free, engine.tau_held
    states[0] = muscles.state
    outs[0] = muscles.out
    report_every = max(1, int(round(1.0 / dt)))
    start = time.perf_counter()
    if fused:
        _run_chunks(engine, n, dt, report_every, start, progress, _fused_chunk(
            engine, dt, (q_log, v_log, tau_free_log, tau_held_log, states, outs)))
    else:
        for k in range(n):
            engine.step()
            q_log[k + 1] = engine.q
            v_log[k + 1] = engine.v
            tau_free_log[k + 1] = engine.tau_free
            tau_held_log[k + 1] = engine.tau_held
            states[k + 1] = muscles.state
            outs[k + 1] = muscles.out
            if progress is not None and (k + 1) % report_every == 0:
                progress((k + 1) * dt, time.perf_counter() - start)
    wall = time.perf_counter() - start
    n_joints = len(JOINT_NAMES)
    position = np.tile(body.joint_positions(body.initial_state()[0]), (n + 1, 1))
    velocity = np.zeros((n + 1, n_joints))
    effort = np.zeros((n + 1, n_joints))
    base_q, base_v = body.nq - body.n_free, body.nv - body.n_free
    position[:, body.free_joint_index] = q_log[:, base_q:]
    velocity[:, body.free_joint_index] = v_log[:, base_v:]
    effort[:, body.free_joint_index] = tau_free_log
    effort[:, body.held_joint_index] = tau_held_log
    signals = {
        'u': outs[:, :, kernel.OUT_U], 'alpha': states[:, :, kernel.ALPHA],
        'k_c': states[:, :, kernel.K_C], 'f_c': states[:, :, kernel.F_C],
        'eps_c': states[:, :, kernel.EPS_C], 'eps': outs[:, :, kernel.OUT_EPS],
        'length': outs[:, :, kernel.OUT_LENGTH], 'force': outs[:, :, kernel.OUT_FORCE],
        'fatigue': outs[:, :, kernel.OUT_FATIGUE]}
    stimulation = {'pulse_width': states[:, :, kernel.PW], 'intensity': states[:, :, kernel.AMP],
                   'frequency': states[:, :, kernel.FREQ]}
    labels = tuple(muscles.model_state_labels)
    columns = [(row, column) for row in range(n_m)
               for _, _, column in kernel.model_states(int(muscles.table[row, kernel.P_FAMILY]))]
    model_states = np.empty((n + 1, len(columns)))
    for j, (row, column) in enumerate(columns):
        model_states[:, j] = states[:, row, column]
    return Result(scenario, np.arange(n + 1) * dt, JOINT_NAMES, position, velocity, effort,
                  scenario.muscle_names, signals, stimulation, wall, labels, model_states)
