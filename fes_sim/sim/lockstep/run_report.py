"""What the coordinator tells its user: progress lines, what the start waits for, a summary.

Pure: the coordinator node passes its :class:`fes_sim.sim.lockstep.coordinator.CoordinatorCore`
and the wall time (s) and writes the lines where they go (stderr).
"""

import json
from pathlib import Path
from typing import Any, Optional

from fes_sim.sim.lockstep.coordinator import CoordinatorCore

# Progress lines: on a terminal one line redrawn this often, else one line per period (s, wall).
PROGRESS_TTY_S = 0.25
PROGRESS_LOG_S = 5.0
# What the run waits for is shown once it has waited this long for the same thing
# (s, wall): discovery alone takes a moment.
WAITING_NOTE_S = 1.0


class RunReport:
    """The progress of one run in words; ``tty``: lines are redrawn in place."""

    def __init__(self, core: CoordinatorCore, dt: float, tty: bool, now: float) -> None:
        self.core = core
        self.dt = dt
        self.tty = tty
        self.run_wall: Optional[float] = None     # wall time of the run's first permit
        self._last_progress = now
        self.starting_shown = False
        self._waiting_shown = ''
        self._waiting_since: tuple[str, float] = ('', 0.0)

    def _wall_s(self, now: float) -> float:
        return now - self.run_wall if self.run_wall is not None else 0.0

    def progress_due(self, now: float) -> bool:
        """Whether a progress line is due (after step 0: its line says "starting")."""
        period = PROGRESS_TTY_S if self.tty else PROGRESS_LOG_S
        return self.core.slowest > 0 and now - self._last_progress >= period

    def progress(self, now: float, final: bool = False) -> str:
        """Return the progress line to write now (redrawn on a terminal, else one line)."""
        self._last_progress = now
        core = self.core
        t = core.slowest * self.dt
        wall = self._wall_s(now)
        rtf = f'{t / wall:.3g}x real time' if wall > 0 else 'starting'
        state = ' (paused)' if core.paused else ''
        line = f'fes-sim: t = {t:.3f} / {core.n_steps * self.dt:.3f} s, {rtf}{state}'
        if self.tty:
            return '\r' + line.ljust(70) + ('\n' if final else '')
        return line + '\n'

    def waiting_note(self, now: float) -> str:
        """Return what the start waits for, once it has waited WAITING_NOTE_S for it ('' else).

        Each such report is given once.
        """
        core = self.core
        report = core.waiting_report() if core.up_since is not None else ''
        if report != self._waiting_since[0]:
            self._waiting_since = (report, now)
        elif report and report != self._waiting_shown and \
                now - self._waiting_since[1] >= WAITING_NOTE_S:
            self._waiting_shown = report
            return (f'fes-sim: waiting for {report}; the run fails if it has not started '
                    f'{core.startup_timeout_s:g} s after every node was up (--startup-timeout)')
        return ''

    def start_line(self, realtime_factor: float) -> str:
        """Return the coordinator's log line at the start: steps, participants, pace."""
        core = self.core
        external = [n for n in core.names if n in core.external]
        return (f'{core.n_steps} steps of {self.dt:g} s; participants {list(core.protocol)}'
                + (f', lockstep external {external}' if external else '')
                + (f'; real-time factor {realtime_factor:g}' if realtime_factor else
                   '; as fast as possible'))

    def summary(self, now: float) -> dict[str, Any]:
        """Return the run's steps, times and failure, for ``fes-sim run --summary``.

        ``first_step_wall_s``: the wall clock of the first step's permit
        (``time.monotonic()``, s; comparable between the processes of one
        machine, so that a launcher can time its start-up; None if the run
        never started).
        """
        core = self.core
        steps = core.slowest
        wall = self._wall_s(now)
        return {'status': 'failed' if core.failure else 'finished', 'steps': steps,
                'step_s': self.dt, 'simulated_s': steps * self.dt, 'wall_s': wall,
                'wall_per_step_us': wall / steps * 1e6 if steps else 0.0,
                'realtime_factor': steps * self.dt / wall if wall > 0 else 0.0,
                'failed_node': core.failure[0] if core.failure else '',
                'failure': core.failure[1] if core.failure else '',
                'first_step_wall_s': self.run_wall}


def write_summary(path: str, summary: dict[str, Any]) -> None:
    """Write a run's :meth:`RunReport.summary` to ``path`` as JSON (``fes-sim run --summary``)."""
    Path(path).write_text(json.dumps(summary, indent=1) + '\n')
