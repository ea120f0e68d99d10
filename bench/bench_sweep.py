"""Sweep throughput: cases per second on a Dask LocalCluster against one process, one run.

A 200-case sweep of 1 s cases (config/knee_extension.yaml, 1 s simulated: the
held knee angle over 25 values times the vasti's f_m over 8) runs
``fes_sim.sweep.run_sweep`` on an embedded LocalCluster of one worker per
core, and the same cases one after the other in this process
(``fes_sim.sweep.run_case``, what each task runs). Both are warmed up first
(the engine's compiled functions loaded once per process), the repeats
interleave, and the two tables are checked equal (every metric, bit for bit).
The sweep sizes its tasks itself, as ``fes-sim sweep`` does by default.
Targets on the 2-core machine: the sweep >= 0.8 of the ratio two plain
processes reach on the same cases in the same run (the machine's ceiling:
each runs every other case, no Dask), and >= 1.6x the cases per second of
one process. Also reported: the cluster's
start-up (processes, imports, warm-up) and the ratio with it counted (a
200-case sweep from nothing), the ratios two plain processes and the
LocalCluster give to tasks of pure arithmetic as long as a case (what the
machine and what Dask allow), and the sweep with ``cases_per_task=8`` (a task
runs 8 cases).

    .venv/bin/python bench/bench_sweep.py [--repeats N] [--cases N] [--duration S]
                                          [--json OUT.json]
"""

import argparse
import os
import sys
import time

import numpy as np
import psutil

from bench_cli import write_json
from fes_sim import sweep
from fes_sim.files import config_dir
from fes_sim.sweep.case import warm_up

TARGET_RATIO = 1.6
# The sweep's ratio over what two plain processes reach on tasks as long as a case.
TARGET_OF_CEILING = 0.8
# Cases per task of the batched sweep also timed [chosen: tasks of about 50 ms, where Dask's
# own cost per task is a few per cent].
CASES_PER_TASK = 8


def spec(cases: int = 200, duration_s: float = 1.0) -> sweep.SweepSpec:
    """``cases`` cases of config/knee_extension.yaml: knee angle x vasti f_m, 1 s each."""
    n_force = 8 if cases % 8 == 0 else 1
    n_angle = cases // n_force
    return sweep.from_mapping({
        'scenario': 'knee_extension.yaml',
        'grid': {'body.joint_angles_rad.right_knee':
                 [float(a) for a in np.linspace(0.0, 1.6, n_angle)],
                 'muscles.right_vasti.params.f_m':
                 [float(f) for f in np.linspace(3000.0, 6500.0, n_force)]},
        'metrics': {'peak_torque': {'signal': 'torque', 'joint': 'right_knee', 'reduce': 'min'},
                    'peak_force': {'signal': 'force', 'muscle': 'right_vasti',
                                   'reduce': 'max'}},
        'duration': duration_s}, config_dir())


def serial(s: sweep.SweepSpec) -> tuple[float, float, list]:
    """Return the wall and CPU time (s) of every case one after the other here, and the rows."""
    start, cpu = time.perf_counter(), time.process_time()
    rows = [sweep.run_case(s.base, i, s.cases[i]) for i in range(len(s.cases))]
    return time.perf_counter() - start, time.process_time() - cpu, rows


def busy(seconds: float) -> float:
    """Spin on arithmetic for ``seconds`` of this thread's CPU time; return it (s)."""
    end = time.thread_time() + seconds
    x = 0.0
    while time.thread_time() < end:
        x += 1.0
    return seconds


def floor_ratio(client, seconds: float, n: int) -> float:
    """Cases per second of ``n`` tasks of ``seconds`` of pure arithmetic: cluster / one process.

    What Dask itself allows on this machine for tasks as long as a case, with
    no fes_sim code (no memory traffic, no scenario): one task per case, as
    the sweep submits them.
    """
    start = time.perf_counter()
    for _ in range(n):
        busy(seconds)
    one = time.perf_counter() - start
    start = time.perf_counter()
    client.gather(client.map(busy, [seconds] * n, pure=False))
    return one / (time.perf_counter() - start)


def machine_ratio(seconds: float, n: int) -> float:
    """Work per second of two processes against one, each running ``n`` tasks of ``busy``.

    No Dask and no fes_sim: what the machine's two cores give at this moment
    (on a virtual machine they may run at different speeds, and change).
    """
    import multiprocessing
    context = multiprocessing.get_context('spawn')
    with context.Pool(2) as pool:
        pool.map(busy, [0.001] * 4)
        start = time.perf_counter()
        pool.map(busy, [seconds] * n, chunksize=n // 2 or 1)
        two = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(n):
        busy(seconds)
    return (time.perf_counter() - start) / two


# The sweep a plain process of same_cases_ratio runs its cases of (set by _plain_start).
_PLAIN: list = []


def _plain_start(s: sweep.SweepSpec) -> None:
    """Start a plain process of :func:`same_cases_ratio`: its engine warmed up as a worker's."""
    _PLAIN[:] = [s]
    warm_up(s.base)


def _plain_cases(indices: list) -> int:
    s = _PLAIN[0]
    for i in indices:
        sweep.run_case(s.base, i, s.cases[i])
    return len(indices)


def same_cases_ratio(s: sweep.SweepSpec) -> float:
    """Cases per second of two plain processes against one, on the sweep's own cases.

    No Dask: each of two warmed-up processes runs every other case, and this
    process runs them all, back to back (the machine's ceiling for the sweep).
    """
    import multiprocessing
    n = len(s.cases)
    context = multiprocessing.get_context('spawn')
    with context.Pool(2, initializer=_plain_start, initargs=(s,)) as pool:
        pool.map(_plain_cases, [[0], [1]], chunksize=1)
        start = time.perf_counter()
        pool.map(_plain_cases, [list(range(0, n, 2)), list(range(1, n, 2))], chunksize=1)
        two = time.perf_counter() - start
    _plain_start(s)
    start = time.perf_counter()
    _plain_cases(list(range(n)))
    return (time.perf_counter() - start) / two


def cpu_seconds(pids: list) -> float:
    """Return the CPU time (user + system, s) the processes ``pids`` have used."""
    return sum(sum(psutil.Process(p).cpu_times()[:2]) for p in pids)


def measure(repeats: int = 3, cases: int = 200, duration_s: float = 1.0,
            say=print) -> dict:
    """Cases per second, Dask LocalCluster and one process; their ratio (median of repeats)."""
    s = spec(cases, duration_s)
    n = len(s.cases)
    workers = os.cpu_count() or 1
    warm_up(s.base)
    say(f'sweep of {n} cases of {duration_s:g} s (knee_extension), LocalCluster of {workers} '
        f'workers against one process; {repeats} repeats, interleaved')
    start = time.perf_counter()
    with sweep.connect(workers=workers) as client:
        client.run(warm_up, s.base)
        startup = time.perf_counter() - start
        pids = list(client.run(os.getpid).values())
        serial_s, dask_s, serial_cpu, dask_cpu, first = [], [], [], [], None
        for r in range(repeats):
            wall, cpu, rows = serial(s)
            serial_s.append(wall)
            serial_cpu.append(cpu)
            t0, here, there = time.perf_counter(), time.process_time(), cpu_seconds(pids)
            table = sweep.run_sweep(s, client=client)
            dask_s.append(time.perf_counter() - t0)
            # This process runs the client and the LocalCluster's scheduler.
            dask_cpu.append((time.process_time() - here, cpu_seconds(pids) - there))
            reference = sweep.frame(s, rows)
            metrics = [m.name for m in s.metrics]
            if not (reference[metrics].equals(table[metrics]) and (table['error'] == '').all()):
                raise RuntimeError('the sweep on Dask and the cases in one process differ')
            first = first if first is not None else table
            say(f'  repeat {r + 1}: one process {n / wall:6.1f} cases/s, Dask '
                f'{n / dask_s[-1]:6.1f} cases/s ({wall / dask_s[-1]:.2f}x)')
        batched = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            table = sweep.run_sweep(s, client=client, cases_per_task=CASES_PER_TASK)
            batched.append(time.perf_counter() - t0)
            if not reference[metrics].equals(table[metrics]):
                raise RuntimeError(f'the sweep of {CASES_PER_TASK} cases per task differs')
        case_cpu_s = float(np.median(serial_cpu)) / n
        floor = float(np.median([floor_ratio(client, case_cpu_s, n) for _ in range(repeats)]))
    arithmetic = float(np.median([machine_ratio(case_cpu_s, n) for _ in range(repeats)]))
    machine = float(np.median([same_cases_ratio(s) for _ in range(repeats)]))
    one, many = float(np.median(serial_s)), float(np.median(dask_s))
    ratio = one / many
    with_startup = one / (many + startup)
    cpu_one = float(np.median(serial_cpu)) / n * 1e3
    cpu_client = float(np.median([c for c, _ in dask_cpu])) / n * 1e3
    cpu_workers = float(np.median([w for _, w in dask_cpu])) / n * 1e3
    # What an otherwise idle machine allows: every core busy with the workers' CPU per case.
    bound = min(workers, psutil.cpu_count() or 1) * cpu_one / (cpu_workers + cpu_client)
    say(f'CPU per case: one process {cpu_one:.1f} ms; Dask workers {cpu_workers:.1f} ms + '
        f'client and scheduler {cpu_client:.1f} ms: at most {bound:.2f}x on an idle machine; '
        f'load average {os.getloadavg()[0]:.1f}')
    say(f'the same {n} cases on two plain processes (no Dask): {machine:.2f}x one process')
    say(f'{n} tasks of {case_cpu_s * 1e3:.1f} ms of arithmetic (no fes_sim): two processes '
        f'without Dask {arithmetic:.2f}x one process, on this LocalCluster {floor:.2f}x')
    per_task = one / float(np.median(batched))
    say(f'--cases-per-task {CASES_PER_TASK}: {n / float(np.median(batched)):.1f} cases/s, '
        f'{per_task:.2f}x one process')
    verdict = 'met' if ratio >= TARGET_RATIO else 'NOT met'
    of_ceiling = ratio / machine if machine > 0 else float('nan')
    ceiling_verdict = 'met' if of_ceiling >= TARGET_OF_CEILING else 'NOT met'
    say(f'one process {n / one:.1f} cases/s, LocalCluster {n / many:.1f} cases/s: '
        f'{ratio:.2f}x (target >= {TARGET_RATIO:g}x: {verdict}), {of_ceiling:.2f} of the two '
        f'processes at {machine:.2f}x (target >= {TARGET_OF_CEILING:g}: {ceiling_verdict}); '
        f'start-up {startup:.1f} s, counted: {with_startup:.2f}x')
    return {'cases': n, 'duration_s': duration_s, 'workers': workers,
            'serial_cases_per_s': n / one, 'dask_cases_per_s': n / many, 'ratio': ratio,
            'startup_s': startup, 'ratio_with_startup': with_startup, 'target_ratio': TARGET_RATIO,
            'case_seconds_median': float(first['seconds'].median()),
            'cpu_ms_per_case': {'one_process': cpu_one, 'dask_workers': cpu_workers,
                                'dask_client_scheduler': cpu_client},
            'idle_machine_bound': bound, 'dask_floor_ratio': floor,
            'two_process_ratio': machine, 'two_process_arithmetic_ratio': arithmetic,
            'ratio_of_ceiling': of_ceiling,
            'target_of_ceiling': TARGET_OF_CEILING,
            'cases_per_task': CASES_PER_TASK, 'ratio_cases_per_task': per_task}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--cases', type=int, default=200)
    parser.add_argument('--duration', type=float, default=1.0, help='simulated s per case')
    parser.add_argument('--json', help='write the figures to this JSON file')
    args = parser.parse_args()
    write_json(args.json, 'sweep', measure(args.repeats, args.cases, args.duration))
    return 0


if __name__ == '__main__':
    sys.exit(main())
