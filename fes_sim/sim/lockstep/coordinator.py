"""The coordinator's core of the lockstep protocol: who takes part, permits, phases.

Pure: the coordinator node (:mod:`fes_sim.ros.nodes.coordinator`) feeds it
the acknowledgements it receives and publishes the permits it grants.
"""

import enum
import math
from typing import Optional, Sequence

from fes_sim.sim.lockstep.step_time import (DEFAULT_WINDOW, LOAD_TIMEOUT_S, STALL_TIMEOUT_S,
                                            STARTUP_TIMEOUT_S)


class Phase(enum.Enum):
    """Where a coordinated run is."""

    STARTING = 'starting'    # waiting for every participant to be ready at t_0
    RUNNING = 'running'
    FINISHED = 'finished'    # every participant reached the end time
    FAILED = 'failed'


class AckKind(enum.IntEnum):
    """What an acknowledgement says (the constants of fes_sim_msgs/StepAck ``kind``)."""

    READY = 0       # ready at t_0
    PROGRESS = 1    # reached step ``step``
    DONE = 2        # acknowledges the end of the run
    ERROR = 3       # failed: ``message`` says why
    WAITING = 4     # up at t_0, not ready: ``message`` says what it waits for


class PermitCommand(enum.IntEnum):
    """What a permit says (the constants of fes_sim_msgs/StepPermit ``command``)."""

    ADVANCE = 0     # outputs up to the permitted step may be published
    RESET = 1       # back to t_0
    DONE = 2        # the run is over


class CoordinatorCore:
    """Bookkeeping of the coordinator: progress, permits, pacing, stall detection.

    participants: nodes that speak the protocol (READY acks at t_0).
    external: lockstep controllers that do not: their output stamped t_0
    counts as ready. n_steps: end of the run. window: how many steps ahead of
    the slowest participant permits go (pipelining). realtime_factor: 0 = as
    fast as possible, R > 0 = simulated time advances at most R times wall
    time. timeout_s: a permitted participant that publishes nothing new for
    this long (wall) has stopped answering; the run fails naming the
    participant not heard from at all for that long, the earliest to fall
    silent (participants repeat their latest acknowledgement while they
    wait), else the slowest. startup_timeout_s: once every participant is up
    (READY or WAITING at t_0), the run must start within this long, else it
    fails naming what the participants wait for (:meth:`waiting_report`);
    load_timeout_s: the longest wait for every participant to come up at all
    (loading, compiling). All times ``now`` are wall seconds (time.monotonic()).
    """

    def __init__(self, participants: Sequence[str], n_steps: int, *, external: Sequence[str] = (),
                 window: int = DEFAULT_WINDOW, realtime_factor: float = 0.0,
                 timeout_s: float = STALL_TIMEOUT_S,
                 startup_timeout_s: float = STARTUP_TIMEOUT_S,
                 load_timeout_s: float = LOAD_TIMEOUT_S, start_paused: bool = False,
                 now: float = 0.0) -> None:
        names = list(dict.fromkeys(list(participants) + list(external)))
        if not names:
            raise ValueError('coordinator: no participants')
        if n_steps < 1:
            raise ValueError(f'coordinator: the run needs at least one step, got {n_steps}')
        if window < 1:
            raise ValueError(f'coordinator: window must be >= 1 step, got {window}')
        if realtime_factor < 0.0 or not math.isfinite(realtime_factor):
            raise ValueError(f'coordinator: realtime_factor must be >= 0, got {realtime_factor}')
        self.names = tuple(names)
        self.external = frozenset(external)
        self.n_steps = n_steps
        self.window = window
        self.realtime_factor = realtime_factor
        self.timeout_s = timeout_s
        self.startup_timeout_s = startup_timeout_s
        self.load_timeout_s = load_timeout_s
        self.protocol = tuple(n for n in names if n not in self.external)
        self.paused = start_paused
        self.epoch = 0
        self.failure: Optional[tuple[str, str]] = None
        # Whether the run failed before it started (it never ran a step).
        self.failed_to_start = False
        self.done_acks: set[str] = set()
        self._begin(now)

    def _begin(self, now: float) -> None:
        self.phase = Phase.STARTING
        self.progress = {n: -1 for n in self.names}      # -1: nothing seen in this epoch
        self.ready: set[str] = set()
        # Participants up but not ready at t_0 -> what they wait for ("; "-joined).
        self.waiting: dict[str, str] = {}
        self.up_since: Optional[float] = None    # wall time every participant was up
        self.permit = 0
        self._pause_limit = 0 if self.paused else None
        self._last_change = {n: now for n in self.names}
        self._last_heard = {n: now for n in self.names}
        self._phase_since = now
        self.run_started: Optional[float] = None
        self._sim_ref = 0.0
        self._wall_ref = now

    # -- inputs
    def on_output(self, name: str, k: int, now: float) -> bool:
        """Take a participant's output (or PROGRESS ack) stamped t_k.

        Returns True if the slowest may have moved (an :meth:`update` may
        grant more), False if it cannot have.
        """
        old = self.progress.get(name)
        if old is None:
            return False
        self._last_heard[name] = now
        if k == 0:
            self.progress[name] = 0
            if name in self.external and self.phase == Phase.STARTING:
                self.ready.add(name)
            moved = True
        elif k > old:
            # Only the slowest (or one of them) moves the slowest.
            moved = old <= min(self.progress.values())
            self.progress[name] = k
        else:
            return False
        self._last_change[name] = now
        return moved

    def on_ack(self, name: str, kind: int, epoch: int, step: int, message: str,
               now: float) -> bool:
        """Take a participant's acknowledgement; True if an :meth:`update` may grant more.

        Acknowledgements of another epoch count only as DONE.
        """
        if kind == AckKind.DONE:
            self.on_done(name)
        elif epoch != self.epoch:
            return False
        elif kind == AckKind.READY:
            self.on_ready(name, epoch)
            self.on_output(name, 0, now)
        elif kind == AckKind.PROGRESS:
            return self.on_output(name, step, now)   # False: the slowest has not moved
        elif kind == AckKind.WAITING:
            self.on_waiting(name, epoch, message)
            return False      # nothing to grant: the timer checks the start
        elif kind == AckKind.ERROR:
            self.on_error(name, message)
        return True

    def on_ready(self, name: str, epoch: int) -> None:
        if epoch == self.epoch and name in self.progress and self.phase == Phase.STARTING:
            self.ready.add(name)
            self.waiting.pop(name, None)

    def on_waiting(self, name: str, epoch: int, what: str) -> None:
        """Take note that a participant is up at t_0 but not ready: it waits for ``what``."""
        if epoch == self.epoch and name in self.progress and self.phase == Phase.STARTING \
                and name not in self.ready:
            self.waiting[name] = what

    def waiting_report(self) -> str:
        """Say what the run waits for, each thing once with the participants that wait for it.

        For example ``publisher 'c' on /fes/stimulation (muscles, recorder wait for it)``.
        """
        waiters: dict[str, list[str]] = {}
        for name in self.protocol:
            for what in self.waiting.get(name, '').split('; '):
                if what and name not in self.ready:
                    waiters.setdefault(what, []).append(name)
        for name in self.names:
            # A lockstep controller no participant names (they wait for its output).
            if name in self.external and name not in self.ready and \
                    not any(repr(name) in what for what in waiters):
                waiters.setdefault(f'lockstep controller {name!r} (its Stimulation stamped '
                                   f't = 0)', [])
        parts = []
        for what, names in waiters.items():
            verb = 'waits' if len(names) == 1 else 'wait'
            parts.append(f'{what} ({", ".join(names)} {verb} for it)' if names else what)
        return '; '.join(parts)

    def not_up(self) -> list[str]:
        """Participants not heard from at t_0 at all (still loading, or not started)."""
        return [n for n in self.protocol if n not in self.ready and n not in self.waiting]

    def on_error(self, name: str, message: str) -> None:
        if self.phase not in (Phase.FINISHED, Phase.FAILED):
            self.phase = Phase.FAILED
            self.failure = (name, message)

    def on_done(self, name: str) -> None:
        self.done_acks.add(name)

    # -- services
    def pause(self) -> int:
        """Stop granting steps; returns the step the run will stop at."""
        self.paused = True
        self._pause_limit = self.permit
        return self.permit

    def resume(self, now: float) -> None:
        self.paused = False
        self._pause_limit = None
        self._rebase(now)

    def step_once(self) -> int:
        """While paused, allow one more step; returns the step the run will stop at."""
        if not self.paused:
            raise ValueError('step: the run is not paused')
        base = max(self._pause_limit or 0, self.permit)
        self._pause_limit = min(self.n_steps, base + 1)
        return self._pause_limit

    def reset(self, now: float) -> None:
        """Back to t_0 (a new epoch): participants reinitialise and report ready again."""
        self.epoch += 1
        self.failure = None
        self.failed_to_start = False
        self._begin(now)

    # -- state
    @property
    def slowest(self) -> int:
        """Step every participant has reached (their outputs are all stamped >= it)."""
        return max(0, min(self.progress.values()))

    def missing(self) -> list[str]:
        return [n for n in self.names if n not in self.ready]

    def _check_start(self, now: float) -> None:
        """Fail a start that takes too long, counted from when every participant is up.

        So loading and compiling (a first run: some 15 s) do not count.
        """
        not_up = self.not_up()
        if self.up_since is None and not not_up:
            self.up_since = now
        if self.up_since is not None and now - self.up_since > self.startup_timeout_s:
            missing = self.missing()
            self.on_error(missing[0], f'waiting for {self.waiting_report()} for '
                          f'{self.startup_timeout_s:g} s after every node was up')
            self.failed_to_start = True
        elif self.up_since is None and now - self._phase_since > self.load_timeout_s:
            self.on_error(not_up[0], f'not started after {self.load_timeout_s:g} s: no word '
                          f'from {", ".join(repr(n) for n in not_up)} (not started, or still '
                          f'loading)')
            self.failed_to_start = True

    def _rebase(self, now: float) -> None:
        self._sim_ref = float(self.slowest)
        self._wall_ref = now

    def update(self, now: float, dt: float) -> bool:
        """Advance the phase, the permit and stall detection; True if the permit changed."""
        if self.phase == Phase.STARTING:
            if not self.missing():
                self.phase = Phase.RUNNING
                self.run_started = now
                for n in self.names:
                    self.progress[n] = max(self.progress[n], 0)
                    self._last_change[n] = now
                    self._last_heard[n] = now
                self._rebase(now)
            else:
                self._check_start(now)
                return False
        if self.phase != Phase.RUNNING:
            return False
        low = self.slowest
        if low >= self.n_steps:
            self.phase = Phase.FINISHED
            return False
        cap = self.n_steps
        if self._pause_limit is not None:
            cap = min(cap, self._pause_limit)
        if self.realtime_factor > 0.0:
            allowed = self._sim_ref + self.realtime_factor * (now - self._wall_ref) / dt
            cap = min(cap, int(math.floor(allowed + 1e-9)))
        target = min(cap, low + self.window)
        changed = False
        quantum = max(1, self.window // 2)
        if target > self.permit and (target - self.permit >= quantum or target == cap):
            for n in self.names:
                if self.progress[n] >= self.permit:
                    self._last_change[n] = now    # it was waiting for this permit
            # Whole quanta (or up to the cap): the same permits however the
            # acknowledgements were grouped, so the same outputs (determinism).
            self.permit = target if target == cap else \
                self.permit + (target - self.permit) // quantum * quantum
            changed = True
        stalled = [n for n in self.names if self.progress[n] < self.permit
                   and now - self._last_change[n] > self.timeout_s]
        if stalled:
            # Who waits for whom is not known here: a participant that has sent
            # nothing at all is the one that stopped, the others wait for it (of
            # several silent ones, the first to fall silent).
            silent = [n for n in self.names if n not in self.external
                      and now - self._last_heard[n] > self.timeout_s]
            first = (min(silent, key=lambda n: (self._last_heard[n], self.progress[n]))
                     if silent else min(stalled, key=lambda n: self.progress[n]))
            self.on_error(first, f'stopped answering: no output after t = '
                          f'{self.progress[first] * dt:.6g} s for {self.timeout_s:g} s '
                          f'(permitted up to t = {self.permit * dt:.6g} s)')
        return changed
