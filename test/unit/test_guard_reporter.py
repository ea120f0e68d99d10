"""The muscle node's throttling of guard lines and reports; the participant cores' protocol."""

import math

import pytest

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.sim.lockstep.cores import (BodyCore, MuscleCore, ParticipantCore, RecorderCore,
                                        StimulatorCore)
from fes_sim.sim.lockstep.guard_reporter import GuardReporter, Level
from fes_sim.stimulation.guard import ChannelLimits, check, GuardCounts

LIMITS = {'q': ChannelLimits(pw_max_s=500e-6, i_max_a=0.1, f_max_hz=100.0)}
NAN = check(['q'], [math.nan], [0.05], [40.0], LIMITS)       # rejected: not finite
CLAMPED = check(['q'], [900e-6], [0.05], [40.0], LIMITS)     # pulse width clamped


def test_the_guard_verdicts_used_here_are_a_rejection_and_a_clamp():
    assert not NAN.accepted and NAN.rejection is not None
    assert CLAMPED.accepted and CLAMPED.clamped


def test_one_line_per_kind_per_log_period_then_the_count_of_those_not_logged():
    reporter = GuardReporter(log_every_s=1.0, report_every_s=0.1)
    log, _ = reporter.on_problem('ctl', NAN, now=10.0)
    assert log.error and len(log.lines) == 1
    assert log.lines[0].startswith("stimulation from 'ctl' rejected: ")
    assert 'more like it' not in log.lines[0]
    for now in (10.2, 10.4, 10.6):
        assert reporter.on_problem('ctl', NAN, now)[0] is None
    # Another kind has its own period.
    clamp, _ = reporter.on_problem('ctl', CLAMPED, now=10.7)
    assert not clamp.error and clamp.lines == tuple(
        f"stimulation from 'ctl': {line}" for line in CLAMPED.clamped)
    log, _ = reporter.on_problem('ctl', NAN, now=11.0)
    assert log.lines[0].endswith(' (3 more like it since the last line)')


def test_reports_go_out_at_most_once_per_period_and_the_held_one_at_the_next_step():
    reporter = GuardReporter(log_every_s=1.0, report_every_s=0.1)
    counts = GuardCounts()
    assert reporter.on_problem('ctl', NAN, now=5.0)[1]       # the first: at once
    reporter.status(counts, now=5.0)
    assert not reporter.on_problem('ctl', NAN, now=5.05)[1]  # within the period: held
    assert not reporter.report_due(5.09)
    assert reporter.report_due(5.125)
    reporter.status(counts, now=5.125)
    assert not reporter.report_due(5.5)                     # nothing held any more


@pytest.mark.parametrize('verdicts, stale, level', [
    ((), 0, Level.OK), ((CLAMPED,), 0, Level.WARN), ((), 1, Level.WARN),
    ((CLAMPED, NAN), 0, Level.ERROR)])
def test_the_report_level_is_the_worst_problem_seen(verdicts, stale, level):
    reporter = GuardReporter()
    counts = GuardCounts()
    for verdict in verdicts:
        counts.add(verdict, 'ctl')
    if stale:
        assert reporter.on_switched_off(['q'], 1.25) == 'q at t = 1.25 s'
    status = reporter.status(counts, now=0.0)
    assert status.level == level
    values = dict(status.values)
    assert values['stale_switched_off'] == str(stale)
    assert status.message == (counts.last_problem or reporter.last_stale or 'no problem')


def test_every_participant_core_has_the_protocol_the_node_uses():
    swing_up = scenario.load(config_dir() / 'swing_up.yaml')
    cores = [MuscleCore(swing_up), BodyCore(swing_up), StimulatorCore(swing_up),
             RecorderCore(swing_up)]
    names = [n for n in dir(ParticipantCore) if not n.startswith('_')]
    assert set(names) >= {'ready_to_start', 'ready', 'missing_inputs', 'advance', 'reset'}
    for core in cores:
        assert core.k == 0
        assert isinstance(core.ready_to_start(), bool)
        assert isinstance(core.missing_inputs(), list)
        for name in names:
            assert callable(getattr(core, name)), (type(core).__name__, name)
