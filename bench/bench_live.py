"""The cost of ``--live``: the swing-up without it, with it and no client, with one client.

Prints medians over repeats (these 2-core machines are noisy) of the wall
time per exchange step of ``fes-sim run`` of the swing-up (1 ms step, as
fast as possible), from its ``--summary`` (start-up excluded), in both
layouts (``--single-process`` and every node its own process), recorded
(``--output``: the recorder serves the run) and not (a live node of its own
subscribes to every topic), each repeat running the three in turn:

- without ``--live``;
- with ``--live`` and no client;
- with ``--live`` and one client subscribed to every channel, reading as
  fast as it can (test/foxglove_client.py, on ``websockets``), as Foxglove
  does with every panel open.

The figures are the ratios of the medians to the run without ``--live``
(target: at most 1.1), and how many /joint_states messages the client got
of those the run published (one per step and the t_0 one).

    .venv/bin/python bench/bench_live.py [--repeats N] [--json OUT.json]
"""

import argparse
import json
import os
from pathlib import Path
import socket
import statistics
import subprocess
import sys
import tempfile
from typing import Any, Callable, Optional

from bench_cli import loopback_dds, write_json

# Loopback-only DDS unless the caller chose otherwise, on a domain of this benchmark's own.
REPO_ROOT = loopback_dds(181)
sys.path.insert(0, str(REPO_ROOT / 'test'))     # the protocol's test client

TARGET_RATIO = 1.1
RUN_TIMEOUT_S = 120.0
CASES = ('without', 'live_no_client', 'live_one_client')
# (name, --single-process, --output)
LAYOUTS = (('single_process recorded', True, True), ('cross_process recorded', False, True),
           ('single_process', True, False), ('cross_process', False, False))
_FAILURES: list[dict[str, str]] = []


def _median(values: list[float]) -> float:
    good = [v for v in values if v == v]
    return float(statistics.median(good)) if good else float('nan')


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def run_us_per_step(scenario: Path, directory: Path, duration_s: float, single_process: bool,
                    record: bool, case: str) -> tuple[float, Optional[int]]:
    """(wall time per step in us, /joint_states the client got) of one ``fes-sim run``.

    NaN (and the run listed under ``failures``) if it fails or outlasts
    RUN_TIMEOUT_S; the count is None without a client.
    """
    summary = directory / 'summary.json'
    if summary.exists():
        summary.unlink()
    command = [sys.executable, '-m', 'fes_sim.cli', 'run', str(scenario), '--quiet',
               '--duration', str(duration_s), '--realtime-factor', '0',
               '--summary', str(summary)]
    if single_process:
        command.append('--single-process')
    if record:
        command += ['--output', str(directory / 'run.mcap'), '--overwrite']
    port = _free_port()
    if case != 'without':
        command += ['--live', str(port)]
    client = None
    with open(directory / 'run.log', 'w') as stderr:
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr,
                                 cwd=REPO_ROOT, start_new_session=True)
        try:
            if case == 'live_one_client':
                from foxglove_client import FoxgloveClient
                client = FoxgloveClient(f'ws://127.0.0.1:{port}', timeout_s=60)
                client.wait_for(lambda: len(client.channels) >= 9, 60)
                client.subscribe(sorted(client.channels))
            code = child.wait(timeout=RUN_TIMEOUT_S)
        except (subprocess.TimeoutExpired, AssertionError, OSError) as err:
            child.terminate()
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, 9)
                child.wait()
            code = f'{type(err).__name__}: {err}'
    received = None
    if client is not None:
        client.wait_for(client.closed.is_set, 10)
        received = len(client.received('/joint_states'))
        client.close()
    data = json.loads(summary.read_text()) if summary.exists() else {}
    if code != 0 or data.get('status') != 'finished':
        tail = (directory / 'run.log').read_text(errors='replace').splitlines()[-15:]
        _FAILURES.append({'run': ' '.join(command[3:]), 'reason': str(code),
                          'stderr_tail': '\n'.join(tail)})
        print(f'bench_live: run failed ({code}): {" ".join(command[3:])}', file=sys.stderr,
              flush=True)
        return float('nan'), received
    return float(data['wall_per_step_us']), received


def measure(repeats: int = 3, duration_s: float = 2.0,
            say: Callable[[str], None] = print) -> dict[str, Any]:
    """Every figure of this benchmark (module docstring); times in us."""
    from fes_sim.files import config_dir
    scenario = config_dir() / 'swing_up.yaml'
    figures: dict[str, Any] = {'duration_s': duration_s, 'target_ratio': TARGET_RATIO}
    all_repeats: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix='bench-live-') as tmp:
        for layout, single, record in LAYOUTS:
            times: dict[str, list[float]] = {case: [] for case in CASES}
            received: list[int] = []
            for _ in range(repeats):
                for case in CASES:
                    us, got = run_us_per_step(scenario, Path(tmp), duration_s, single, record,
                                              case)
                    times[case].append(us)
                    if got is not None:
                        received.append(got)
            medians = {case: _median(values) for case, values in times.items()}
            ratios = {case: medians[case] / medians['without'] for case in CASES[1:]}
            published = int(round(duration_s / 1e-3)) + 1
            figures[layout] = {'us_per_step': medians, 'ratio': ratios,
                               'client_joint_states': received,
                               'published_joint_states': published}
            all_repeats.update({f'{layout} {case}': values for case, values in times.items()})
            say(f'{layout}: {medians["without"]:.0f} us per step without --live; '
                f'--live no client {medians["live_no_client"]:.0f} us '
                f'({ratios["live_no_client"]:.2f}x), one client '
                f'{medians["live_one_client"]:.0f} us ({ratios["live_one_client"]:.2f}x; '
                f'target <= {TARGET_RATIO:g}x); the client got {received} of {published} '
                f'/joint_states')
    figures['repeats'] = all_repeats
    figures['failures'] = list(_FAILURES)
    return figures


def rows(f: dict) -> list[tuple]:
    """Return the lines of ``make bench``'s table (bench/run_all.py)."""
    out = []
    for layout, _, _ in LAYOUTS:
        v = f[layout]
        label = layout.replace('single_process', '--single-process').replace(
            'cross_process', 'across processes')
        out.append((f'--live, swing-up {label}, per step',
                    f'{v["ratio"]["live_no_client"]:.2f}x / {v["ratio"]["live_one_client"]:.2f}x',
                    f'no client / one client, against {v["us_per_step"]["without"]:.0f} us '
                    f'without (target <= {f["target_ratio"]:g}x)'))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--duration', type=float, default=2.0, help='simulated s per run')
    parser.add_argument('--json', help='write the figures to this JSON file')
    args = parser.parse_args()
    write_json(args.json, 'bench_live', measure(args.repeats, args.duration))


if __name__ == '__main__':
    main()
