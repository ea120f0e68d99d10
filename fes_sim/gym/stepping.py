"""A scenario advanced one control period at a time, the stimulation set from outside.

:class:`ControlStepper` holds what :class:`fes_sim.sim.engine.Engine` holds (the
coupling, the muscles, the body state q, v) and advances it by a whole control
period per call. Where the coupling has a fused compiled loop
(``Coupling.fused``: the body's dynamics compiled), the period runs in it,
through :func:`fes_sim.sim.engine.advance_held` (the stimulation held,
nothing logged); any other scenario steps through the coupling's
``muscle_exchange`` and ``body_exchange``. Either way the numbers equal
:meth:`Engine.step` exactly (test/unit/test_gym_stepping.py).
"""

from typing import Sequence

import numpy as np

from fes_sim.muscle.family import FamilyParams
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling import couple
from fes_sim.sim.engine import advance_held


class ControlStepper:
    """A scenario's muscles and body, advanced by whole control periods.

    The stimulation is whatever is in ``muscles.pulse_width``, ``intensity``,
    ``frequency`` (s, A, Hz per muscle, scenario order); the scenario's own
    ``stimulation`` protocol is not applied. q, v: the body's state (rad, rad/s).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.coupling = couple(scenario)
        self.body = self.coupling.body
        self.dt = scenario.step_s
        self.rows = self.coupling.all_rows
        self.fused = self.coupling.fused
        self.muscles = self.coupling.new_muscles()
        self.q, self.v = self.body.initial_state()
        self.k = 0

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
        if self.fused:
            done, code, err, self.q, self.v = advance_held(self.coupling, muscles, self.k, n,
                                                           self.q, self.v)
            self.k = done
            if code:
                muscles.raise_step_error(code, done * self.dt, self.dt,
                                         *self.coupling.geometry.kinematics(self.q, self.v))
            if err:
                raise ValueError(f'body step failed at t = {done * self.dt:g} s '
                                 '(non-finite state)')
            return
        coupling = self.coupling
        for _ in range(n):
            forces = muscles.force.copy()
            coupling.muscle_exchange(muscles, self.rows, self.k * self.dt, self.dt, self.q,
                                     self.v)
            self.q, self.v, _, _ = coupling.body_exchange(self.q, self.v, forces)
            self.k += 1

    @property
    def time_s(self) -> float:
        """Simulated time now (s)."""
        return self.k * self.dt
