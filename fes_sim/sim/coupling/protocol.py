"""What the engine, the nodes and the gym stepper ask of a coupling of muscles and body.

One exchange step k, from t_k to t_k+1 = t_k + dt (a parallel, Jacobi,
co-simulation with zero-order hold): the muscle side advances the muscles
with eps, deps/dt of the joint state at t_k; the body side advances the body
under the joint torques of the muscle forces at t_k. Both sides read only
data stamped t_k, so the nodes can run them in parallel processes and get
the engine's numbers. q, v are the body's state vectors (free joints, in
``body.free_joint_names`` order, after a floating base if any); rows are
positions in the scenario's muscle list.
"""

from typing import Protocol, Sequence

import numpy as np

from fes_sim.body.dynamics import Body
from fes_sim.body.geometry import BodyGeometry
from fes_sim.body.paths.binding import BodyPaths
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario


class Coupling(Protocol):
    """A scenario's muscles coupled to its body: both sides of the exchange, and the fused loop.

    Chosen once per scenario by :func:`fes_sim.sim.coupling.couple` from the
    muscle geometry and the body's dynamics. ``fused``: whether
    :meth:`fused_steps` runs (the body has compiled dynamics).
    """

    scenario: Scenario
    body: Body
    # The muscle geometry bound to the body: kinematics(q, v), torques(forces, q).
    geometry: 'BodyGeometry | BodyPaths'
    free_joint_names: tuple[str, ...]
    held_joint_names: tuple[str, ...]
    all_rows: np.ndarray
    fused: bool

    def new_muscles(self, names: 'Sequence[str] | None' = None) -> MuscleSet:
        """Relaxed muscles (all of the scenario's, or ``names``) at the initial posture."""

    def state_of_joints(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the body's (q, v) of the 36-joint state ``joints`` (rows position, velocity)."""

    def muscle_exchange(self, muscles: MuscleSet, rows: np.ndarray, t0: float, dt: float,
                        q: np.ndarray, v: np.ndarray) -> None:
        """Muscle side: the joint state (q, v) at t0 -> the muscles ``rows`` at t0 + dt."""

    def muscle_exchange_joints(self, muscles: MuscleSet, rows: np.ndarray, t0: float,
                               dt: float, joints: np.ndarray, signals: np.ndarray,
                               states: 'np.ndarray | None' = None) -> None:
        """Muscle side on the 36-joint state the muscle node receives.

        joints (2, 36): position (rad), velocity (rad/s), JOINT_NAMES order.
        Then the published signals at t0 + dt into ``signals`` (len(SIGNALS),
        n) and the muscles' own states into ``states``
        (len(muscles.model_state_labels),; None: a scratch array).
        """

    def body_exchange(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Body side: (q, v) and the muscle forces (N, scenario order) at t0 -> t0 + dt.

        Returns (q, v, tau_free, tau_held): the new state and the muscle
        torques (N m) applied over the step on the free and the held joints.
        ValueError if the step fails.
        """

    def body_exchange_joints(self, q: np.ndarray, v: np.ndarray, forces: np.ndarray,
                             tau_free: np.ndarray, tau_held: np.ndarray,
                             joints: np.ndarray) -> None:
        """:meth:`body_exchange` in place, and the 36-joint state into ``joints`` (3, 36).

        What the body node publishes (:meth:`fes_sim.body.dynamics.Body.joint_state_into`).
        On an error (ValueError) nothing has changed.
        """

    def fused_steps(self, muscles: MuscleSet, rows: np.ndarray, k_start: int, k_stop: int,
                    q: np.ndarray, v: np.ndarray, events: tuple = ..., ev_next: int = 0,
                    logs: tuple = ..., log: bool = False) -> tuple:
        """Run steps k_start..k_stop-1 in one compiled loop (when ``fused``).

        The muscles (all of the scenario's, ``rows`` all rows) advance in
        place; events: the schedule as arrays from event ``ev_next`` on
        (:func:`fes_sim.sim.fused.event_arrays`; default none: the stimulation
        held); logs (:class:`fes_sim.sim.result.RunLogs`) get row k + 1 after
        step k if ``log``. Returns (steps done, muscle error code, body error
        code, next event, q, v): on an error, the state of the last step
        that succeeded.
        """
