"""The participant cores of the lockstep protocol: muscles, body, stimulator, recorder.

Each core holds a participant's state between steps and calls the engine's
own step function (its coupling's ``muscle_exchange_joints`` or
``body_exchange_joints``, :class:`fes_sim.sim.coupling.protocol.Coupling`)
once every input stamped t_k is in; the ROS nodes (:mod:`fes_sim.ros.nodes`)
turn messages into the arrays these take and back. The protocol is in :mod:`fes_sim.sim.lockstep`.
"""

from dataclasses import dataclass
import math
from typing import Iterable, Protocol, Sequence

import numpy as np

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.muscle import kernel
from fes_sim.muscle.emg.stream import EmgStreams, EmgVerdict
from fes_sim.muscle.kernel import SIGNALS
from fes_sim.muscle.layout import Family
from fes_sim.muscle.model import MuscleSet
from fes_sim.scenario import Scenario
from fes_sim.sim.coupling import couple, Coupling
from fes_sim.sim.lockstep.step_time import DEFAULT_WINDOW, StepTime
from fes_sim.sim.mwave import MWaveStream
from fes_sim.sim.voluntary import VoluntaryDrives
from fes_sim.stimulation.guard import (check, GuardCounts, limits_of, Rejection, stamp_rejection,
                                       Verdict)
from fes_sim.stimulation.protocols import latest_per_channel, Schedule
from fes_sim.stimulation.protocols import TIME_TOL as STIMULATION_TIME_TOL


class ParticipantCore(Protocol):
    """What a lockstep participant's node asks of its core.

    The node is a :class:`fes_sim.ros.participant.Participant`.

    k: the step the core is at (its output is stamped t_k).
    """

    k: int

    def ready_to_start(self) -> bool:
        """Whether the inputs of the run's start (t_0) are in."""

    def ready(self) -> bool:
        """Whether every input of the next step is in."""

    def missing_inputs(self) -> list[str]:
        """List the inputs stamped t_k not in yet, in words (empty: none to name)."""

    def advance(self) -> None:
        """Make one step: k -> k + 1 (or more, for a core whose steps between publish nothing)."""

    def reset(self) -> None:
        """Back to t_0, nothing buffered."""


def muscle_coupling(scenario: Scenario) -> Coupling:
    """Return the muscle side's coupling: the scenario's, or a ride's (on the rider)."""
    if scenario.cycling is not None:
        from fes_sim.sim.lockstep.ride import ride_muscle_coupling   # imports this module
        return ride_muscle_coupling(scenario)
    return couple(scenario)


class MuscleCore:
    """A muscle node's state: its muscles, buffered inputs, the guard.

    names: the muscles it owns (default all of the scenario's), in its output
    order. lockstep_sources: node names whose Stimulation it needs at every
    step; Stimulation from any other sender is free-running (zero-order hold
    from the next step boundary, off after free_running_timeout_s of silence
    on a channel; 0 = never). EMG of the scenario's topic drives
    (:meth:`put_emg`) is free-running too, with the same timeout
    (:mod:`fes_sim.muscle.emg.stream`).
    """

    def __init__(self, scenario: Scenario, names: 'Sequence[str] | None' = None,
                 lockstep_sources: Iterable[str] = (), free_running_timeout_s: float = 0.0,
                 coupling: 'Coupling | None' = None,
                 max_ahead_steps: int = DEFAULT_WINDOW) -> None:
        self.scenario = scenario
        # No permit reaches further than the coordinator's window beyond the
        # slowest participant, and these muscles are never behind the slowest.
        self.max_ahead_steps = max_ahead_steps
        self.coupling = coupling if coupling is not None else muscle_coupling(scenario)
        names = list(scenario.muscle_names if names is None or len(names) == 0 else names)
        for name in names:
            if name not in scenario.muscle_names:
                raise ValueError(f'muscles: {name!r} is not a muscle of the scenario; '
                                 f'known: {list(scenario.muscle_names)}')
        if len(set(names)) != len(names):
            raise ValueError(f'muscles: a muscle is listed twice in {names}')
        self.names = tuple(names)
        self.rows = np.array([scenario.muscle_names.index(n) for n in names], dtype=np.int64)
        self.sources = tuple(dict.fromkeys(lockstep_sources))
        if free_running_timeout_s < 0.0 or not math.isfinite(free_running_timeout_s):
            raise ValueError(f'muscles: free-running timeout must be >= 0 s, '
                             f'got {free_running_timeout_s!r}')
        self.timeout_s = free_running_timeout_s
        # Live EMG of every topic drive of the scenario (a message names muscles of any node).
        self.emg = EmgStreams({d.muscle: d for d in scenario.voluntary
                               if d is not None and d.topic is not None}, self.timeout_s)
        self.time = StepTime(scenario.step_s)
        self.limits = limits_of(scenario.muscle_names, scenario.muscle_params)
        self._owned = set(self.names)
        self.counts = GuardCounts()
        # The muscle states at t_k, one row per signal of SIGNALS, and the muscles' own
        # states, flat (bind_signals).
        self.signals = np.zeros((len(SIGNALS), len(self.names)))
        self.model_state_labels = tuple(
            self.coupling.new_muscles(self.names).model_state_labels)
        self.states = np.zeros(len(self.model_state_labels))
        # The evoked EMG of these muscles (the scenario's m_wave; None: not published).
        self.mwave: 'MWaveStream | None' = None
        if scenario.m_wave is not None:
            table = self.coupling.new_muscles(self.names).table
            self.mwave = MWaveStream(scenario.m_wave, [
                int(f) == int(Family.DING2003) for f in table[:, kernel.P_FAMILY]])
        self.warm_up()
        self.reset()

    def warm_up(self, joints: 'np.ndarray | None' = None,
                signals: 'np.ndarray | None' = None, states: 'np.ndarray | None' = None
                ) -> None:
        """Make a step on scratch muscles: compiled code loads now, before the run's first step.

        numba compiles (or loads from its cache, some 10 ms) one version of a
        function per kind of array: a read-only view of message bytes is another
        kind than a plain array. joints: like those of :meth:`put_joint_state`
        (default: a plain array); signals, states: like the ``dst`` and ``states``
        of :meth:`bind_signals`, scratch ones (they are written; default: plain
        arrays). Nothing of these muscles changes.
        """
        scratch = self.coupling.new_muscles(self.names)
        if joints is None:
            body = self.coupling.body
            joints = np.stack([body.joint_positions(body.initial_state()[0]),
                               body.joint_velocities(body.initial_state()[1])])
        self.coupling.muscle_exchange_joints(
            scratch, self.rows, 0.0, self.time.dt, joints,
            np.zeros_like(self.signals) if signals is None else signals,
            np.zeros_like(self.states) if states is None else states)

    def bind_signals(self, dst: np.ndarray, states: 'np.ndarray | None' = None) -> None:
        """Keep the muscle states at t_k in ``dst`` (len(SIGNALS), n) from now on.

        Also the muscles' own states in ``states`` (len(model_state_labels),): each
        step writes them there, the node passes views of its message buffer.
        """
        self.signals = dst
        self.muscles.signals_into(dst)
        if states is not None:
            self.states = states
            self.muscles.model_states_into(states)

    def reset(self) -> None:
        """Back to t_0: relaxed muscles, stimulation off, nothing buffered."""
        self.muscles: MuscleSet = self.coupling.new_muscles(self.names)
        self.muscles.signals_into(self.signals)
        self.muscles.model_states_into(self.states)
        # The voluntary drives from EMG files, as the engine computes them (None: none).
        self.emg.reset()
        if self.mwave is not None:
            self.mwave.reset()
            self.mwave.observe(self.muscles.state, self.muscles.out)
            self._mwave_sample = 0                       # next waveform sample to give
            self._mwave_rows = [self.mwave.held.copy()]  # p2p rows from _mwave_row on
            self._mwave_row = 0
        self.voluntary = (VoluntaryDrives(self.scenario, self.emg)
                          if self.scenario.has_voluntary else None)
        self.k = 0
        self._joint: dict[int, np.ndarray] = {}
        self._stimulation: dict[str, dict[int, Verdict]] = {s: {} for s in self.sources}
        self._horizon: dict[str, int] = {s: -1 for s in self.sources}   # latest stamp, steps
        self._pending: list[Verdict] = []
        self._free_since: dict[str, float] = {}   # channel -> time of its latest free command
        self.switched_off: list[str] = []          # channels the latest step timed out

    # -- inputs
    def put_joint_state(self, k: int, joints: np.ndarray) -> None:
        """Take the joint state stamped t_k: (2, 36), position (rad) and velocity (rad/s).

        One column per joint, JOINT_NAMES order; kept as given until its step
        (not copied).
        """
        if k == 0:
            self._joint.clear()
        elif k < self.k:
            return
        self._joint[k] = joints

    def put_stimulation(self, source: str, k: 'int | None', channels: Sequence[str],
                        pulse_width: Sequence[float], intensity: Sequence[float],
                        frequency: Sequence[float]) -> Verdict:
        """Guard and buffer one Stimulation message from node ``source`` stamped t_k.

        The stamp of a free-running sender is not used (its command holds from
        the next step boundary): k None (off the step grid), old or far ahead
        is fine. From a lockstep source, a stamp off the grid, older than the
        current step (t_0 excepted: a restart) or more than max_ahead_steps
        ahead is rejected and is no input of any step; a message rejected for
        its content still counts as its input of that step. Returns the
        verdict (for the node to log).
        """
        if source in self._stimulation:
            late = self._stamp_problem(source, k)
            if late is not None:
                self.counts.add(late, source)
                return late
        verdict = check(channels, pulse_width, intensity, frequency, self.limits)
        # Sources repeat their t_0 output until their first permit (as often as
        # the wall clock allows; a repeat may come after these muscles started):
        # count it once, so the counts are reproducible.
        if not (k == 0 and self._horizon.get(source, -1) >= 0):
            self.counts.add(verdict, source)
        if source in self._stimulation:
            buffer = self._stimulation[source]
            if k == 0:
                buffer.clear()
                self._horizon[source] = 0
            else:
                self._horizon[source] = max(self._horizon[source], k)
            buffer[k] = verdict
        elif verdict.accepted and verdict.channels:
            self._pending.append(verdict)
        return verdict

    def emg_topics(self) -> list[str]:
        """Return the EMG topics of the voluntary drives of these muscles (to subscribe to)."""
        owned = set(self.names)
        return list(dict.fromkeys(c.drive.topic for m, c in self.emg.channels.items()
                                  if m in owned))

    def put_emg(self, topic: str, stamp_s: float, names: Sequence[str], rate_hz: float,
                first_sample: int, samples_per_muscle: int, samples: Sequence[float],
                sender: str = '') -> EmgVerdict:
        """Check and take one Emg message on ``topic`` (free-running: used from now on).

        Returns the verdict (for the node to log); counted in ``self.emg.counts``.
        """
        return self.emg.put(topic, stamp_s, names, rate_hz, first_sample, samples_per_muscle,
                            samples, self.time.t(self.k), sender)

    def _stamp_problem(self, source: str, k: 'int | None') -> 'Verdict | None':
        now = self.time.t(self.k)
        if k is None:
            return stamp_rejection(Rejection.STAMP_OFF_GRID, f'stamp of lockstep source '
                                   f'{source!r} is not on the {self.time.dt:g} s step grid')
        if k != 0 and k < self.k:
            return stamp_rejection(Rejection.STAMP_LATE, f'stamp t = {self.time.t(k):.6g} s of '
                                   f"lockstep source {source!r} is older than the muscles' "
                                   f'step t = {now:.6g} s')
        if k > self.k + self.max_ahead_steps:
            return stamp_rejection(Rejection.STAMP_AHEAD, f'stamp t = {self.time.t(k):.6g} s '
                                   f'of lockstep source {source!r} is more than '
                                   f"{self.max_ahead_steps} steps ahead of the muscles' step "
                                   f't = {now:.6g} s')
        return None

    def missing_inputs(self) -> list[str]:
        """List the inputs of step k not here yet (for a report of what it waits for)."""
        t = f'stamped t = {self.time.t(self.k):.6g} s'
        missing = [] if self.k in self._joint else [f'joint state {t}']
        return missing + [f'Stimulation of lockstep source {s!r} {t}'
                          for s, horizon in self._horizon.items() if horizon < self.k]

    def ready_to_start(self) -> bool:
        """Whether the inputs of t_0 are here (:meth:`ready` at k = 0)."""
        return self.ready()

    def ready(self) -> bool:
        """Whether every input of step k is here."""
        k = self.k
        if k not in self._joint:
            return False
        for horizon in self._horizon.values():
            if horizon < k:
                return False
        return True

    # -- step
    def _apply(self, verdict: Verdict) -> list[str]:
        channels = verdict.channels
        if not channels:
            return []
        keep = [j for j, c in enumerate(channels) if c in self._owned]
        if not keep:
            return []
        if len(keep) == len(channels):
            self.muscles.set_stimulation(channels, verdict.pulse_width, verdict.intensity,
                                         verdict.frequency)
            return list(channels)
        names = [channels[j] for j in keep]
        self.muscles.set_stimulation(names, verdict.pulse_width[keep], verdict.intensity[keep],
                                     verdict.frequency[keep])
        return names

    def advance(self) -> None:
        """Step k -> k + 1 (call when :meth:`ready`): the engine's step for these muscles."""
        k = self.k
        t0 = k * self.time.dt     # self.time.t(k)
        for source in self.sources:
            verdict = self._stimulation[source].pop(k, None)
            if verdict is not None:
                for name in self._apply(verdict):
                    self._free_since.pop(name, None)
        if self._pending:
            for verdict in self._pending:
                for name in self._apply(verdict):
                    self._free_since[name] = t0
            self._pending.clear()
        self.switched_off = []
        if self.timeout_s > 0.0 and self._free_since:
            for name, since in list(self._free_since.items()):
                if t0 - since > self.timeout_s + 1e-9:
                    self.muscles.set_stimulation([name], [0.0], [0.0], [0.0])
                    del self._free_since[name]
                    self.switched_off.append(name)
        if self.voluntary is not None:
            self.muscles.set_activation(self.voluntary.step(t0)[self.rows])
        self.coupling.muscle_exchange_joints(self.muscles, self.rows, t0, self.time.dt,
                                             self._joint.pop(k), self.signals, self.states)
        self.k = k + 1
        if self.mwave is not None:
            self.mwave.observe(self.muscles.state, self.muscles.out)
            self._mwave_rows.append(self.mwave.held.copy())

    def mwave_blocks(self, final: bool = False
                     ) -> 'tuple[int, np.ndarray, int, np.ndarray] | None':
        """Return the evoked EMG not given out yet: (i_a, waveform, row_a, p2p) or None.

        waveform (n, muscles) mV: the samples i_a <= i < t_k rate (with ``final``
        also the sample at t_k, as :func:`fes_sim.sim.mwave.evoked_emg` ends);
        p2p (rows, muscles) mV: the latest pulse's amplitude at the steps from
        row_a to k - 1 (with ``final`` to k). The numbers of ``evoked_emg`` of the
        engine's run, bit for bit. None without an ``m_wave`` block.
        """
        if self.mwave is None:
            return None
        rate = self.mwave.params.rate_hz
        i_b = int(math.floor(self.k * self.time.dt * rate + 1e-9)) + (1 if final else 0)
        i_a = self._mwave_sample
        wave = self.mwave.samples(i_a, max(i_b, i_a))
        self._mwave_sample = max(i_b, i_a)
        keep = len(self._mwave_rows) if final else len(self._mwave_rows) - 1
        rows = np.array(self._mwave_rows[:keep]).reshape(keep, len(self.names))
        row_a = self._mwave_row
        self._mwave_rows = self._mwave_rows[keep:]
        self._mwave_row += keep
        return i_a, wave, row_a, rows


class BodyCore:
    """The body node's state: the Human 36 body and the buffered muscle forces."""

    def __init__(self, scenario: Scenario, coupling: 'Coupling | None' = None) -> None:
        self.scenario = scenario
        self.coupling = coupling if coupling is not None else couple(scenario)
        self.body = self.coupling.body
        self.time = StepTime(scenario.step_s)
        self.n_muscles = len(scenario.muscle_names)
        self._row = {n: i for i, n in enumerate(scenario.muscle_names)}
        self._rows_of: dict[str, tuple[tuple[str, ...], np.ndarray]] = {}
        # The 36-joint state at t_k (bind_joint_state).
        self.joint_state = np.zeros((3, len(JOINT_NAMES)))
        self._step_forces = np.empty(self.n_muscles)   # each step's, gathered from the sources
        # Warm-up, result discarded: compiled code loads before the run's first step.
        self.warm_up(np.zeros_like(self.joint_state))
        self.reset()

    def contact_wrenches(self) -> np.ndarray:
        """Return the floor's wrench on each foot at t_k, (2, 6): right, left.

        Force (N) and moment (N m) about the foot frame's origin, in the
        foot frame's axes (:meth:`fes_sim.body.dynamics.Body.contact_wrenches`
        with ``axes='foot'``); zeros without a floor.
        """
        return self.body.contact_wrenches(self.q, self.v, axes='foot')[0]

    def bind_joint_state(self, dst: np.ndarray) -> None:
        """Keep the 36-joint state at t_k in ``dst`` (3, 36) from now on.

        Each step writes it there: the node passes a view of its message
        buffer. Rows: position rad (held joints at the posture), velocity rad/s
        (held: 0), effort N m: the muscle torque applied over the step ending
        at t_k; JOINT_NAMES order.
        """
        self.joint_state = dst
        self._fill_joint_state()

    def warm_up(self, joint_state: np.ndarray) -> None:
        """Make a scratch step writing into ``joint_state``: its compiled code loads now.

        ``joint_state``: an array of the kind of the ``dst`` of
        :meth:`bind_joint_state` (a scratch one; :meth:`MuscleCore.warm_up`).
        Nothing of this body changes.
        """
        q, v = self.body.initial_state()
        tau_free, tau_held = self.coupling.geometry.torques(np.zeros(self.n_muscles), q)
        self.coupling.body_exchange_joints(q, v, np.zeros(self.n_muscles), tau_free, tau_held,
                                           joint_state)

    def reset(self) -> None:
        """Back to t_0: the initial posture at rest, nothing buffered."""
        self.q, self.v = self.body.initial_state()
        self.tau_free, self.tau_held = self.coupling.geometry.torques(np.zeros(self.n_muscles),
                                                                      self.q)
        self._fill_joint_state()
        self.k = 0
        self._forces: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {}

    def _rows(self, source: str, names: Sequence[str]) -> np.ndarray:
        cached = self._rows_of.get(source)
        if cached is not None and cached[0] == tuple(names):
            return cached[1]
        for name in names:
            if name not in self._row:
                raise ValueError(f'muscle states from {source!r}: {name!r} is not a muscle of '
                                 'the scenario')
        if len(set(names)) != len(names):
            raise ValueError(f'muscle states from {source!r}: a muscle is named twice')
        rows = np.array([self._row[n] for n in names], dtype=np.int64)
        self._rows_of[source] = (tuple(names), rows)
        return rows

    def put_muscle_states(self, source: str, k: int, names: Sequence[str],
                          force: np.ndarray) -> None:
        """Take the muscle forces (N) stamped t_k from node ``source``.

        An array is kept as given until its step (not copied). ValueError on
        unknown names.
        """
        rows = self._rows(source, names)
        buffer = self._forces.setdefault(source, {})
        if k == 0:
            buffer.clear()
        elif k < self.k:
            return
        buffer[k] = (rows, np.asarray(force, dtype=float))

    def ready_to_start(self) -> bool:
        """Whether the forces of t_0 are here (:meth:`ready` at k = 0)."""
        return self.ready()

    def missing_inputs(self) -> list[str]:
        """None named: the body waits for the muscle states of every muscle."""
        return []

    def ready(self) -> bool:
        """Whether the forces of every muscle at t_k are here."""
        k = self.k
        count = 0
        for buffer in self._forces.values():
            entry = buffer.get(k)
            if entry is not None:
                count += len(entry[0])
        if count > self.n_muscles:
            self._check_coverage(k)
        return count == self.n_muscles

    def _check_coverage(self, k: int) -> None:
        seen: dict[str, str] = {}
        names = self.scenario.muscle_names
        for source, buffer in self._forces.items():
            entry = buffer.get(k)
            if entry is None:
                continue
            for row in entry[0]:
                if names[row] in seen:
                    raise ValueError(f'muscle states: {names[row]!r} comes from both '
                                     f'{seen[names[row]]!r} and {source!r}')
                seen[names[row]] = source

    def _take_forces(self) -> np.ndarray:
        """Return the muscle forces (N) of step k, every source's taken out of its buffer."""
        forces = self._step_forces
        for buffer in self._forces.values():
            entry = buffer.pop(self.k, None)
            if entry is not None:
                forces[entry[0]] = entry[1]
        return forces

    def advance(self) -> None:
        """Step k -> k + 1 (call when :meth:`ready`): the engine's body step."""
        k = self.k
        forces = self._take_forces()
        self.coupling.body_exchange_joints(self.q, self.v, forces, self.tau_free,
                                           self.tau_held, self.joint_state)
        self.k = k + 1

    def _fill_joint_state(self) -> None:
        self.body.joint_state_into(self.q, self.v, self.tau_free, self.tau_held,
                                   self.joint_state)


@dataclass(frozen=True)
class StimulationOutput:
    """One Stimulation message's content: the settings due at a step boundary."""

    channels: tuple[str, ...]
    pulse_width: tuple[float, ...]   # s
    intensity: tuple[float, ...]     # A
    frequency: tuple[float, ...]     # Hz


_NO_SETTINGS = StimulationOutput((), (), (), ())


class StimulatorCore:
    """The internal stimulator: the scenario's protocol, one output per step boundary."""

    def __init__(self, scenario: Scenario) -> None:
        self.time = StepTime(scenario.step_s)
        self._schedule = Schedule(scenario.stimulation)
        self.reset()

    def reset(self) -> None:
        self._schedule.reset()
        self.k = 0
        self.output = self._due(0)

    def _due(self, k: int) -> StimulationOutput:
        due = self._schedule.due(self.time.t(k))
        if not due:
            return _NO_SETTINGS
        latest = latest_per_channel(due)
        channels = tuple(latest)
        return StimulationOutput(channels, tuple(latest[c].pulse_width for c in channels),
                                 tuple(latest[c].intensity for c in channels),
                                 tuple(latest[c].frequency for c in channels))

    def ready(self) -> bool:
        """Return True: the protocol needs no input."""
        return True

    def ready_to_start(self) -> bool:
        """Return True: the protocol needs no input."""
        return True

    def missing_inputs(self) -> list[str]:
        """None: the protocol needs no input."""
        return []

    def next_due_step(self) -> int:
        """Return the first step after k at which a setting is due (the protocol's next change)."""
        t = self._schedule.next_time()
        if t == math.inf:
            return 2**62
        # Schedule.due's own test, on the grid the steps use: t <= t_j + TIME_TOL.
        tol = STIMULATION_TIME_TOL
        j = max(self.k + 1, int(math.ceil((t - tol) / self.time.dt)))
        while j > self.k + 1 and t <= self.time.t(j - 1) + tol:
            j -= 1
        while not t <= self.time.t(j) + tol:
            j += 1
        return j

    def advance(self, until: 'int | None' = None) -> StimulationOutput:
        """Take the settings due at t_k+1 (settings apply at boundaries as in the engine).

        until: skip ahead to step ``until`` (at most) in one call when no
        setting is due at the steps in between, so that k may grow by more
        than one: the steps skipped had no settings to hand out.
        """
        k = self.k + 1
        if until is not None and until > k:
            k = min(until, self.next_due_step())     # next_due_step() >= k
        self.k = k
        self.output = self._due(k)
        return self.output


class RecorderCore:
    """How far a recorder has every output: k = steps whose outputs are all in.

    The recorder is a lockstep participant without an output of its own: it
    reports, by its progress, that it holds every message stamped up to t_k,
    so the coordinator never lets the run get ahead of the recording.

    states_in_process: the joint and muscle states reach the recorder as
    they are published, in its own process (``fes-sim run
    --single-process``): held at once, they gate only the start (t_0, sent
    before the recorder took them over); after it, the steps wait for the
    lockstep sources' stimulation alone.
    """

    def __init__(self, scenario: Scenario, lockstep_sources: Iterable[str] = (),
                 states_in_process: bool = False) -> None:
        self.n_muscles = len(scenario.muscle_names)
        self.sources = tuple(dict.fromkeys(lockstep_sources))
        self.states_in_process = states_in_process
        self.reset()

    def reset(self) -> None:
        self.k = 0
        self._joint: set[int] = set()
        self._muscles: dict[int, dict[str, int]] = {}
        self._horizon = {s: -1 for s in self.sources}

    def put_joint_state(self, k: int) -> None:
        if k == 0:
            self._joint.clear()
        self._joint.add(k)

    def put_muscle_states(self, source: str, k: int, count: int) -> None:
        if k == 0:
            for entry in self._muscles.values():
                entry.pop(source, None)
        self._muscles.setdefault(k, {})[source] = count

    def put_stimulation(self, source: str, k: int) -> None:
        if source in self._horizon:
            self._horizon[source] = k if k == 0 else max(self._horizon[source], k)

    def _has(self, k: int) -> bool:
        if k > 0 and self.states_in_process:
            return all(h >= k for h in self._horizon.values())
        return (k in self._joint and sum(self._muscles.get(k, {}).values()) >= self.n_muscles
                and all(h >= k for h in self._horizon.values()))

    def missing_inputs(self) -> list[str]:
        """List the outputs stamped t_0 not in yet (for a report of what it waits for)."""
        missing = [] if 0 in self._joint else ['joint state stamped t = 0 s']
        if sum(self._muscles.get(0, {}).values()) < self.n_muscles:
            missing.append('muscle states stamped t = 0 s')
        return missing + [f'Stimulation of lockstep source {s!r} stamped t = 0 s'
                          for s, horizon in self._horizon.items() if horizon < 0]

    def ready_to_start(self) -> bool:
        """Whether every output stamped t_0 is in."""
        return self.k == 0 and self._has(0)

    def ready(self) -> bool:
        """Whether every output stamped t_k+1 is in."""
        return self._has(self.k + 1)

    def advance(self) -> None:
        self._joint.discard(self.k)
        self._muscles.pop(self.k, None)
        self.k += 1
