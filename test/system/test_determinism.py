"""Determinism of co-simulated runs (docs/faults.md, "Determinism").

Three runs of the swing-up, every node its own process, and one with
``--single-process`` record byte-identical payloads on every topic, and the
same log and publish times (simulated time). The first of the three and the
one-process run are the session's recordings (test/system/conftest.py).
What is normalised, and why:

- CDR alignment padding: a message that crosses a process boundary arrives
  padded to a multiple of 4 bytes, one delivered within a process (the
  nodes of ``--single-process`` share one DDS participant) does not; the
  payloads are compared padded to 4 bytes, i.e. the bytes of every field.
- Nothing else: no recorded field carries wall-clock time (every stamp is
  simulated time; the recorder logs ``robot_description``, which has no
  stamp, at 0 and ``diagnostics`` at its header stamp, the muscle node's
  simulated time).

The run is as fast as possible: with ``--realtime-factor`` the permits
follow the wall clock, and with them the empty "no change" Stimulation
messages at the end of each permit; the joint and muscle states (and /tf)
stay identical (last test: the session's ``live_run``, paced at half real
time, started paused).
"""

from pathlib import Path

import pytest

from fes_sim.recording import Recording
from process_helpers import fes_sim, SWING_UP, SWING_UP_S  # noqa: I100

pytestmark = pytest.mark.slow


def record(path: Path) -> Path:
    run = fes_sim('run', SWING_UP, '--duration', SWING_UP_S, '--output', path, '-q')
    assert run.returncode == 0, run.stderr
    return path


def padded(payload: bytes) -> bytes:
    return bytes(payload) + b'\0' * (-len(payload) % 4)


def content(path: Path, topics=None) -> dict:
    """Topic -> (log times, publish times, payloads padded to 4 bytes)."""
    with Recording.open(path) as rec:
        assert rec.complete
        out = {}
        for topic in topics or rec.topics:
            raw = rec.raw_messages(topic)
            out[topic] = (raw.log_time_ns.tolist(), raw.publish_time_ns.tolist(),
                          [padded(p) for p in raw.payloads])
        return out


@pytest.fixture(scope='module')
def runs(tmp_path_factory, swing_up_processes, swing_up_single):
    tmp = tmp_path_factory.mktemp('determinism')
    separate = [content(swing_up_processes)] + [content(record(tmp / f'run{i}.mcap'))
                                                for i in (2, 3)]
    return separate, content(swing_up_single)


def assert_same(a: dict, b: dict, what: str) -> None:
    assert sorted(a) == sorted(b), what
    for topic in a:
        times_a, publish_a, payloads_a = a[topic]
        times_b, publish_b, payloads_b = b[topic]
        assert len(payloads_a) == len(payloads_b), f'{what}: {topic}: message counts differ'
        assert times_a == times_b and publish_a == publish_b, f'{what}: {topic}: times differ'
        for j, (x, y) in enumerate(zip(payloads_a, payloads_b)):
            assert x == y, f'{what}: {topic}: message {j} differs'


def test_three_runs_record_identical_payloads(runs):
    separate, _ = runs
    first = separate[0]
    assert len(first['/joint_states'][2]) == 401
    assert len(first['/fes/stimulation'][2]) > 10 and first['/diagnostics'][2]
    assert len(first['/tf'][2]) == 21 and len(first['/tf_static'][2]) == 1   # 50 Hz, 0.4 s
    for i, other in enumerate(separate[1:], 2):
        assert_same(first, other, f'run 1 vs run {i}')


def test_single_process_records_what_separate_processes_do(runs):
    separate, single = runs
    assert_same(separate[0], single, 'separate processes vs --single-process')


def test_paced_run_has_the_same_states(runs, live_run):
    separate, _ = runs
    topics = ['/joint_states', '/fes/muscle_states', '/tf']
    paced = content(live_run[1], topics)
    assert_same({t: separate[0][t] for t in topics}, paced, 'as fast as possible vs paced')
