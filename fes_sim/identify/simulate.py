"""The model's prediction of a measured signal, for given values of a muscle's parameters.

Two ways, with the same numbers as :func:`fes_sim.sim.engine.run`:

- **one muscle alone** (the force of a muscle when no joint is free): the
  muscle's strain is constant, so its force depends on nothing but its own
  parameters and stimulation. :func:`muscle_force_trace` runs the compiled
  muscle step (:func:`fes_sim.muscle.kernel.step`, the engine's) for that
  muscle only, over the scenario's protocol, in one compiled loop;
- **the whole scenario** (a joint torque, a free joint's angle, or a force
  when joints move): :func:`fes_sim.sim.engine.run` with the fitted muscle's
  parameters replaced.

Either returns the signal at the exchange-step boundaries t_k = k dt
(k = 0..n), the grid the engine samples.

A muscle with a voluntary drive (its scenario ``voluntary`` block, docs/emg.md)
takes its activation a(t_k) at each step, as the engine does
(:class:`fes_sim.sim.voluntary.VoluntaryDrives`); ``trace`` takes the
activation parameters (:class:`fes_sim.muscle.emg.activation.ActivationParams`)
to use instead of the drive's own. The excitation does not depend on them, so
it is computed once.
"""

from dataclasses import dataclass, replace
import math
from typing import Mapping, Sequence

from numba import njit
import numpy as np

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.keys import suggestion
from fes_sim.muscle import kernel
from fes_sim.muscle.emg.activation import activation_sequence, ActivationParams
from fes_sim.muscle.family import FamilyParams
from fes_sim.scenario import Scenario
from fes_sim.stimulation.protocols import latest_per_channel, Schedule

# Signal kinds (--signal): force of the muscle (N), muscle torque on a joint (N m,
# as joint_states.effort reports it), angle of a free joint (rad).
SIGNAL_KINDS = ('force', 'torque', 'angle')
SIGNAL_UNITS = {'force': 'N', 'torque': 'N m', 'angle': 'rad'}


@dataclass(frozen=True)
class Signal:
    """What is measured: ``kind`` (SIGNAL_KINDS) and, for torque and angle, the joint."""

    kind: str
    joint: str = ''

    @property
    def name(self) -> str:
        """As ``--signal`` spells it: 'force', 'torque:right_knee', 'angle:right_knee'."""
        return self.kind if not self.joint else f'{self.kind}:{self.joint}'

    @property
    def unit(self) -> str:
        return SIGNAL_UNITS[self.kind]


def parse_signal(text: str) -> Signal:
    """Signal from its ``--signal`` spelling; ValueError naming what is wrong."""
    kind, sep, joint = str(text).partition(':')
    if kind not in SIGNAL_KINDS:
        raise ValueError(f'--signal {text!r}: unknown signal; use force, torque:JOINT or '
                         f'angle:JOINT')
    if kind == 'force':
        if sep:
            raise ValueError(f'--signal {text!r}: force takes no joint (the muscle is '
                             f'--muscle)')
        return Signal('force')
    if not joint:
        raise ValueError(f'--signal {text!r}: {kind} needs a joint, {kind}:JOINT')
    if joint not in JOINT_NAMES:
        raise ValueError(f'--signal {text!r}: joint {joint!r} unknown'
                         f'{suggestion(joint, JOINT_NAMES)}')
    return Signal(kind, joint)


@njit(cache=True, nogil=True)
def _force_loop(state, table, out, eps, deps, dt, n, ev_step, ev_pw, ev_amp, ev_freq, act,
                force):
    """Run n exchange steps of one muscle, force[k] at t_k; return (steps done, error code).

    act: the voluntary activation held over each step (1, n values; empty: none, the
    state's activation column is left as it is).
    """
    pw = np.zeros(1)
    amp = np.zeros(1)
    freq = np.zeros(1)
    e = 0
    force[0] = out[0, kernel.OUT_FORCE]
    for k in range(n):
        while e < ev_step.shape[0] and ev_step[e] <= k:
            pw[0] = ev_pw[e]
            amp[0] = ev_amp[e]
            freq[0] = ev_freq[e]
            e += 1
        if act.shape[0]:
            state[0, kernel.VOL] = act[k]
        code = kernel.step(state, table, pw, amp, freq, eps, deps, k * dt, dt, out)
        if code != 0:
            return k, code
        force[k + 1] = out[0, kernel.OUT_FORCE]
    return n, 0


def channel_events(scenario: Scenario, muscle: str, n: int) -> tuple[np.ndarray, ...]:
    """(step index, pw s, intensity A, frequency Hz) of every setting of ``muscle`` in n steps.

    Each setting at the step where the engine applies it (:meth:`Schedule.due` at t_k).
    """
    schedule = Schedule(scenario.stimulation)
    rows = []
    dt = scenario.step_s
    for k in range(n):
        due = latest_per_channel(schedule.due(k * dt))
        if muscle in due:
            s = due[muscle]
            rows.append((k, s.pulse_width, s.intensity, s.frequency))
    arr = np.array(rows, dtype=float).reshape(-1, 4)
    return (arr[:, 0].astype(np.int64), arr[:, 1].copy(), arr[:, 2].copy(), arr[:, 3].copy())


class MuscleAlone:
    """The force of one muscle of a scenario with no free joint, over n exchange steps."""

    def __init__(self, scenario: Scenario, muscle: str, n: int) -> None:
        from fes_sim.sim.coupling import couple
        coupling = couple(scenario)
        if coupling.body.n_free:
            raise ValueError('identify: the muscle alone needs every joint held (the scenario '
                             f'frees {", ".join(coupling.free_joint_names)})')
        row = scenario.muscle_names.index(muscle)
        q, v = coupling.body.initial_state()
        eps, deps = coupling.geometry.kinematics(q, v)
        self.eps = np.array([float(eps[row])])
        self.deps = np.array([float(deps[row])])
        self.dt = scenario.step_s
        self.n = n
        self.events = channel_events(scenario, muscle, n)
        self.t = np.arange(n + 1) * self.dt
        self.drive = scenario.voluntary[row] if scenario.voluntary else None
        # The excitation e(t_k) of the muscle's voluntary drive at each step's start.
        self.excitation = (self.drive.excitation_at(np.arange(n) * self.dt)
                           if self.drive is not None else np.zeros(0))

    def trace(self, params: FamilyParams,
              activation: 'ActivationParams | None' = None) -> np.ndarray:
        """Force (N) at t_k, k = 0..n, with the muscle's parameters ``params``.

        activation: the voluntary drive's activation parameters (default: the
        drive's own; ignored without a drive).
        """
        table = params.row().reshape(1, -1)
        state = kernel.initial_state(table, self.eps)
        out = kernel.initial_outputs(table, self.eps)
        force = np.empty(self.n + 1)
        act = np.zeros(0)
        if self.drive is not None:
            act = activation_sequence(self.excitation, self.dt,
                                      activation or self.drive.activation)
        done, code = _force_loop(state, table, out, self.eps, self.deps, self.dt, self.n,
                                 *self.events, act, force)
        if code:
            _, field = kernel.decode_error(code)
            raise ValueError(f'identify: the muscle step failed at t = {done * self.dt:g} s '
                             f'({field})')
        return force


class WholeScenario:
    """A signal of the engine's run of the whole scenario over n exchange steps."""

    def __init__(self, scenario: Scenario, muscle: str, signal: Signal, n: int) -> None:
        self.scenario = scenario
        self.muscle = muscle
        self.row = scenario.muscle_names.index(muscle)
        self.signal = signal
        self.n = n
        self.t = np.arange(n + 1) * scenario.step_s

    def trace(self, params: FamilyParams,
              activation: 'ActivationParams | None' = None) -> np.ndarray:
        """Return the signal at t_k, k = 0..n, with the muscle's parameters ``params``.

        activation: the voluntary drive's activation parameters (default: the
        drive's own; ignored without a drive).
        """
        from fes_sim.sim import engine
        muscle_params = list(self.scenario.muscle_params)
        muscle_params[self.row] = params
        sc = replace(self.scenario, muscle_params=tuple(muscle_params))
        drives = list(self.scenario.voluntary)
        if activation is not None and drives and drives[self.row] is not None:
            drives[self.row] = replace(drives[self.row], activation=activation)
            sc = replace(sc, voluntary=tuple(drives))
        result = engine.run(sc, duration_s=self.n * self.scenario.step_s)
        if self.signal.kind == 'force':
            return result.signal(self.muscle, 'force')
        if self.signal.kind == 'torque':
            return result.torque(self.signal.joint)
        return result.joint(self.signal.joint)


def simulator(scenario: Scenario, muscle: str, signal: Signal, t_end_s: float
              ) -> 'MuscleAlone | WholeScenario':
    """Return the fastest predictor of ``signal`` up to ``t_end_s`` (s), engine's numbers."""
    dt = scenario.step_s
    n = max(1, int(math.ceil(t_end_s / dt - 1e-9)))
    if signal.kind == 'angle':
        free = _free_joints(scenario)
        if signal.joint not in free:
            raise ValueError(f'--signal {signal.name}: {signal.joint} is not a free joint of '
                             f'the scenario (free: {", ".join(free) or "none"})')
    if signal.kind == 'force' and not _free_joints(scenario):
        return MuscleAlone(scenario, muscle, n)
    return WholeScenario(scenario, muscle, signal, n)


def _free_joints(scenario: Scenario) -> Sequence[str]:
    return tuple(scenario.body.free_joints)


def values_of(params: FamilyParams, names: Sequence[str]) -> dict[str, float]:
    """Return the current values of the fields ``names`` of ``params``."""
    return {name: float(getattr(params, name)) for name in names}


def with_values(params: FamilyParams, values: Mapping[str, float]) -> FamilyParams:
    """``params`` with ``values`` replacing its fields (checked: ValueError names a bad one)."""
    return replace(params, **{k: float(v) for k, v in values.items()}).validated()
