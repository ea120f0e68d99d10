"""The coordinator's run beyond the protocol: services, /clock ticks, run state, the end.

Pure: the coordinator node (:mod:`fes_sim.ros.nodes.coordinator`) holds one
:class:`RunControl` around its :class:`~fes_sim.sim.lockstep.coordinator.CoordinatorCore`
and its :class:`~fes_sim.sim.lockstep.run_report.RunReport`, asks it what is due
and publishes that. All times ``now`` are wall seconds (time.monotonic()).
"""

from dataclasses import dataclass
import enum
from typing import Optional

from fes_sim.sim.lockstep.coordinator import CoordinatorCore, Phase
from fes_sim.sim.lockstep.run_report import RunReport

# The run states of fes_sim_msgs/RunState (its constants: the same strings).
STARTING = 'starting'
RUNNING = 'running'
PAUSED = 'paused'
FINISHED = 'finished'
FAILED = 'failed'

# While a participant is behind the permit, the permit is sent again this often (s, wall).
PERMIT_RESEND_S = 0.25


def update_period_s(dt: float, realtime_factor: float) -> float:
    """Return how often the coordinator looks at its core unprompted (s, wall).

    Every 0.1 s as fast as possible (acknowledgements prompt it); paced, every
    step's wall time (dt / realtime_factor), between 1 ms and 0.1 s.
    """
    return 0.1 if realtime_factor == 0.0 else min(0.1, max(1e-3, dt / realtime_factor))


class After(enum.Enum):
    """What the coordinator does once a service has answered."""

    NOTHING = 'nothing'
    UPDATE = 'update'      # grant what the change allows
    RESTART = 'restart'    # the run went back to t_0: announce it


@dataclass(frozen=True)
class Reply:
    """A service's answer (std_srvs/Trigger) and what follows it.

    ``log``: the message is also worth a line in the coordinator's log.
    """

    success: bool
    message: str
    log: bool = False
    after: After = After.NOTHING


class RunControl:
    """Services, /clock ticks, run-state changes and the end of one coordinated run.

    dt: the step (s). clock_every: /clock ticks at every multiple of this many
    steps passed, and at the end. done_wait_s / failed_done_wait_s: how long,
    once the run is over, to wait for every participant's DONE (s, wall),
    after a finished / failed run.
    """

    def __init__(self, core: CoordinatorCore, report: RunReport, dt: float, *,
                 clock_every: int, done_wait_s: float, failed_done_wait_s: float) -> None:
        if clock_every < 1:
            raise ValueError(f'coordinator: clock_every must be >= 1 step, got {clock_every}')
        self.core, self.report, self.dt = core, report, dt
        self.clock_every = clock_every
        # How long to wait for the participants' DONE (s, wall): after a finished, a failed run.
        self._done_waits = (done_wait_s, failed_done_wait_s)
        self.permit_sent = 0.0       # wall time of the latest permit sent
        self.clock_step = -1         # step of the latest /clock tick (-1: none in this epoch)
        self.run_state = ''          # the latest run state published ('': none yet)
        self.closing_since: Optional[float] = None

    # -- services (fes/pause, fes/resume, fes/step, fes/reset)
    def pause(self, now: float) -> Reply:
        """Stop granting steps."""
        k = self.core.pause()
        return Reply(True, f'paused at t = {k * self.dt:.6g} s', log=True)

    def resume(self, now: float) -> Reply:
        """Grant steps again, paced from now."""
        self.core.resume(now)
        return Reply(True, f'resumed at t = {self.core.slowest * self.dt:.6g} s', log=True,
                     after=After.UPDATE)

    def step(self, now: float) -> Reply:
        """While paused, grant one more step."""
        try:
            k = self.core.step_once()
        except ValueError as err:
            return Reply(False, str(err))
        return Reply(True, f'stepping to t = {k * self.dt:.6g} s', after=After.UPDATE)

    def reset(self, now: float) -> Reply:
        """Go back to t_0 (a new epoch), unless the run is over."""
        if self.core.phase in (Phase.FINISHED, Phase.FAILED):
            return Reply(False, f'the run is {self.core.phase.value}')
        self.core.reset(now)
        self.clock_step = -1
        self.report.run_wall = None
        return Reply(True, f'reset to t = 0 (run {self.core.epoch})', log=True,
                     after=After.RESTART)

    # -- what is due
    def permit_due(self, now: float) -> bool:
        """Advance the core; whether to send the permit (a new one, or the same again).

        Permits are volatile: one a participant's late-matched subscription
        missed would leave it waiting, so while a participant is behind the
        permit it goes out again every PERMIT_RESEND_S (the same permit again
        is harmless).
        """
        core = self.core
        due = core.update(now, self.dt) or (
            core.phase == Phase.RUNNING and core.permit > 0
            and now - self.permit_sent > PERMIT_RESEND_S
            and any(k < core.permit for k in core.progress.values()))
        if core.run_started is not None and self.report.run_wall is None:
            self.report.run_wall = core.run_started
        return due

    def clock_ticks(self) -> list[int]:
        """Return the steps whose /clock is due now, in order (and take them as sent).

        Every multiple of ``clock_every`` steps the slowest participant has
        passed, and the end: the same ticks however the acknowledgements came
        (determinism).
        """
        core = self.core
        if core.phase not in (Phase.RUNNING, Phase.FINISHED):
            return []
        slowest = core.slowest
        first = (self.clock_step // self.clock_every + 1) * self.clock_every
        ticks = list(range(first, slowest + 1, self.clock_every))
        if slowest >= core.n_steps and slowest > (ticks[-1] if ticks else self.clock_step):
            ticks.append(slowest)
        if ticks:
            self.clock_step = ticks[-1]
        return ticks

    def state_now(self) -> str:
        """Return the run state (fes_sim_msgs/RunState) the core is in."""
        phase = self.core.phase
        if phase == Phase.RUNNING:
            return PAUSED if self.core.paused else RUNNING
        return {Phase.STARTING: STARTING, Phase.FINISHED: FINISHED, Phase.FAILED: FAILED}[phase]

    def run_state_change(self, state: str = '', message: str = '') -> Optional[tuple[str, str]]:
        """Return (state, message) to publish if the run state changed, else None.

        ``state``: '' for the core's (:meth:`state_now`). A failure without a
        message names the participant that failed and why.
        """
        state = state or self.state_now()
        if state == self.run_state:
            return None
        if state == FAILED and not message and self.core.failure:
            name, reason = self.core.failure
            message = f'node {name!r}: {reason}'
        self.run_state = state
        return state, message

    def progress_text(self, now: float) -> str:
        """Return what to write on stderr now, while the run starts or goes ('' for nothing).

        While starting: the progress line once, then what the run waits for
        (once each, :meth:`RunReport.waiting_note`); while running: the
        progress line when one is due.
        """
        core, report = self.core, self.report
        if core.phase == Phase.STARTING:
            text = ''
            if not report.starting_shown:
                report.starting_shown = True
                text = report.progress(now, final=True)
            note = report.waiting_note(now)
            return text + (note + '\n' if note else '')
        if core.phase == Phase.RUNNING and report.progress_due(now):
            return report.progress(now)
        return ''

    # -- the end
    def failure_line(self) -> str:
        """Return the line on stderr that says why the run failed."""
        name, reason = self.core.failure
        if self.core.failed_to_start:
            # One line: the run never started; the reason names what it waited for.
            return f'fes-sim: error: the run did not start: {reason} (--startup-timeout)'
        return f'fes-sim: error: node {name!r}: {reason}'

    def close(self, now: float) -> None:
        """Take note that the run is over and the DONE permit went out."""
        self.closing_since = now

    def end(self, now: float, show_progress: bool, ok: bool) -> tuple[str, str, dict]:
        """Close the run (:meth:`close`); return what it says: (stderr text, log line, summary).

        stderr text: the final progress line if ``show_progress`` and the run
        started, else ''; log line: :func:`done_line` if the run ended ``ok``,
        else ''; summary: :meth:`RunReport.summary`.
        """
        self.close(now)
        summary = self.report.summary(now)
        progress = self.report.progress(now, final=True) \
            if show_progress and not self.core.failed_to_start else ''
        return progress, done_line(summary) if ok else '', summary

    def closing_over(self, now: float, failed: bool) -> bool:
        """Whether the coordinator may exit: every participant acknowledged, or waited enough."""
        wait = self._done_waits[1 if failed else 0]
        return set(self.core.protocol) <= self.core.done_acks or \
            now - self.closing_since > wait


def done_line(summary: dict) -> str:
    """Return the coordinator's log line at the end of a finished run, from its summary."""
    return (f'done: {summary["simulated_s"]:g} s simulated in {summary["wall_s"]:.3f} s '
            f'({summary["realtime_factor"]:.3g}x real time, '
            f'{summary["wall_per_step_us"]:.0f} us per step)')
