"""The coordinator's words to its user (RunReport): progress lines, waiting notes, the summary."""

import json

from fes_sim.sim.lockstep.coordinator import CoordinatorCore
from fes_sim.sim.lockstep.run_report import (PROGRESS_LOG_S, RunReport, WAITING_NOTE_S,
                                             write_summary)


def test_the_summary_and_progress_line_of_a_run_of_known_progress():
    core = CoordinatorCore(['muscles', 'body'], 2000)
    report = RunReport(core, 1e-3, tty=False, now=0.0)
    assert report.progress(1.0) == 'fes-sim: t = 0.000 / 2.000 s, starting\n'
    core.progress.update({'muscles': 1000, 'body': 500})
    report.run_wall = 10.0
    assert report.progress(10.25) == 'fes-sim: t = 0.500 / 2.000 s, 2x real time\n'
    summary = report.summary(10.25)
    assert summary['steps'] == 500 and summary['status'] == 'finished'
    assert summary['wall_s'] == 0.25 and summary['realtime_factor'] == 2.0
    assert summary['wall_per_step_us'] == 500.0 and summary['first_step_wall_s'] == 10.0


def test_progress_lines_are_due_once_per_period_and_redrawn_on_a_terminal():
    core = CoordinatorCore(['body'], 100)
    report = RunReport(core, 1e-3, tty=True, now=0.0)
    core.progress['body'] = 10
    assert report.progress_due(0.3) and report.progress(0.3).startswith('\rfes-sim: t = 0.010')
    assert not report.progress_due(0.4)
    log = RunReport(core, 1e-3, tty=False, now=0.0)
    assert not log.progress_due(PROGRESS_LOG_S - 0.5) and log.progress_due(PROGRESS_LOG_S)


def test_what_the_start_waits_for_is_told_once_after_a_while():
    core = CoordinatorCore(['muscles'], 100)
    report = RunReport(core, 1e-3, tty=False, now=0.0)
    core.up_since = 0.0
    core.progress['muscles'] = 0
    core.waiting['muscles'] = "publisher 'c' on /fes/stimulation"
    assert report.waiting_note(0.0) == ''
    note = report.waiting_note(WAITING_NOTE_S)
    assert "publisher 'c' on /fes/stimulation" in note and '--startup-timeout' in note
    assert report.waiting_note(WAITING_NOTE_S + 5.0) == ''


def test_the_start_line_names_the_steps_participants_and_pace():
    core = CoordinatorCore(['muscles', 'body'], 2000, external=['controller'])
    report = RunReport(core, 1e-3, tty=False, now=0.0)
    assert report.start_line(0.0) == ("2000 steps of 0.001 s; participants ['muscles', 'body'], "
                                      "lockstep external ['controller']; as fast as possible")
    alone = RunReport(CoordinatorCore(['body'], 10), 1e-3, tty=False, now=0.0)
    assert alone.start_line(2.0) == \
        "10 steps of 0.001 s; participants ['body']; real-time factor 2"


def test_the_summary_file_is_the_summary_as_json(tmp_path):
    summary = RunReport(CoordinatorCore(['body'], 10), 1e-3, tty=False, now=0.0).summary(0.0)
    write_summary(str(tmp_path / 'summary.json'), summary)
    assert json.loads((tmp_path / 'summary.json').read_text()) == summary
