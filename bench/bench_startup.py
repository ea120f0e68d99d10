"""Start-up of a co-simulation: from ``fes-sim run`` to its first step, and each node's imports.

Prints medians over repeats (these 2-core machines are noisy):

- launch to first step: ``python -m fes_sim.cli run config/swing_up.yaml``
  (every node its own process, 0.05 s simulated), from just before the
  process is started to the coordinator's first permitted step (the wall
  clock its ``--summary`` gives); without a recording (the
  command as written) and with ``--output`` (the recorder too). Target: at
  most 2.5 s without a recording;
- the import time of each node module (``python -X importtime -c 'import
  fes_sim.ros.nodes.NAME'``, the module's cumulative time), of the command
  line (``fes_sim.cli``), and of the interpreter alone (``python -c pass``,
  wall time), each in a fresh process.

Each repeat measures every figure once, in turn, so that a change of load
moves them alike.

    .venv/bin/python bench/bench_startup.py [--repeats N] [--json OUT.json]
"""

import json
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable

from bench_cli import loopback_dds, repeats_main

# Loopback-only DDS unless the caller chose otherwise, on a domain of this benchmark's own.
REPO_ROOT = loopback_dds(177)

SCENARIO = REPO_ROOT / 'config' / 'swing_up.yaml'
DURATION_S = 0.05
RUN_TIMEOUT_S = 120.0
TARGET_FIRST_STEP_S = 2.5
NODE_MODULES = ('coordinator', 'stimulator', 'muscles', 'body', 'recorder', 'controller')
OTHER_MODULES = ('fes_sim.cli',)


def import_time_s(module: str) -> float:
    """Cumulative import time (s) of ``module`` in a fresh interpreter (-X importtime)."""
    run = subprocess.run([sys.executable, '-X', 'importtime', '-c', f'import {module}'],
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    if run.returncode != 0:
        raise RuntimeError(f'import {module} failed:\n{run.stderr[-2000:]}')
    for line in reversed(run.stderr.splitlines()):
        fields = line.split('|')
        if line.startswith('import time:') and len(fields) == 3 and \
                fields[2].strip() == module:
            return int(fields[1]) * 1e-6
    raise RuntimeError(f'no import time of {module} in the -X importtime output')


def interpreter_s() -> float:
    """Wall time (s) of ``python -c pass``: the interpreter and the site hooks."""
    start = time.perf_counter()
    subprocess.run([sys.executable, '-c', 'pass'], cwd=REPO_ROOT, check=True, timeout=60)
    return time.perf_counter() - start


def first_step_s(directory: Path, record: bool) -> float:
    """Seconds from starting ``fes-sim run`` to its first step; NaN if the run failed.

    The first step's wall clock is the run's own (``first_step_wall_s`` of
    its ``--summary``, ``time.monotonic()``, which every process of this
    machine shares): a subscriber of this script's would match the nodes
    later than they match each other, and a 50-step run can be over by then.
    """
    summary_file = directory / 'summary.json'
    command = [sys.executable, '-m', 'fes_sim.cli', 'run', str(SCENARIO), '--quiet',
               '--duration', str(DURATION_S), '--summary', str(summary_file)]
    if record:
        command += ['--output', str(directory / 'run.mcap'), '--overwrite']
    summary_file.unlink(missing_ok=True)
    with open(directory / 'run.log', 'w') as stderr:
        start = time.monotonic()
        child = subprocess.run(command, cwd=REPO_ROOT, stdout=subprocess.DEVNULL,
                               stderr=stderr, timeout=RUN_TIMEOUT_S)
    first = None
    if child.returncode == 0 and summary_file.exists():
        first = json.loads(summary_file.read_text()).get('first_step_wall_s')
    if first is None:
        tail = (directory / 'run.log').read_text(errors='replace').splitlines()[-10:]
        print(f'bench_startup: run failed (exit code {child.returncode}):\n' + '\n'.join(tail),
              file=sys.stderr, flush=True)
        return float('nan')
    return first - start


def _median(values: list[float]) -> float:
    good = [v for v in values if v == v]
    return float(statistics.median(good)) if good else float('nan')


def measure(repeats: int = 5, say: Callable[[str], None] = print) -> dict:
    """Median start-up figures (s) over ``repeats`` (module docstring)."""
    samples: dict[str, list[float]] = {}

    def add(label: str, value: float) -> None:
        samples.setdefault(label, []).append(value)

    with tempfile.TemporaryDirectory(prefix='bench_startup_') as tmp:
        first_step_s(Path(tmp), record=False)         # warm the caches
        for _ in range(repeats):
            add('first_step_s', first_step_s(Path(tmp), record=False))
            add('first_step_recorded_s', first_step_s(Path(tmp), record=True))
            add('interpreter_s', interpreter_s())
            for name in NODE_MODULES:
                add(name, import_time_s(f'fes_sim.ros.nodes.{name}'))
            for module in OTHER_MODULES:
                add(module, import_time_s(module))
    figures: dict[str, Any] = {
        'first_step_s': _median(samples['first_step_s']),
        'first_step_recorded_s': _median(samples['first_step_recorded_s']),
        'interpreter_s': _median(samples['interpreter_s']),
        'import_s': {name: _median(samples[name]) for name in NODE_MODULES + OTHER_MODULES},
        'target_first_step_s': TARGET_FIRST_STEP_S, 'repeats': samples}
    met = 'met' if figures['first_step_s'] <= TARGET_FIRST_STEP_S else 'NOT met'
    say(f'fes-sim run {SCENARIO.name} to its first step: {figures["first_step_s"]:.2f} s '
        f'median (target <= {TARGET_FIRST_STEP_S:g} s: {met}); with --output '
        f'{figures["first_step_recorded_s"]:.2f} s')
    say(f'interpreter alone (python -c pass): {figures["interpreter_s"]:.3f} s')
    for name, value in figures['import_s'].items():
        say(f'import {name}: {value:.3f} s')
    return figures


def rows(f: dict) -> list[tuple]:
    """Return the headline rows of bench/run_all.py's table."""
    imports = f['import_s']
    return [('fes-sim run swing_up: launch to first step', f'{f["first_step_s"]:.2f} s',
             f'target <= {f["target_first_step_s"]:g} s; with --output '
             f'{f["first_step_recorded_s"]:.2f} s'),
            ('node module imports', ' / '.join(f'{imports[n]:.2f}' for n in NODE_MODULES)
             + ' s', '; '.join(NODE_MODULES) + f'; fes_sim.cli {imports["fes_sim.cli"]:.2f} s, '
             f'interpreter {f["interpreter_s"]:.2f} s')]


def main() -> int:
    repeats_main(__doc__, measure, 'startup', repeats=5)
    return 0


if __name__ == '__main__':
    sys.exit(main())
