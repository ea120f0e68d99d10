"""Faults during a co-simulated run (docs/faults.md).

Each test starts ``fes-sim run`` (every node its own process, recording to
an MCAP file, paced at real time so that it is still running), waits until
the recording on disk holds joint states, then interrupts or kills a process:

- SIGINT or SIGTERM to ``fes-sim run``: every process exits within 5 s, the
  exit code is 130 or 143, the recording is finalised;
- SIGKILL of one participant: the run stops within 2 s with exit code 1 and
  an error naming the node; the recording is finalised (the recorder itself
  excepted) and holds at least everything that was on disk at the kill;
- SIGKILL of the recorder: its file reads back to its last complete chunk;
- SIGKILL of `fes-sim run` itself: its nodes stop and the recording is finalised;
- SIGSTOP of a node (hung): the coordinator names it after --timeout (2 s).

SIGINT and SIGTERM of a run with a process per node, and SIGKILL of the body,
are rows of README.md's exit-code table: test_exit_codes.py runs them, with
the same checks (process_helpers.RealTimeRun). Every test checks, by pid,
that no process of the run is left.
"""

import os
import signal
import time

import pytest

from process_helpers import RealTimeRun, running

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


@pytest.fixture
def run(tmp_path, request):
    r = RealTimeRun(tmp_path, single_process=getattr(request, 'param', '') == 'single-process')
    try:
        yield r
    finally:
        r.cleanup()


@pytest.mark.parametrize('run', ['single-process'], indirect=True)
@pytest.mark.parametrize('sig, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=['SIGINT', 'SIGTERM'])
def test_interrupt_stops_every_process_and_finalises_the_recording(run, sig, code):
    assert run.interrupt(sig) == code, run.stderr()


@pytest.mark.parametrize('victim', ['stimulator', 'muscles', 'coordinator'])
def test_killed_participant_ends_the_run_naming_it(run, victim):
    assert run.kill_node(victim) == 1, run.stderr()


def test_killed_recorder_leaves_a_file_readable_to_its_last_chunk(run):
    run.wait_until_recording()
    on_disk = run.snapshot_count()
    os.kill(run.nodes['recorder'], signal.SIGKILL)
    exit_code, took = run.wait_exit(2.0)
    print(f'SIGKILL recorder: fes-sim run ended {took:.2f} s after the kill')
    err = run.stderr()
    assert exit_code == 1, err
    assert "node 'recorder'" in err and 'SIGKILL' in err
    assert 'Traceback' not in err, err
    run.assert_none_left()
    t = run.assert_recording(complete=False, at_least=on_disk)
    assert t[-1] > 0.0


def test_killed_launcher_takes_its_nodes_with_it(run):
    """SIGKILL of ``fes-sim run`` itself: its nodes stop and the recording is finalised.

    The nodes get SIGTERM from the kernel (PR_SET_PDEATHSIG) and stop cleanly.
    """
    run.wait_until_recording()
    on_disk = run.snapshot_count()
    run.proc.kill()
    start = time.monotonic()
    while any(running(p) for p in run.nodes.values()) and time.monotonic() - start < 5.0:
        time.sleep(0.02)
    print(f'SIGKILL fes-sim run: its nodes ended {time.monotonic() - start:.2f} s after the kill')
    run.assert_none_left()
    run.assert_recording(complete=True, at_least=on_disk)


def test_hung_participant_ends_the_run_after_the_timeout(run):
    """A node that stops answering (SIGSTOP) is named by the coordinator after --timeout (2 s)."""
    run.wait_until_recording()
    on_disk = run.snapshot_count()
    os.kill(run.nodes['body'], signal.SIGSTOP)
    exit_code, took = run.wait_exit(6.0)     # --timeout 2 s, then the stop of every node
    print(f'SIGSTOP body: fes-sim run ended {took:.2f} s after the stop')
    err = run.stderr()
    assert exit_code == 1, err
    problems = '\n'.join(line for line in err.splitlines() if '[INFO]' not in line)
    # The coordinator names the node it stopped hearing from first; a stopped
    # process may hold a DDS shared-memory lock that silences others too, so the
    # launcher also names the node that is stopped.
    assert 'stopped answering' in err, problems
    assert "fes-sim run: node 'body' was stopped by a signal" in err, problems
    assert took >= 2.0           # not before the timeout
    assert 'Traceback' not in err, err
    run.assert_none_left()
    run.assert_recording(complete=True, at_least=on_disk)
