"""What every coupling shares: the set-up, and the body side of a body stepped from Python.

:class:`CouplingBase` holds the scenario, its body, the muscle geometry
bound to it and the index arrays both sides use. :class:`PythonBodySide`
is the body side of a coupling whose body has no compiled dynamics
(``body.compiled`` false: ``pinocchio.aba`` from Python): the coupling's
compiled torques, then :meth:`fes_sim.body.dynamics.Body.step` from Python;
no fused loop. :func:`take_body_step` is the compiled tail of every
compiled ``*_body_side_joints``.
"""

from typing import Any, Callable, Sequence

from numba import njit
import numpy as np

from fes_sim.body.dynamics import Body, joint_state_into_compiled
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario


class CouplingBase:
    """The scenario, its body and bound geometry, and the index arrays of both sides.

    ``fused``: whether the subclass has a fused loop; ``dynamics``: the body's
    compiled dynamics (None: stepped from Python); ``base_q``, ``base_v``: the
    entries of q, v before the free joints; ``joint_terms``: the free and held
    joints' columns in the 36-joint state and the held posture (rad).
    """

    fused = False

    def __init__(self, scenario: Scenario, body: Body, geometry: Any) -> None:
        self.scenario = scenario
        self.body = body
        self.geometry = geometry
        self.free_joint_names = body.free_joint_names
        self.held_joint_names = body.held_joint_names
        self.dynamics = body.compiled_dynamics
        # Every muscle of the scenario, in its order (the rows of a MuscleSet of all of them).
        self.all_rows = np.arange(len(scenario.muscle_names))
        self._q0, self._v0 = body.initial_state()
        self.base_q = body.nq - body.n_free
        self.base_v = body.nv - body.n_free
        self._free_index = body.free_joint_index
        self.joint_terms = (body.free_joint_index, body.held_joint_index,
                            body.joint_positions(self._q0))

    def state_of_joints(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the body's (q, v) of the 36-joint state ``joints`` (new arrays).

        ``joints``: rows position (rad) and velocity (rad/s), JOINT_NAMES order;
        the base (if any) at its initial pose. What the muscles need of a joint
        state: their kinematics read only the free joints.
        """
        position, velocity = joints[0], joints[1]
        if self.base_q == 0 and self.base_v == 0:
            return position[self._free_index], velocity[self._free_index]
        q = self._q0.copy()
        v = self._v0.copy()
        q[self.base_q:] = position[self._free_index]
        v[self.base_v:] = velocity[self._free_index]
        return q, v

    def new_muscles(self, names: 'Sequence[str] | None' = None) -> MuscleSet:
        """Relaxed muscles (all of the scenario's, or ``names``) at the initial posture."""
        names = list(self.scenario.muscle_names if names is None else names)
        q, v = self.body.initial_state()
        eps, _ = self.geometry.kinematics(q, v)
        rows = [self.scenario.muscle_names.index(n) for n in names]
        return MuscleSet(names, [self.scenario.muscle_params[r] for r in rows],
                         eps=eps[rows])

    def raise_muscle_error(self, muscles: MuscleSet, code: int, rows: np.ndarray, t0: float,
                           dt: float, q: np.ndarray, v: np.ndarray) -> None:
        """Raise the ValueError of a failed compiled muscle side (``code``) at (q, v)."""
        eps, deps = self.geometry.kinematics(q, v)
        muscles.raise_step_error(code, t0, dt, eps[rows], deps[rows])


class PythonBodySide:
    """The body side through :meth:`Body.step` from Python, after the coupling's torques.

    For a body without compiled dynamics (``pinocchio.aba``); mixed in before
    a coupling class, whose ``step_torques(forces, q)`` gives the torques
    (N m) on the free and the held joints at q (non-finite if they fail).
    No fused loop.
    """

    fused = False
    body: Body
    step_torques: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

    def body_exchange(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Body side of one step (:class:`fes_sim.sim.coupling.protocol.Coupling`)."""
        tau_free, tau_held = self.step_torques(forces, q)
        q_new, v_new = self.body.step(q, v, tau_free)
        return q_new, v_new, tau_free, tau_held

    def body_exchange_joints(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray,
                             tau_free: np.ndarray, tau_held: np.ndarray,
                             joints: np.ndarray) -> None:
        """:meth:`body_exchange` in place, then the 36-joint state into ``joints``."""
        q_new, v_new, tf_new, th_new = self.body_exchange(q, v, forces)
        q[:], v[:], tau_free[:], tau_held[:] = q_new, v_new, tf_new, th_new
        self.body.joint_state_into(q, v, tau_free, tau_held, joints)

    def fused_steps(self, muscles: MuscleSet, rows: np.ndarray, k_start: int, k_stop: int,
                    q: np.ndarray, v: np.ndarray, events: tuple = (), ev_next: int = 0,
                    logs: tuple = (), log: bool = False) -> tuple:
        """No compiled loop for this coupling (``fused`` is False): ValueError."""
        raise ValueError('engine: this scenario cannot use the compiled loop (body.compiled '
                         'false, or polynomial moment arms)')


@njit(cache=True, nogil=True, inline='always')
def take_body_step(q_new, v_new, tf_new, th_new, err, q, v, tau_free, tau_held, base_q, base_v,
                   free, held, posture, joints):
    """Copy a body step's result into q, v, tau_free, tau_held and the 36-joint ``joints``.

    Returns ``err``; on an error (nonzero) nothing is changed.
    """
    if err != 0:
        return err
    q[:] = q_new
    v[:] = v_new
    tau_free[:] = tf_new
    tau_held[:] = th_new
    joint_state_into_compiled(q, v, tau_free, tau_held, base_q, base_v, free, held, posture,
                              joints)
    return 0
