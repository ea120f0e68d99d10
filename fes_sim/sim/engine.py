"""The in-process engine: a whole scenario (stimulation + muscles + body), no ROS.

It is the reference the co-simulation reproduces, and the fast path for sweeps
and tests. It calls the very step functions the nodes call: the methods of
the scenario's coupling (:mod:`fes_sim.sim.coupling`, chosen once from the
muscle geometry and the body's dynamics), ``muscle_exchange`` and
``body_exchange``, whose ``*_joints`` forms the muscle and body nodes call
with the same arithmetic.

Coupling scheme (one exchange step k, from t_k to t_k+1 = t_k + dt), a
parallel (Jacobi) co-simulation with zero-order hold:

1. stimulation settings due at t_k are applied (they hold until changed);
2. the muscles advance with the joint state at t_k (eps, deps/dt from the
   geometry, deps/dt held over the step) -> muscle states at t_k+1;
3. the body advances with the muscle forces at t_k (torques held over the
   step, plus its own passive moments) -> joint state at t_k+1.

A muscle's voluntary activation from EMG (:mod:`fes_sim.sim.voluntary`) is
computed at t_k and held over the step with the stimulation (step 1).

Steps 2 and 3 read only data stamped t_k, so the nodes can run them in
parallel processes, in any message order, and get the same numbers.
:func:`run` runs them step by step (:meth:`Engine.step`) or, where the
coupling has one (``Coupling.fused``: the body's dynamics compiled), in its
fused compiled loop, in chunks of a simulated second: the same numbers.
"""

import time
from typing import Callable, Optional

import numpy as np

from fes_sim.body.dynamics import joint_state_into_compiled
from fes_sim.muscle import kernel
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling import couple, Coupling
from fes_sim.sim.coupling.arms import arm_body_side_joints, arm_muscle_side_joints
from fes_sim.sim.fused import event_arrays
from fes_sim.sim.result import Result, RunLogs
from fes_sim.sim.voluntary import VoluntaryDrives
from fes_sim.stimulation.protocols import latest_per_channel, Schedule, Setting

__all__ = ['advance_held', 'apply_settings', 'body_exchange', 'body_exchange_joints',
           'can_fuse', 'couple', 'Coupling', 'Engine', 'muscle_exchange',
           'muscle_exchange_joints', 'NODE_KERNELS', 'Result', 'run', 'Schedule']

# The compiled functions the nodes call on the constant-moment-arm geometry (what they call is
# compiled into them): fes-sim run says so when numba's cache does not hold them yet
# (fes_sim.numba_cache.kernels_cached).
NODE_KERNELS = (arm_muscle_side_joints, arm_body_side_joints, kernel.step,
                kernel.signals_into, joint_state_into_compiled)


def apply_settings(muscles: MuscleSet, settings: 'list[Setting]') -> None:
    """Hold the latest of ``settings`` per channel on the muscles."""
    latest = latest_per_channel(settings)
    if latest:
        channels = list(latest)
        muscles.set_stimulation(channels, [latest[c].pulse_width for c in channels],
                                [latest[c].intensity for c in channels],
                                [latest[c].frequency for c in channels])


def muscle_exchange(muscles: MuscleSet, coupling: Coupling, rows: np.ndarray, t0: float,
                    dt: float, q: np.ndarray, v: np.ndarray) -> None:
    """Muscle side of one exchange step: :meth:`Coupling.muscle_exchange`."""
    coupling.muscle_exchange(muscles, rows, t0, dt, q, v)


def muscle_exchange_joints(muscles: MuscleSet, coupling: Coupling, rows: np.ndarray,
                           t0: float, dt: float, joints: np.ndarray, signals: np.ndarray,
                           states: 'np.ndarray | None' = None) -> None:
    """Muscle side on the 36-joint state: :meth:`Coupling.muscle_exchange_joints`."""
    coupling.muscle_exchange_joints(muscles, rows, t0, dt, joints, signals, states)


def body_exchange(coupling: Coupling, q: np.ndarray, v: np.ndarray, forces: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Body side of one exchange step: :meth:`Coupling.body_exchange`."""
    return coupling.body_exchange(q, v, forces)


def body_exchange_joints(coupling: Coupling, q: np.ndarray, v: np.ndarray, forces: np.ndarray,
                         tau_free: np.ndarray, tau_held: np.ndarray, joints: np.ndarray) -> None:
    """Body side in place and the 36-joint state: :meth:`Coupling.body_exchange_joints`."""
    coupling.body_exchange_joints(q, v, forces, tau_free, tau_held, joints)


class Engine:
    """A scenario's muscles, body and stimulation, advanced together step by step."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.coupling = couple(scenario)
        self.body = self.coupling.body
        self.dt = scenario.step_s
        self.schedule = Schedule(scenario.stimulation)
        self.q, self.v = self.body.initial_state()
        self.muscles = self.coupling.new_muscles()
        self.rows = self.coupling.all_rows
        self.tau_free, self.tau_held = self.coupling.geometry.torques(self.muscles.force,
                                                                      self.q)
        # The muscles' voluntary drive from EMG (None: no muscle has one).
        self.voluntary = VoluntaryDrives(scenario) if scenario.has_voluntary else None
        self.k = 0

    def step(self) -> None:
        """One exchange step, from t_k to t_k+1 (module docstring)."""
        t0 = self.k * self.dt
        due = self.schedule.due(t0)
        if due:
            apply_settings(self.muscles, due)
        if self.voluntary is not None:
            self.muscles.set_activation(self.voluntary.step(t0))
        forces = self.muscles.force.copy()          # muscle output at t_k
        self.coupling.muscle_exchange(self.muscles, self.rows, t0, self.dt, self.q, self.v)
        self.q, self.v, self.tau_free, self.tau_held = self.coupling.body_exchange(
            self.q, self.v, forces)
        self.k += 1


def can_fuse(engine: Engine) -> bool:
    """Return whether the compiled loop applies (``Coupling.fused``).

    It does where the body's dynamics are compiled (the hinge or the tree
    step, unless ``body.compiled`` is false), on constant moment arms or
    muscle paths, and no muscle has a voluntary drive (its activation enters
    from Python at each step).
    """
    return engine.coupling.fused and engine.voluntary is None


def advance_held(coupling: Coupling, muscles: MuscleSet, k0: int, n: int, q: np.ndarray,
                 v: np.ndarray) -> tuple:
    """Run exchange steps k0..k0+n-1 in the compiled loop of :func:`run`, nothing logged.

    The stimulation is the setting held in ``muscles`` (all of the scenario's,
    in its order); the muscles advance in place. Needs ``coupling.fused``.
    Returns (steps done, muscle error code, body error code, q, v): on an
    error, the state of the last step that succeeded.
    """
    done, code, err, _, q, v = coupling.fused_steps(muscles, coupling.all_rows, k0, k0 + n,
                                                    q, v)
    return done, code, err, q, v


def _run_fused(engine: Engine, n: int, report_every: int, start: float,
               progress: Optional[Callable[[float, float], None]], logs: RunLogs) -> None:
    """Run the steps of :func:`run` in the coupling's fused loop, ``report_every`` a chunk."""
    muscles, coupling, dt = engine.muscles, engine.coupling, engine.dt
    events = event_arrays(engine.schedule, dt, muscles.names)
    q, v = engine.q, engine.v
    ev_next = 0
    for k0 in range(0, n, report_every):
        k1 = min(n, k0 + report_every)
        done, code, err, ev_next, q, v = coupling.fused_steps(muscles, engine.rows, k0, k1, q,
                                                              v, events, ev_next, logs, True)
        if code:
            muscles.raise_step_error(code, done * dt, dt, *coupling.geometry.kinematics(q, v))
        if err:
            raise ValueError(f'engine: body step failed at t = {done * dt:g} s '
                             '(non-finite state)')
        if progress is not None and k1 % report_every == 0:
            progress(k1 * dt, time.perf_counter() - start)
    engine.q, engine.v, engine.k = q, v, n


def run(scenario: Scenario, duration_s: Optional[float] = None,
        progress: Optional[Callable[[float, float], None]] = None,
        fused: Optional[bool] = None) -> Result:
    """Run a scenario in process and return every signal.

    progress(t, wall) is called about every simulated second. fused: run the
    compiled loop (default: whenever :func:`can_fuse`), or step by step in Python
    (False); both give identical numbers. A ride (a scenario with a
    ``cycling`` block) runs in :func:`fes_sim.sim.cycling.run_ride` and
    returns its :class:`fes_sim.sim.cycling.RideResult`.
    """
    if scenario.cycling is not None:
        # A ride: its own loop, chosen here once (fes_sim.sim.cycling).
        from fes_sim.sim.cycling import run_ride
        if fused is False:
            raise ValueError('engine: a ride runs in its compiled loop only (fused)')
        return run_ride(scenario, duration_s, progress)
    engine = Engine(scenario)
    if fused is None:
        fused = can_fuse(engine)
    elif fused and not can_fuse(engine):
        raise ValueError('engine: this scenario cannot use the compiled loop (body.compiled '
                         'false, polynomial moment arms or a voluntary drive)')
    dt = scenario.step_s
    n = scenario.n_steps if duration_s is None else int(round(duration_s / dt))
    muscles = engine.muscles
    logs = RunLogs.empty(engine.body, len(scenario.muscle_names), n)
    logs.write(0, engine.q, engine.v, engine.tau_free, engine.tau_held, muscles)
    report_every = max(1, int(round(1.0 / dt)))
    start = time.perf_counter()
    if fused:
        _run_fused(engine, n, report_every, start, progress, logs)
    else:
        for k in range(n):
            engine.step()
            logs.write(k + 1, engine.q, engine.v, engine.tau_free, engine.tau_held, muscles)
            if progress is not None and (k + 1) % report_every == 0:
                progress((k + 1) * dt, time.perf_counter() - start)
    return logs.result(scenario, engine.body, muscles, time.perf_counter() - start)
