"""The example controller's core (no rclpy): what it answers, when, and its one report."""

import pytest

from fes_sim.sim.lockstep.controller import ControllerCore, JointSample, Reply, ReplyKind
from fes_sim.sim.lockstep.coordinator import PermitCommand

STEP_S = 1e-3
MS = 1_000_000      # ns


class AngleController:
    """A controller whose command is the knee angle as pulse width; it fails on a NaN angle."""

    def __init__(self) -> None:
        self.last_ns = None
        self.resets = 0

    def observes(self, names, positions, velocities) -> bool:
        return 'knee' in names

    def is_repeat(self, stamp_ns: int) -> bool:
        return stamp_ns == self.last_ns

    def command(self, stamp_ns, names, positions, velocities):
        self.last_ns = stamp_ns
        angle = positions[list(names).index('knee')]
        if angle != angle:
            raise ValueError('angle is not a number')
        return (['quadriceps'], [angle], [0.05], [20.0])

    def reset(self) -> None:
        self.last_ns = None
        self.resets += 1


def knee(step: int, angle: float) -> JointSample:
    return JointSample(step * MS, ['hip', 'knee'], [0.0, angle], [0.0, 0.0])


def core_of(lockstep: bool) -> tuple[ControllerCore, list]:
    failures: list[str] = []
    return ControllerCore(AngleController(), lockstep, STEP_S, failures.append), failures


def test_lockstep_answers_each_step_once_and_repeats_a_step_uncounted():
    core, _ = core_of(lockstep=True)
    assert core.on_joint_state(knee(0, 0.1)) == Reply(ReplyKind.COMMAND, 0, (
        ['quadriceps'], [0.1], [0.05], [20.0]))
    assert core.on_joint_state(knee(0, 0.1)) == Reply(ReplyKind.REPEAT, 0)
    assert core.on_joint_state(knee(1, 0.2)).command[1] == [0.2]
    assert core.repeats == 1


def test_a_joint_state_the_controller_does_not_observe_gets_no_answer():
    core, _ = core_of(lockstep=True)
    assert core.on_joint_state(JointSample(0, ['hip'], [0.0], [0.0])) is None
    assert core.repeats == 0 and core.controller.last_ns is None


def test_a_failing_controller_is_reported_once_and_answered_with_no_change():
    core, failures = core_of(lockstep=True)
    for step in range(3):
        assert core.on_joint_state(knee(step, float('nan'))) == Reply(ReplyKind.COMMAND,
                                                                      step * MS, None)
    assert failures == ['angle is not a number; holding the last command'] and core.failed


def test_free_running_answers_the_latest_joint_state_once_the_run_started():
    core, failures = core_of(lockstep=False)
    assert core.on_joint_state(knee(0, 0.1)) is None and core.latest == knee(0, 0.1)
    assert core.on_timer() is None                          # before the first ADVANCE
    assert not core.on_permit(0, PermitCommand.ADVANCE)
    assert core.on_timer() == Reply(ReplyKind.COMMAND, 0, (['quadriceps'], [0.1], [0.05],
                                                           [20.0]))
    assert core.on_timer() is None                          # that stamp is answered
    core.on_joint_state(knee(5, float('nan')))
    assert core.on_timer() is None and len(failures) == 1   # silence: the command goes stale


def test_a_reset_permit_stops_free_running_answers_and_restarts_the_controller():
    core, _ = core_of(lockstep=False)
    core.on_permit(0, PermitCommand.ADVANCE)
    core.on_joint_state(knee(0, 0.1))
    assert not core.on_permit(1, PermitCommand.RESET)
    assert core.controller.resets == 1 and core.epoch == 1 and core.on_timer() is None


@pytest.mark.parametrize('lockstep', [True, False])
def test_the_end_is_reported_once_and_nothing_is_answered_after_it(lockstep):
    core, _ = core_of(lockstep)
    core.on_permit(0, PermitCommand.ADVANCE)
    core.on_joint_state(knee(0, 0.1))
    assert core.on_run_over(3 * MS) == 3
    assert not core.on_permit(2, PermitCommand.DONE) and core.on_run_over(3 * MS) is None
    assert core.epoch == 2 and core.reported
    assert core.on_joint_state(knee(4, 0.1)) is None and core.on_timer() is None


def test_a_done_permit_is_the_report_when_it_comes_first():
    core, _ = core_of(lockstep=True)
    assert core.on_permit(0, PermitCommand.DONE)
    assert core.on_run_over(0) is None
