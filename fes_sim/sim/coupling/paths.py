"""The coupling through muscle paths (``config/lower_limb.yaml``, :mod:`fes_sim.body.paths`).

Moment arms that depend on every joint angle: the muscle side evaluates the
paths at the joint state of t_k (all 36 angles and rates: eps, deps/dt,
:func:`path_muscle_side`), the body side the moment arms at its own q_k for
the torques tau = R(q_k)^T F_k (:func:`path_body_side`), both compiled;
:func:`fused_path_steps` runs both sides of many steps in one loop.
:class:`PathCoupling` on a body with compiled dynamics,
:class:`SteppedPathCoupling` on a body stepped from Python.
"""

from numba import njit
import numpy as np

from fes_sim.body.compiled_step import advance_body
from fes_sim.body.dynamics import Body, step_error_name
from fes_sim.body.paths.binding import BodyPaths
from fes_sim.body.paths.kernels import (arm_torques, path_joint_torques, path_kinematics_into,
                                        path_strains, path_work, strains_of_lengths, unpack)
from fes_sim.muscle import kernel
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling.base import CouplingBase, PythonBodySide, take_body_step
from fes_sim.sim.fused import apply_events, log_step, NO_EVENTS, NO_LOGS


@njit(cache=True, nogil=True)
def path_muscle_side(state, table, pw, amp, freq, out, ints, floats, l0, rows, position,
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
def path_muscle_side_joints(state, table, pw, amp, freq, out, ints, floats, l0, rows, joints,
                            t0, dt, signals, states):
    """Run :func:`path_muscle_side` on the 36-joint state; return the kernel's code.

    ``joints``: rows position, velocity. Then the published signals into
    ``signals`` and the muscles' own states into ``states`` (as
    :func:`fes_sim.sim.coupling.arms.arm_muscle_side_joints`).
    """
    code = path_muscle_side(state, table, pw, amp, freq, out, ints, floats, l0, rows,
                            np.ascontiguousarray(joints[0]), np.ascontiguousarray(joints[1]),
                            t0, dt)
    if code == 0:
        kernel.signals_into(state, out, signals)
        kernel.model_states_into(state, table, states)
    return code


@njit(cache=True, nogil=True)
def path_torques(forces, ints, floats, free, held, posture, q, base_q):
    """Return the muscle torques (N m) on the free and held joints at the body's q.

    Path moment arms at q (the held joints at the posture, rad); non-finite
    (nan) torques if the paths fail.
    """
    position = posture.copy()
    for j in range(free.shape[0]):
        position[free[j]] = q[base_q + j]
    tau_free = np.empty(free.shape[0])
    tau_held = np.empty(held.shape[0])
    if path_joint_torques(ints, floats, forces, position, free, held, tau_free, tau_held) != 0:
        tau_free[:] = np.nan
        tau_held[:] = np.nan
    return tau_free, tau_held


@njit(cache=True, nogil=True)
def path_body_side(forces, q, v, ints, floats, free, held, posture, base_q, step, params, dt,
                   substeps, rk4):
    """Advance the body compiled, path geometry.

    The joint torques at q, then the body's compiled step
    (:mod:`fes_sim.body.compiled_step`). Returns (q, v, tau_free, tau_held,
    error code).
    """
    tau_free, tau_held = path_torques(forces, ints, floats, free, held, posture, q, base_q)
    q_new, v_new, err = advance_body(step, q, v, tau_free, params, dt, substeps, rk4)
    return q_new, v_new, tau_free, tau_held, err


@njit(cache=True, nogil=True)
def path_body_side_joints(forces, q, v, tau_free, tau_held, joints, ints, floats, free, held,
                          posture, base_q, step, params, dt, substeps, rk4, base_v):
    """Run :func:`path_body_side` in place, then the 36-joint state into ``joints``.

    Returns the error code (0: ok; on an error nothing is changed).
    """
    q_new, v_new, tf_new, th_new, err = path_body_side(forces, q, v, ints, floats, free, held,
                                                       posture, base_q, step, params, dt,
                                                       substeps, rk4)
    return take_body_step(q_new, v_new, tf_new, th_new, err, q, v, tau_free, tau_held, base_q,
                          base_v, free, held, posture, joints)


@njit(cache=True, nogil=True)
def fused_path_steps(k_start, k_stop, dt, state, table, pw, amp, freq, out, q, v, ints, floats,
                     l0, rows, free, held, posture, base_q, base_v, moving_joints,
                     moving_muscles, fixed_muscles, step, params, substeps, rk4, ev_step,
                     ev_row, ev_pw, ev_amp, ev_freq, ev_next, q_log, v_log, tf_log, th_log,
                     state_log, out_log, log=True):
    """Run steps k_start..k_stop-1 of the engine in one compiled loop, path geometry.

    The arithmetic of :func:`path_muscle_side` and :func:`path_body_side` in
    the order of :meth:`fes_sim.sim.engine.Engine.step` (equal numbers), with
    the paths evaluated once per step for both (both sides read them at
    q_k). The joint frames and muscle paths that no free joint moves
    (``moving_parts``: moving_joints, moving_muscles, fixed_muscles) are
    computed once per chunk, the others each step: the same numbers, as the
    held joints keep their angles. The schedule (ev_*) and logs as in
    :mod:`fes_sim.sim.fused`. Returns (steps done, muscle error code, body
    error code, next event, q, v).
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
        position[free[j]] = q[base_q + j]
        velocity[free[j]] = v[base_v + j]
    fixed_status = path_kinematics_into(position, velocity, a, np.arange(a.j_q.shape[0]),
                                        fixed_muscles, work, lengths, rates, arms)
    for k in range(k_start, k_stop):
        ev_next = apply_events(k, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw, amp,
                               freq)
        forces[:] = out[:, kernel.OUT_FORCE]
        for j in range(free.shape[0]):
            position[free[j]] = q[base_q + j]
            velocity[free[j]] = v[base_v + j]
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
        q, v, err = advance_body(step, q, v, tau_free, params, dt, substeps, rk4)
        if err != 0:
            return k, 0, err, ev_next, q, v
        if log:
            log_step(k + 1, q, v, tau_free, tau_held, state, out, q_log, v_log, tf_log, th_log,
                     state_log, out_log)
    return k_stop, 0, 0, ev_next, q, v


class PathCoupling(CouplingBase):
    """Muscle paths on a body with compiled dynamics: every side compiled, fused.

    ``path_terms``: the fixed arguments of the compiled path functions
    (:class:`fes_sim.body.paths.BodyPaths`): (ints, floats, L0 (n_m,) m, free
    columns, held columns, posture (36,) rad, base_q, base_v).
    """

    fused = True

    def __init__(self, scenario: Scenario, body: Body, geometry: BodyPaths) -> None:
        super().__init__(scenario, body, geometry)
        self.path_terms: tuple = geometry.path_terms
        self._path_rows_cache: 'tuple | None' = None
        self._moving_parts: 'tuple | None' = None
        ints, floats, _, free, held, posture, base_q, base_v = self.path_terms
        # path_torques' arguments after the forces but q, fixed for the run.
        self._torque_terms = (ints, floats, free, held, posture)
        dynamics = self.dynamics
        if dynamics is not None:
            # path_body_side's arguments after the state, fixed for the run.
            self._body_terms = (ints, floats, free, held, posture, base_q, dynamics.step,
                                dynamics.params, dynamics.dt_s, dynamics.substeps,
                                dynamics.rk4)

    def moving_parts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`fes_sim.body.paths.BodyPaths.moving_parts` (computed once)."""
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

    def step_torques(self, forces: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Muscle torques (N m) on the free and the held joints at q (nan if the paths fail)."""
        return path_torques(np.ascontiguousarray(forces, dtype=float), *self._torque_terms, q,
                            self.base_q)

    def _muscle_side(self, muscles: MuscleSet, rows: np.ndarray, t0: float, dt: float,
                     joints: np.ndarray, signals: 'np.ndarray | None',
                     states: 'np.ndarray | None') -> None:
        """Muscle side from the 36-joint state ``joints`` (rows position, velocity).

        Also the signals at t0 + dt into ``signals`` and the muscles' own
        states into ``states`` if ``signals`` is given.
        """
        ints, floats, l0 = self.path_terms[:3]
        rows = self.path_rows(rows)
        if signals is None:
            code = path_muscle_side(muscles.state, muscles.table, muscles.pulse_width,
                                    muscles.intensity, muscles.frequency, muscles.out, ints,
                                    floats, l0, rows, joints[0], joints[1], float(t0),
                                    float(dt))
        else:
            code = path_muscle_side_joints(muscles.state, muscles.table, muscles.pulse_width,
                                           muscles.intensity, muscles.frequency, muscles.out,
                                           ints, floats, l0, rows, joints, float(t0),
                                           float(dt), signals,
                                           np.empty(len(muscles.model_state_labels))
                                           if states is None else states)
        if code:
            eps, deps = self.geometry.kinematics_of_joints(joints[0], joints[1])
            muscles.raise_step_error(code, t0, dt, eps[rows], deps[rows])

    def muscle_exchange(self, muscles: MuscleSet, rows: np.ndarray, t0: float, dt: float,
                        q: np.ndarray, v: np.ndarray) -> None:
        """Muscle side of one step (:class:`fes_sim.sim.coupling.protocol.Coupling`)."""
        position, velocity = self.geometry.joint_vectors(q, v)
        self._muscle_side(muscles, rows, t0, dt, np.stack([position, velocity]), None, None)

    def muscle_exchange_joints(self, muscles: MuscleSet, rows: np.ndarray, t0: float,
                               dt: float, joints: np.ndarray, signals: np.ndarray,
                               states: 'np.ndarray | None' = None) -> None:
        """Muscle side on the 36-joint state, in one compiled call."""
        self._muscle_side(muscles, rows, t0, dt, joints, signals, states)

    def body_exchange(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Body side of one step, in one compiled call."""
        q_new, v_new, tau_free, tau_held, err = path_body_side(
            np.ascontiguousarray(forces, dtype=float), q, v, *self._body_terms)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')
        return q_new, v_new, tau_free, tau_held

    def body_exchange_joints(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray,
                             tau_free: np.ndarray, tau_held: np.ndarray,
                             joints: np.ndarray) -> None:
        """Body side in place and the 36-joint state into ``joints``, in one compiled call."""
        err = path_body_side_joints(np.ascontiguousarray(forces, dtype=float), q, v, tau_free,
                                    tau_held, joints, *self._body_terms, self.base_v)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')

    def fused_steps(self, muscles: MuscleSet, rows: np.ndarray, k_start: int, k_stop: int,
                    q: np.ndarray, v: np.ndarray, events: tuple = NO_EVENTS, ev_next: int = 0,
                    logs: tuple = NO_LOGS, log: bool = False) -> tuple:
        """Run steps k_start..k_stop-1 in :func:`fused_path_steps` (the Protocol's fused_steps)."""
        ints, floats, l0, free, held, posture, base_q, base_v = self.path_terms
        dynamics = self.dynamics
        return fused_path_steps(k_start, k_stop, self.scenario.step_s, muscles.state,
                                muscles.table, muscles.pulse_width, muscles.intensity,
                                muscles.frequency, muscles.out, q, v, ints, floats, l0,
                                self.path_rows(rows), free, held, posture, base_q, base_v,
                                *self.moving_parts(), dynamics.step, dynamics.params,
                                dynamics.substeps, dynamics.rk4, *events, ev_next, *logs, log)


class SteppedPathCoupling(PythonBodySide, PathCoupling):
    """Muscle paths on a body stepped from Python: the muscle side and torques compiled."""
