"""The coupling through moment arms (``config/muscles.yaml``, :mod:`fes_sim.body.geometry`).

Constant moment arms (:class:`ArmCoupling`): the held joints fold into
constants, eps = e0 + A q_free, deps/dt = A v_free, tau_free = R_free^T F,
tau_held = R_held^T F, all compiled: the muscle side in one call
(:func:`arm_muscle_side`), the body side in one call with the body's
compiled step (:func:`arm_body_side`), both sides of many steps in one
loop (:func:`fused_arm_steps`). :class:`SteppedArmCoupling`: the same on a
body stepped from Python. Polynomial moment arms
(:class:`PolynomialArmCoupling`) evaluate per (muscle, joint) pair in
numpy, the body through :meth:`fes_sim.body.dynamics.Body.step`.
"""

from numba import njit
import numpy as np

from fes_sim.body.compiled_step import advance_body
from fes_sim.body.dynamics import Body, step_error_name
from fes_sim.body.geometry import affine_kinematics, BodyGeometry, matvec
from fes_sim.muscle import kernel
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling.base import CouplingBase, PythonBodySide, take_body_step
from fes_sim.sim.fused import apply_events, log_step, NO_EVENTS, NO_LOGS


@njit(cache=True, nogil=True)
def arm_muscle_side(state, table, pw, amp, freq, out, e0, a, q, v, base_q, base_v, t0, dt):
    """Advance the muscles compiled, constant moment arms; return the kernel's code.

    eps, deps/dt from (q, v), then the muscle kernel in place; 0 is ok.
    """
    eps, deps = affine_kinematics(e0, a, q, v, base_q, base_v)
    return kernel.step(state, table, pw, amp, freq, eps, deps, t0, dt, out)


@njit(cache=True, nogil=True)
def arm_body_side(forces, q, v, r_free_t, r_held_t, step, params, dt, substeps, rk4):
    """Advance the body compiled, constant moment arms.

    The joint torques of the forces, then the body's compiled step
    (:mod:`fes_sim.body.compiled_step`). Returns (q, v, tau_free, tau_held,
    error code).
    """
    tau_free = matvec(r_free_t, forces)
    tau_held = matvec(r_held_t, forces)
    q_new, v_new, err = advance_body(step, q, v, tau_free, params, dt, substeps, rk4)
    return q_new, v_new, tau_free, tau_held, err


@njit(cache=True, nogil=True)
def arm_muscle_side_joints(state, table, pw, amp, freq, out, e0, a, joints, free, t0, dt,
                           signals, states):
    """Run :func:`arm_muscle_side` on the 36-joint state; return the kernel's error code.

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
    code = arm_muscle_side(state, table, pw, amp, freq, out, e0, a, q, v, 0, 0, t0, dt)
    if code == 0:
        kernel.signals_into(state, out, signals)
        kernel.model_states_into(state, table, states)
    return code


@njit(cache=True, nogil=True)
def arm_body_side_joints(forces, q, v, tau_free, tau_held, joints, r_free_t, r_held_t, step,
                         params, dt, substeps, rk4, base_q, base_v, free, held, posture):
    """Run :func:`arm_body_side` in place; return the error code (0: ok).

    q, v, tau_free, tau_held get the new values (a returned array would cost a
    Python object each), then the 36-joint state goes into ``joints`` (as
    :meth:`fes_sim.body.dynamics.Body.joint_state_into`). On an error nothing
    is changed.
    """
    q_new, v_new, tf_new, th_new, err = arm_body_side(forces, q, v, r_free_t, r_held_t, step,
                                                      params, dt, substeps, rk4)
    return take_body_step(q_new, v_new, tf_new, th_new, err, q, v, tau_free, tau_held, base_q,
                          base_v, free, held, posture, joints)


@njit(cache=True, nogil=True)
def fused_arm_steps(k_start, k_stop, dt, state, table, pw, amp, freq, out, q, v, e0, a, base_q,
                    base_v, r_free_t, r_held_t, step, params, substeps, rk4, ev_step, ev_row,
                    ev_pw, ev_amp, ev_freq, ev_next, q_log, v_log, tf_log, th_log, state_log,
                    out_log, log=True):
    """Run steps k_start..k_stop-1 of the engine in one compiled loop, constant moment arms.

    :func:`arm_muscle_side` and :func:`arm_body_side` in the order of
    :meth:`fes_sim.sim.engine.Engine.step` (the numbers of the step-by-step
    engine and of the nodes); the schedule (ev_*) and logs as in
    :mod:`fes_sim.sim.fused`. Returns (steps done, muscle error code, body
    error code, next event, q, v).
    """
    for k in range(k_start, k_stop):
        ev_next = apply_events(k, ev_step, ev_row, ev_pw, ev_amp, ev_freq, ev_next, pw, amp,
                               freq)
        forces = out[:, kernel.OUT_FORCE].copy()
        code = arm_muscle_side(state, table, pw, amp, freq, out, e0, a, q, v, base_q, base_v,
                               k * dt, dt)
        if code != 0:
            return k, code, 0, ev_next, q, v
        q, v, tau_free, tau_held, err = arm_body_side(forces, q, v, r_free_t, r_held_t, step,
                                                      params, dt, substeps, rk4)
        if err != 0:
            return k, 0, err, ev_next, q, v
        if log:
            log_step(k + 1, q, v, tau_free, tau_held, state, out, q_log, v_log, tf_log, th_log,
                     state_log, out_log)
    return k_stop, 0, 0, ev_next, q, v


class ArmCoupling(CouplingBase):
    """Constant moment arms on a body with compiled dynamics: every side compiled, fused.

    The compiled functions of the module docstring; the body's step is
    ``body.compiled_dynamics``.
    """

    fused = True

    def __init__(self, scenario: Scenario, body: Body, geometry: BodyGeometry) -> None:
        super().__init__(scenario, body, geometry)
        self._e0, self._a, self._r_free_t, self._r_held_t = geometry.affine_terms()
        self._rows_cache: 'tuple | None' = None
        dynamics = self.dynamics
        if dynamics is not None:
            # arm_body_side's arguments after the state, fixed for the run.
            self._body_terms = (self._r_free_t, self._r_held_t, dynamics.step, dynamics.params,
                                dynamics.dt_s, dynamics.substeps, dynamics.rk4)
            self._joint_terms = (self.base_q, self.base_v) + self.joint_terms

    def muscle_terms(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e0, A) of the compiled kinematics for the muscles ``rows``.

        The rows of the scenario's e0 and A, so each muscle's eps and deps/dt
        are the same sums as for all muscles at once. Cached for the last rows
        object asked for (each caller keeps its own).
        """
        cached = self._rows_cache
        if cached is None or cached[0] is not rows:
            cached = (rows, (np.ascontiguousarray(self._e0[rows]),
                             np.ascontiguousarray(self._a[rows])))
            self._rows_cache = cached
        return cached[1]

    def step_torques(self, forces: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Muscle torques (N m) on the free and the held joints (any q: constant arms)."""
        return matvec(self._r_free_t, forces), matvec(self._r_held_t, forces)

    def muscle_exchange(self, muscles: MuscleSet, rows: np.ndarray, t0: float, dt: float,
                        q: np.ndarray, v: np.ndarray) -> None:
        """Muscle side of one step (:class:`fes_sim.sim.coupling.protocol.Coupling`)."""
        e0, a = self.muscle_terms(rows)
        code = arm_muscle_side(muscles.state, muscles.table, muscles.pulse_width,
                               muscles.intensity, muscles.frequency, muscles.out, e0, a, q, v,
                               self.base_q, self.base_v, float(t0), float(dt))
        if code:
            self.raise_muscle_error(muscles, code, rows, t0, dt, q, v)

    def muscle_exchange_joints(self, muscles: MuscleSet, rows: np.ndarray, t0: float,
                               dt: float, joints: np.ndarray, signals: np.ndarray,
                               states: 'np.ndarray | None' = None) -> None:
        """Muscle side on the 36-joint state, in one compiled call."""
        if states is None:
            states = np.empty(len(muscles.model_state_labels))
        e0, a = self.muscle_terms(rows)
        code = arm_muscle_side_joints(muscles.state, muscles.table, muscles.pulse_width,
                                      muscles.intensity, muscles.frequency, muscles.out, e0, a,
                                      joints, self.body.free_joint_index, float(t0), float(dt),
                                      signals, states)
        if code:
            self.raise_muscle_error(muscles, code, rows, t0, dt, *self.state_of_joints(joints))

    def body_exchange(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Body side of one step, in one compiled call."""
        q_new, v_new, tau_free, tau_held, err = arm_body_side(forces, q, v, *self._body_terms)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')
        return q_new, v_new, tau_free, tau_held

    def body_exchange_joints(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray,
                             tau_free: np.ndarray, tau_held: np.ndarray,
                             joints: np.ndarray) -> None:
        """Body side in place and the 36-joint state into ``joints``, in one compiled call."""
        err = arm_body_side_joints(forces, q, v, tau_free, tau_held, joints, *self._body_terms,
                                   *self._joint_terms)
        if err:
            raise ValueError(f'body step: {step_error_name(err)} is not finite')

    def fused_steps(self, muscles: MuscleSet, rows: np.ndarray, k_start: int, k_stop: int,
                    q: np.ndarray, v: np.ndarray, events: tuple = NO_EVENTS, ev_next: int = 0,
                    logs: tuple = NO_LOGS, log: bool = False) -> tuple:
        """Run steps k_start..k_stop-1 in :func:`fused_arm_steps` (the Protocol's fused_steps)."""
        dynamics = self.dynamics
        e0, a = self.muscle_terms(rows)
        return fused_arm_steps(k_start, k_stop, self.scenario.step_s, muscles.state,
                               muscles.table, muscles.pulse_width, muscles.intensity,
                               muscles.frequency, muscles.out, q, v, e0, a, self.base_q,
                               self.base_v, self._r_free_t, self._r_held_t, dynamics.step,
                               dynamics.params, dynamics.substeps, dynamics.rk4, *events,
                               ev_next, *logs, log)


class SteppedArmCoupling(PythonBodySide, ArmCoupling):
    """Constant moment arms on a body stepped from Python: the muscle side compiled."""


class PolynomialArmCoupling(PythonBodySide, CouplingBase):
    """Polynomial moment arms: both sides in numpy, the body through Body.step."""

    def step_torques(self, forces: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Muscle torques (N m) on the free and the held joints at the moment arms of q."""
        return self.geometry.torques(forces, q)

    def muscle_exchange(self, muscles: MuscleSet, rows: np.ndarray, t0: float, dt: float,
                        q: np.ndarray, v: np.ndarray) -> None:
        """Muscle side of one step (:class:`fes_sim.sim.coupling.protocol.Coupling`)."""
        eps, deps = self.geometry.kinematics(q, v)
        muscles.step(t0, dt, eps[rows], deps[rows])

    def muscle_exchange_joints(self, muscles: MuscleSet, rows: np.ndarray, t0: float,
                               dt: float, joints: np.ndarray, signals: np.ndarray,
                               states: 'np.ndarray | None' = None) -> None:
        """Muscle side on the 36-joint state, then its signals and states."""
        self.muscle_exchange(muscles, rows, t0, dt, *self.state_of_joints(joints))
        muscles.signals_into(signals)
        if states is not None:
            muscles.model_states_into(states)
