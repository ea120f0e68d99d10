"""A scenario advanced one control period at a time, the stimulation set from outside.

:class:`ControlStepper` holds what :class:`fes_sim.sim.engine.Engine` holds (the
coupling, the muscles, the body state q, v) and advances it by a whole control
period per call. Where the coupling has a fused compiled loop
(``Coupling.fused``: the body's dynamics compiled), the period runs in it,
through :func:`fes_sim.sim.engine.advance_held` (the stimulation held,
nothing logged); any other scenario steps through the coupling's
``muscle_exchange`` and ``body_exchange``. Either way the numbers equal
:meth:`Engine.step` exactly (test/unit/test_gym_stepping.py).

:class:`CrankStepper` does the same for a ride (a scenario with a ``cycling``
block): the ride's compiled loop (:class:`fes_sim.sim.cycling.Ride`, the
free-crank or isokinetic loop chosen by the load) runs a control period with
nothing logged and no crank-angle pattern of its own, so the stimulation is
the one set from outside, held over the period.
"""

from typing import Sequence

import numpy as np

from fes_sim.muscle.family import FamilyParams
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling import couple
from fes_sim.sim.cycling import N_CL, Ride
from fes_sim.sim.engine import advance_held
from fes_sim.sim.fused import event_arrays
from fes_sim.sim.result import RunLogs
from fes_sim.stimulation.crank_angle import CrankPattern
from fes_sim.stimulation.protocols import Schedule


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


class CrankStepper:
    """A ride's muscles and crank, advanced by whole control periods.

    As :class:`ControlStepper`: the stimulation is whatever is in
    ``muscles.pulse_width``, ``intensity``, ``frequency``; the scenario's
    stimulation (its crank-angle pattern and timed blocks) is not applied.
    theta (rad, unwrapped), omega (rad/s): the crank's state.
    """

    def __init__(self, scenario: Scenario) -> None:
        if scenario.cycling is None:
            raise ValueError(f'task.scenario: {scenario.name!r} has no cycling block')
        self.scenario = scenario
        self.ride = ride = Ride(scenario)
        self.dt = scenario.step_s
        self.muscles = ride.muscles
        body = ride.rider.body
        self._eps0 = ride.start_eps
        names = scenario.muscle_names
        self._pattern = CrankPattern().arrays(names)        # no window: nothing overwritten
        self._events = event_arrays(Schedule([]), self.dt, names)
        n_m = len(names)
        # Logs of one row: the loop runs with log False and writes none of them.
        self._logs = (*RunLogs.empty(body, n_m, 0), np.zeros((1, N_CL)), np.zeros((1, n_m)))
        self._positive, self._negative = np.zeros(n_m), np.zeros(n_m)
        self.works = np.zeros(4)
        self.theta, self.omega = ride.theta, ride.omega
        self.k = 0

    def reset(self, params: 'Sequence[FamilyParams] | None' = None) -> None:
        """Back to t = 0: the crank at its start angle and cadence, muscles relaxed and rested.

        params: new parameters of every muscle (scenario order), else the current ones.
        """
        ride = self.ride
        self.theta, self.omega = ride.theta, ride.omega
        self.k = 0
        self.works[:] = 0.0
        self._positive[:] = 0.0
        self._negative[:] = 0.0
        if params is None:
            self.muscles.reset(self._eps0)
        else:
            self.muscles = MuscleSet(self.scenario.muscle_names, list(params), eps=self._eps0)

    def advance(self, n: int) -> None:
        """Run n exchange steps from the current one under the held stimulation.

        ValueError (naming the muscle input or the crank state) if a step fails;
        the state is then that of the last step that succeeded.
        """
        ride, muscles = self.ride, self.muscles
        rider = ride.rider
        ints, floats, l0 = ride.path_terms
        done, code, err, _, self.theta, self.omega = ride.loop(
            self.k, self.k + n, self.dt, rider.body.config.substeps, muscles.state,
            muscles.table, muscles.pulse_width, muscles.intensity, muscles.frequency,
            muscles.out, self.theta, self.omega, self.works, rider.legs, rider.crank, ints,
            floats, l0, rider.posture, rider.rider_columns, rider.free_slots, ride.held,
            *self._pattern, 0.0, ride.theta, *self._events, 0, *self._logs,
            self._positive, self._negative, False)
        self.k = done
        ride.raise_step_error(muscles, code, err, done, self.theta, self.omega)

    @property
    def time_s(self) -> float:
        """Simulated time now (s)."""
        return self.k * self.dt
