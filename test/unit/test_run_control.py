"""The coordinator's run beyond the protocol (RunControl): services, /clock ticks, run state."""

import pytest

from fes_sim.sim.lockstep.coordinator import AckKind, CoordinatorCore, Phase
from fes_sim.sim.lockstep.run_control import (After, done_line, FAILED, PAUSED, PERMIT_RESEND_S,
                                              RunControl, RUNNING, STARTING, update_period_s)
from fes_sim.sim.lockstep.run_report import RunReport

DT = 1e-3


def control(n_steps: int = 100, **core_options) -> RunControl:
    core = CoordinatorCore(['muscles', 'body'], n_steps, **core_options)
    return RunControl(core, RunReport(core, DT, tty=False, now=0.0), DT, clock_every=32,
                      done_wait_s=4.0, failed_done_wait_s=0.5)


def start(run: RunControl, now: float = 0.0) -> None:
    for name in ('muscles', 'body'):
        run.core.on_ack(name, AckKind.READY, 0, 0, '', now)
    assert run.permit_due(now) and run.core.phase == Phase.RUNNING


def test_the_services_answer_with_the_simulated_time_and_what_follows():
    run = control(window=4)
    start(run)
    refused = run.step(0.0)
    assert not refused.success and refused.message == 'step: the run is not paused'
    assert refused.after == After.NOTHING
    paused = run.pause(0.0)
    assert paused.success and paused.message == 'paused at t = 0.004 s' and paused.log
    stepped = run.step(0.0)
    assert stepped.success and stepped.message == 'stepping to t = 0.005 s'
    assert stepped.after == After.UPDATE and not stepped.log
    resumed = run.resume(1.0)
    assert resumed.message == 'resumed at t = 0 s' and resumed.after == After.UPDATE


def test_a_reset_starts_a_new_epoch_unless_the_run_is_over():
    run = control()
    start(run)
    assert run.clock_ticks() == [0]
    reply = run.reset(1.0)
    assert reply.success and reply.message == 'reset to t = 0 (run 1)'
    assert reply.after == After.RESTART and run.core.epoch == 1 and run.clock_step == -1
    assert run.report.run_wall is None and run.core.phase == Phase.STARTING
    run.core.on_error('body', 'broken')
    refused = run.reset(2.0)
    assert not refused.success and refused.message == 'the run is failed'


def test_clock_ticks_at_every_multiple_passed_and_at_the_end_however_acks_came():
    run = control(n_steps=70)
    start(run)
    assert run.clock_ticks() == [0] and run.clock_ticks() == []
    run.core.progress.update({'muscles': 70, 'body': 65})
    assert run.clock_ticks() == [32, 64]
    run.core.progress['body'] = 70
    assert run.clock_ticks() == [70]
    in_one = control(n_steps=70)
    start(in_one)
    in_one.core.progress.update({'muscles': 70, 'body': 70})
    assert in_one.clock_ticks() == [0, 32, 64, 70]


def test_no_clock_while_starting():
    assert control().clock_ticks() == []


def test_the_run_state_goes_out_once_per_change_and_a_failure_names_the_node():
    run = control()
    assert run.run_state_change() == (STARTING, '') and run.run_state_change() is None
    start(run)
    assert run.run_state_change() == (RUNNING, '')
    run.pause(0.0)
    assert run.run_state_change() == (PAUSED, '')
    run.core.on_error('body', 'step failed')
    assert run.run_state_change() == (FAILED, "node 'body': step failed")
    assert run.failure_line() == "fes-sim: error: node 'body': step failed"


def test_an_explicit_state_and_message_are_published_as_given():
    run = control()
    assert run.run_state_change(FAILED, 'stopped') == (FAILED, 'stopped')


def test_the_permit_goes_out_again_while_a_participant_is_behind_it():
    run = control(window=4)
    start(run)
    run.permit_sent = 0.0
    assert not run.permit_due(PERMIT_RESEND_S / 2)
    assert run.permit_due(PERMIT_RESEND_S * 1.5)
    assert run.report.run_wall == 0.0


def test_closing_waits_for_every_participant_or_its_time():
    run = control()
    run.close(10.0)
    assert not run.closing_over(11.0, failed=False)
    assert run.closing_over(10.6, failed=True)
    run.core.on_ack('muscles', AckKind.DONE, 5, 0, '', 11.0)     # any epoch
    run.core.on_ack('body', AckKind.DONE, 0, 0, '', 11.0)
    assert run.closing_over(11.0, failed=False)


def test_the_progress_text_while_starting_then_running():
    run = control()
    assert run.progress_text(0.0) == 'fes-sim: t = 0.000 / 0.100 s, starting\n'
    assert run.progress_text(0.1) == ''
    start(run, 1.0)
    run.core.progress.update({'muscles': 50, 'body': 50})
    assert run.progress_text(10.0) == 'fes-sim: t = 0.050 / 0.100 s, 0.00556x real time\n'


def test_acknowledgements_of_an_old_epoch_count_only_as_done():
    core = CoordinatorCore(['muscles'], 10)
    assert not core.on_ack('muscles', AckKind.READY, 3, 0, '', 0.0)
    assert 'muscles' not in core.ready
    assert not core.on_ack('muscles', AckKind.WAITING, 0, 0, 'joint state', 0.0)
    assert core.waiting == {'muscles': 'joint state'}
    assert core.on_ack('muscles', AckKind.ERROR, 0, 0, 'bad', 0.0)
    assert core.failure == ('muscles', 'bad')


def test_the_done_line_and_bad_clock_period():
    assert done_line({'simulated_s': 2.0, 'wall_s': 0.5, 'realtime_factor': 4.0,
                      'wall_per_step_us': 250.0}) == \
        'done: 2 s simulated in 0.500 s (4x real time, 250 us per step)'
    core = CoordinatorCore(['body'], 10)
    with pytest.raises(ValueError, match='clock_every'):
        RunControl(core, RunReport(core, DT, False, 0.0), DT, clock_every=0, done_wait_s=1.0,
                   failed_done_wait_s=1.0)


def test_the_end_of_a_finished_run_says_its_progress_done_line_and_summary():
    run = control(n_steps=100)
    start(run, 1.0)
    run.core.progress.update({'muscles': 100, 'body': 100})
    progress, line, summary = run.end(1.5, show_progress=True, ok=True)
    assert run.closing_since == 1.5
    assert progress == 'fes-sim: t = 0.100 / 0.100 s, 0.2x real time\n'
    assert line == 'done: 0.1 s simulated in 0.500 s (0.2x real time, 5000 us per step)'
    assert summary['steps'] == 100 and summary['status'] == 'finished'
    assert run.end(1.5, show_progress=False, ok=False)[:2] == ('', '')


def test_a_run_that_never_started_ends_without_a_progress_line():
    run = control(startup_timeout_s=1.0)
    run.core.up_since = 0.0
    run.permit_due(5.0)
    assert run.core.failed_to_start
    assert run.end(5.0, show_progress=True, ok=False)[:2] == ('', '')


def test_the_update_period_follows_the_pace_within_bounds():
    assert update_period_s(1e-3, 0.0) == 0.1
    assert update_period_s(1e-3, 0.5) == 2e-3
    assert update_period_s(1e-3, 10.0) == 1e-3
    assert update_period_s(0.5, 1.0) == 0.1
