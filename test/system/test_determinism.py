"""Determinism of co-simulated runs (docs/faults.md, "Determinism").

Three runs of the swing-up, every node its own process, and one with
``--single-process`` record byte-identical payloads on every topic, and the
same log and publish times (simulated time). What is normalised, and why:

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
stay identical (last test).
"""

import os
from pathlib import Path
import subprocess
import sys

import pytest

from fes_sim.recording import Recording

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / 'config' / 'swing_up.yaml'
DURATION = '0.4'      # s: past the first hamstring and quadriceps bursts (0.1-0.16 s)


def record(path: Path, *extra: str) -> Path:
    run = subprocess.run([sys.executable, '-m', 'fes_sim.cli', 'run', str(SCENARIO),
                          '--duration', DURATION, '--output', str(path), '-q', *extra],
                         cwd=REPO, env=dict(os.environ), capture_output=True, text=True,
                         timeout=120)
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
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('determinism')
    separate = [content(record(tmp / f'run{i}.mcap')) for i in range(3)]
    single = content(record(tmp / 'single.mcap', '--single-process'))
    return separate, single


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


def test_paced_run_has_the_same_states(runs, tmp_path):
    separate, _ = runs
    topics = ['/joint_states', '/fes/muscle_states', '/tf']
    paced = content(record(tmp_path / 'paced.mcap', '--realtime-factor', '2'), topics)
    assert_same({t: separate[0][t] for t in topics}, paced, 'as fast as possible vs paced')
