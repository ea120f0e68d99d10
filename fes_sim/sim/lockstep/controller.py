"""The example controller's side of the run, without ROS: what to answer, when, and its report.

The controller node (:mod:`fes_sim.ros.nodes.controller`) hands this core
every joint state, timer tick, permit and end of run; the core says what to
publish. What is computed from a joint state is the core's ``controller``
(:class:`Controller`: the PID or a policy, :mod:`fes_sim.ros.policy`).

- lockstep: one answer per joint state stamped t_k, stamped t_k. A joint
  state of a step already answered (a start-up repeat) is answered with the
  same message again (:attr:`ReplyKind.REPEAT`), not counted as published.
  When the controller fails, the answer has empty arrays (no change).
- free-running: the latest joint state is kept; each timer tick after the
  run started (the first ADVANCE permit) answers it, once per stamp. When
  the controller fails, nothing is sent (the command goes stale).
- The first failure of the controller is reported once (``on_failure``).
- The end of the run (a DONE permit, or the run state finished or failed)
  is reported once: after it nothing is answered, so that the count of
  published messages the report carries stays true.
"""

from dataclasses import dataclass
import enum
from typing import Callable, Optional, Protocol, Sequence

from fes_sim.sim.lockstep.coordinator import PermitCommand
from fes_sim.sim.lockstep.step_time import NS_PER_S

# A command: channels, pulse widths (s), intensities (A), frequencies (Hz).
Command = tuple[Sequence[str], Sequence[float], Sequence[float], Sequence[float]]


class Controller(Protocol):
    """What the core asks of the controller it drives (:mod:`fes_sim.ros.policy`)."""

    def observes(self, names: Sequence[str], positions: Sequence[float],
                 velocities: Sequence[float]) -> bool:
        """Whether a joint state (names, rad, rad/s) has what the controller needs."""

    def is_repeat(self, stamp_ns: int) -> bool:
        """Whether ``stamp_ns`` (ns) is the stamp of the step last answered."""

    def command(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float],
                velocities: Sequence[float]) -> Optional[Command]:
        """Return the command for a joint state; None: no change. ValueError if it fails."""

    def reset(self) -> None:
        """Start over (the run went back to t_0)."""


class ReplyKind(enum.Enum):
    """What the node publishes for a :class:`Reply`."""

    REPEAT = 'repeat'       # the message of the step again (a start-up repeat; not counted)
    COMMAND = 'command'     # a new message: the command, stamped ``stamp_ns``


@dataclass(frozen=True)
class Reply:
    """An answer to publish: its kind, stamp (ns) and command (None: empty arrays)."""

    kind: ReplyKind
    stamp_ns: int
    command: Optional[Command] = None


@dataclass(frozen=True)
class JointSample:
    """A joint state as the controller reads it: stamp (ns), names, positions (rad), velocities."""

    stamp_ns: int
    names: Sequence[str]
    positions: Sequence[float]
    velocities: Sequence[float]


class ControllerCore:
    """The controller node's state between messages (module docstring).

    lockstep: answer every joint state (else free-running on a timer).
    step_s: the exchange step (s), to turn the stamp of the run's end into a
    step. on_failure: called once, with the message, when the controller
    first raises ValueError.
    """

    def __init__(self, controller: Controller, lockstep: bool, step_s: float,
                 on_failure: Callable[[str], None]) -> None:
        self.controller = controller
        self.lockstep = lockstep
        self._step_ns = step_s * NS_PER_S
        self._on_failure = on_failure
        self.epoch = 0
        # Free-running: the latest joint state the controller observes.
        self.latest: Optional[JointSample] = None
        # Answers repeated for the start-up repeats of a joint state (not counted).
        self.repeats = 0
        self.failed = False
        self.reported = False
        # Free-running commands start with the run (the first ADVANCE permit): by then
        # the recorder is ready and records every one.
        self.running = False

    def on_joint_state(self, sample: JointSample) -> Optional[Reply]:
        """Take a joint state; return the lockstep answer (None: none, or free-running)."""
        if self.reported:
            return None         # the count went out: an answer now would not be in it
        if not self.controller.observes(sample.names, sample.positions, sample.velocities):
            return None
        if not self.lockstep:
            self.latest = sample
            return None
        if self.controller.is_repeat(sample.stamp_ns):
            self.repeats += 1
            return Reply(ReplyKind.REPEAT, sample.stamp_ns)
        # Past stop_after, or failed: empty arrays (no change), still one answer per step.
        return Reply(ReplyKind.COMMAND, sample.stamp_ns, self._command(sample))

    def on_timer(self) -> Optional[Reply]:
        """Free-running: the answer to the latest joint state, once per stamp (None: nothing)."""
        latest = self.latest
        if not self.running or self.reported or latest is None or \
                self.controller.is_repeat(latest.stamp_ns):
            return None
        command = self._command(latest)
        # None: silence, the muscles let the command go stale.
        return None if command is None else Reply(ReplyKind.COMMAND, latest.stamp_ns, command)

    def on_permit(self, epoch: int, command: PermitCommand) -> bool:
        """Take a permit; True if it ends the run and the report is due now (once)."""
        self.epoch = epoch
        if command is PermitCommand.DONE:
            return self._report_due()
        if command is PermitCommand.ADVANCE:
            self.running = True
        elif command is PermitCommand.RESET:
            self.running = False
            self.controller.reset()
        return False

    def on_run_over(self, stamp_ns: int) -> Optional[int]:
        """Take the end of the run at ``stamp_ns`` (ns); return its step if the report is due."""
        return int(round(stamp_ns / self._step_ns)) if self._report_due() else None

    def _report_due(self) -> bool:
        if self.reported:
            return False
        self.reported = True
        return True

    def _command(self, sample: JointSample) -> Optional[Command]:
        try:
            return self.controller.command(sample.stamp_ns, sample.names, sample.positions,
                                           sample.velocities)
        except ValueError as err:
            if not self.failed:
                self.failed = True
                self._on_failure(f'{err}; holding the last command')
            return None
