"""A scenario advanced one control period at a time, the stimulation set from outside.

:class:`ControlStepper` holds what :class:`fes_sim.sim.engine.Engine` holds (the
coupling, the muscles, the body state q, v) and advances it by a whole control
period per call. Where the scenario has constant moment arms and independent
hinges (``Coupling.compiled``), the period runs in one compiled loop,
:func:`advance_compiled`, made of the same compiled pieces as the engine's
:func:`~fes_sim.sim.engine.muscle_exchange` and
:func:`~fes_sim.sim.engine.body_exchange` in the same order; on path geometry
with independent hinges (``Coupling.path_fused``, lower_limb.yaml) in
:func:`advance_path_compiled`, the paths evaluated once per step for both sides
as the engine's own compiled loop does. Either way the numbers equal
:meth:`Engine.step` exactly (test/unit/test_gym_stepping.py); any other
scenario steps through those two public functions.
"""

from typing import Sequence

from numba import njit
import numpy as np

from fes_sim.body.dynamics import hinge_step, Integrator
from fes_sim.body.geometry import affine_kinematics, matvec
from fes_sim.body.paths import arm_torques, path_strains
from fes_sim.muscle import kernel
from fes_sim.muscle.family import FamilyParams
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.engine import body_exchange, Coupling, muscle_exchange


@njit(cache=True, nogil=True)
def advance_compiled(k0, n, dt, state, table, pw, amp, freq, out, q, v, e0, a, r_free_t,
                     hinge_params, substeps, rk4):
    """Exchange steps k0..k0+n-1 (module docstring) with q, v and the muscles in place.

    Per step: the forces at t_k, the muscles advanced with the joint state at t_k,
    the body advanced with the forces' torques. Returns (steps done, muscle error
    code, body error code); on an error the step that failed changed nothing.
    """
    n_m = out.shape[0]
    forces = np.empty(n_m)
    for k in range(k0, k0 + n):
        for i in range(n_m):
            forces[i] = out[i, kernel.OUT_FORCE]
        eps, deps = affine_kinematics(e0, a, q, v, 0, 0)
        code = kernel.step(state, table, pw, amp, freq, eps, deps, k * dt, dt, out)
        if code != 0:
            return k, code, 0
        tau = matvec(r_free_t, forces)
        q_new, v_new, err = hinge_step(q, v, tau, hinge_params, dt, substeps, rk4)
        if err != 0:
            return k, 0, err
        q[:] = q_new
        v[:] = v_new
    return k0 + n, 0, 0


@njit(cache=True, nogil=True)
def advance_path_compiled(k0, n, dt, state, table, pw, amp, freq, out, q, v, ints, floats, l0,
                          rows, free, held, posture, hinge_params, substeps, rk4):
    """Run :func:`advance_compiled` on path geometry.

    free: the free joints (of the 36), held: the held ones at ``posture``; rows:
    the muscles' places in the paths' list. Returns (steps done, muscle error code,
    body error code).
    """
    n_all = l0.shape[0]
    n_m = rows.shape[0]
    position = posture.copy()
    velocity = np.zeros(posture.shape[0])
    eps_all = np.empty(n_all)
    deps_all = np.empty(n_all)
    arms = np.zeros((n_all, posture.shape[0]))
    eps = np.empty(n_m)
    deps = np.empty(n_m)
    forces = np.empty(n_m)
    tau_free = np.empty(free.shape[0])
    tau_held = np.empty(held.shape[0])
    for k in range(k0, k0 + n):
        for i in range(n_m):
            forces[i] = out[i, kernel.OUT_FORCE]
        for j in range(free.shape[0]):
            position[free[j]] = q[j]
            velocity[free[j]] = v[j]
        status = path_strains(ints, floats, l0, position, velocity, eps_all, deps_all, arms)
        if status != 0:
            eps_all[:] = np.nan
        for i in range(n_m):
            eps[i] = eps_all[rows[i]]
            deps[i] = deps_all[rows[i]]
        code = kernel.step(state, table, pw, amp, freq, eps, deps, k * dt, dt, out)
        if code != 0:
            return k, code, 0
        if status != 0:
            tau_free[:] = np.nan
        else:
            arm_torques(arms, forces, free, held, tau_free, tau_held)
        q_new, v_new, err = hinge_step(q, v, tau_free, hinge_params, dt, substeps, rk4)
        if err != 0:
            return k, 0, err
        q[:] = q_new
        v[:] = v_new
    return k0 + n, 0, 0


class ControlStepper:
    """A scenario's muscles and body, advanced by whole control periods.

    The stimulation is whatever is in ``muscles.pulse_width``, ``intensity``,
    ``frequency`` (s, A, Hz per muscle, scenario order); the scenario's own
    ``stimulation`` protocol is not applied. q, v: the body's state (rad, rad/s).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.coupling = Coupling(scenario)
        self.body = self.coupling.body
        self.dt = scenario.step_s
        self.rows = np.arange(len(scenario.muscle_names))
        self.compiled = self.coupling.compiled
        self.path_compiled = self.coupling.path_fused
        cfg = self.body.config
        self._substeps = cfg.substeps
        self._rk4 = cfg.integrator == Integrator.RK4
        self.muscles = self.coupling.new_muscles()
        self.q, self.v = self.body.initial_state()
        self.k = 0
        if self.compiled:
            e0, a, r_free_t, _ = self.coupling.geometry.affine_terms()
            self._arms = (np.ascontiguousarray(e0), np.ascontiguousarray(a),
                          np.ascontiguousarray(r_free_t))
        if self.path_compiled:
            ints, floats, l0, free, held, posture, _, _ = self.coupling.path_terms
            self._paths = (ints, floats, l0, self.coupling.path_rows(self.rows), free, held,
                           posture)

    def reset(self, params: 'Sequence[FamilyParams] | None' = None) -> None:
        """Back to t = 0: the initial posture at rest, muscles relaxed and rested.

        params: new parameters of every muscle (scenario order; e.g. a randomised
        subject), else the current ones.
        """
        q, v = self.body.initial_state()
        self.q = np.ascontiguousarray(q, dtype=float)
        self.v = np.ascontiguousarray(v, dtype=float)
        self.k = 0
        if params is None:
            eps, _ = self.coupling.geometry.kinematics(self.q, self.v)
            self.muscles.reset(eps)
        else:
            eps, _ = self.coupling.geometry.kinematics(self.q, self.v)
            self.muscles = MuscleSet(self.scenario.muscle_names, list(params), eps=eps)

    def advance(self, n: int) -> None:
        """Run n exchange steps from the current one under the held stimulation.

        ValueError (naming the muscle input or the body state) if a step fails;
        the state is then that of the last step that succeeded.
        """
        muscles = self.muscles
        if self.compiled or self.path_compiled:
            stimulation = (muscles.state, muscles.table, muscles.pulse_width,
                           muscles.intensity, muscles.frequency, muscles.out, self.q, self.v)
            if self.compiled:
                done, code, err = advance_compiled(
                    self.k, n, self.dt, *stimulation, *self._arms, self.body.hinge_parameters,
                    self._substeps, self._rk4)
            else:
                done, code, err = advance_path_compiled(
                    self.k, n, self.dt, *stimulation, *self._paths,
                    self.body.hinge_parameters, self._substeps, self._rk4)
            self.k = done
            if code:
                muscles.raise_step_error(code, done * self.dt, self.dt,
                                         *self.coupling.geometry.kinematics(self.q, self.v))
            if err:
                raise ValueError(f'body step failed at t = {done * self.dt:g} s '
                                 '(non-finite state)')
            return
        for _ in range(n):
            forces = muscles.force.copy()
            muscle_exchange(muscles, self.coupling, self.rows, self.k * self.dt, self.dt,
                            self.q, self.v)
            self.q, self.v, _, _ = body_exchange(self.coupling, self.q, self.v, forces)
            self.k += 1

    @property
    def time_s(self) -> float:
        """Simulated time now (s)."""
        return self.k * self.dt
