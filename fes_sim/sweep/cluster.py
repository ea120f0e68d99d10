"""Sweeps on Dask: cases grouped into tasks, on an embedded LocalCluster or a running cluster.

The default cluster is a ``distributed.LocalCluster`` of one worker process
per core, one thread each (the engine holds the GIL), every server of it (the
scheduler, the nannies, the workers, their HTTP endpoints) bound to
127.0.0.1. ``scheduler='tcp://HOST:PORT'`` joins a cluster started with
``dask scheduler`` and ``dask worker`` instead; its workers need fes_sim
installed (a case carries its scenario, geometry inlined, so no file of the
sweep is read on a worker).

Faults: a worker that dies loses nothing. The scheduler gives the cases it
held to the other workers (a case whose workers die more often than
``distributed.scheduler.allowed-failures`` is reported as lost, an error row
starting with :data:`fes_sim.sweep.results.LOST_PREFIX`), and a
case's result goes to the client as soon as it is done, so a finished case is
never run again; every case is a pure function of the sweep, so the table
equals an undisturbed sweep's (``seconds`` aside).
"""

from contextlib import contextmanager
import gc
import itertools
import logging
import math
import os
import time
from typing import Any, Callable, Iterator, Optional
import weakref

import pandas as pd

from fes_sim.sweep import results
from fes_sim.sweep.case import run_case, run_cases, shared, warm_up
from fes_sim.sweep.spec import CASE_COLUMN, ERROR_COLUMN, SECONDS_COLUMN, SweepSpec

LOCALHOST = '127.0.0.1'
# Wall time between two writes of the results while a sweep runs (s) [chosen: at most a
# few seconds of cases to run again after an interruption, a few writes per minute].
CHECKPOINT_EVERY_S = 10.0
# Wait for a cluster by address (s) [chosen: a scheduler on a LAN answers within 1 s].
CONNECT_TIMEOUT_S = 30.0
# Tasks submitted and not yet done, per worker thread [chosen: enough that no worker waits
# for its next task while the client gathers every GATHER_EVERY_S, tasks going in chunks
# of half the window per graph, few enough that the scheduler holds a bounded number].
IN_FLIGHT_PER_THREAD = 8
# Wall time the client lets pass between gathering finished cases while it still has
# cases to submit (s) [chosen: each gather and each submission costs the client and the
# scheduler about as much CPU as several cases' worth of messages; 0.1 s lets them serve
# several cases, while the workers have seconds of cases in flight and the progress bar
# still moves smoothly]. Once every case is submitted it gathers each as it ends: a wait
# then would only delay the end of the sweep (by up to this long).
GATHER_EVERY_S = 0.1
# Wall time between two countings of the workers (s) [chosen: a cluster that grows gets
# cases for its new workers within seconds].
RECOUNT_WORKERS_S = 5.0
# Sizing the tasks of a sweep by default: a task runs as many cases as take about this
# long (s), timed on the first case [Dask's best practices: tasks of well over 100 ms,
# since each costs the scheduler about 1 ms; chosen: a few hundred milliseconds]...
TASK_TARGET_S = 0.3
# ...yet every worker thread gets at least this many tasks [chosen: the workers end
# within a short task of each other, and a killed worker takes few cases with it].
MIN_TASKS_PER_THREAD = 4

# Dask settings of the embedded cluster. Its background work (measured idle on the 2-core
# machine: client and scheduler 7 %, two workers 4.6 %, two nannies 13.6 % of a core, 25 %
# in all; 7 % with these settings) takes CPU from the cases, so: no statistical profiler
# (it samples each task's stack every 10 ms), the event-loop tick every 100 ms (20 ms),
# the system monitor every 5 s (0.5 s), the memory monitor every 1 s (0.1 s; cases use
# tens of MB), the client's view of the scheduler every 10 s (2 s). The scheduler sends a
# worker at most two tasks per thread (its queue keeps the rest), so that the workers end
# together [measured: 200 cases of 7 ms, 8 per task, took 1.2-1.4 s on two workers, 1.6-1.7 s
# with every task sent at once]; run_sweep keeps the tasks submitted bounded itself.
LOCAL_CLUSTER_CONFIG = {
    'distributed.worker.profile.enabled': False,
    'distributed.admin.tick.interval': '100ms',
    'distributed.admin.system-monitor.interval': '5s',
    'distributed.worker.memory.monitor-interval': '1s',
    'distributed.client.scheduler-info-interval': '10s',
    'distributed.scheduler.worker-saturation': 2.0,
}
# Dask's nanny starts each worker with MALLOC_TRIM_THRESHOLD_=65536, so that workers give
# freed memory back to the system. Setting any of glibc's malloc thresholds also turns
# off its dynamic mmap threshold (mallopt(3), M_MMAP_THRESHOLD): every array over 128 KiB
# is then mapped and page-faulted afresh, and a case's arrays are. Measured on the
# 2-core machine (2026-12-24): a 1 s knee_extension case took 2.75 ms of CPU in such a
# worker and 2.25 ms in one process; in a worker without the variable, 2.21-2.27 ms.
# The embedded cluster's workers start without it (the other variables Dask sets stay).
UNSET_WORKER_ENVIRONMENT = ('MALLOC_TRIM_THRESHOLD_',)
# A full garbage collection in the client's process (which holds the LocalCluster's
# scheduler) or in a worker's scans every object Dask and the engine hold: 50-90 ms on
# the 2-core machine, a third of a 0.3 s sweep (measured 2026-12-24: one sweep in five of
# 200 1 s cases took 0.37 s instead of 0.28 s, with a full collection of 57 ms in the
# client in one of them). So during a sweep the objects the client's process held
# before it are frozen (gc.freeze: left out of every collection, and given back after
# the sweep), and the embedded cluster's workers freeze theirs once warmed up (they live
# as long as the cluster). A cluster joined by address keeps its own settings.
_EMBEDDED: 'weakref.WeakSet[Any]' = weakref.WeakSet()


def _values(client: Any, futures: list) -> list:
    """Return the rows of finished case futures, gathered at once; a KilledWorker for a lost case.

    Any other error of a task is raised: run_case catches every failure of a case.
    """
    from distributed.scheduler import KilledWorker
    try:
        return client.gather(futures)
    except KilledWorker:
        pass
    values = []
    for future in futures:
        try:
            values.append(future.result())
        except KilledWorker as err:
            values.append(err)
    return values


def _row(index: int, value: Any) -> dict[str, Any]:
    """Return case ``index``'s row: ``value`` (a row), or the error row of a lost case."""
    if isinstance(value, dict):
        return value
    return {CASE_COLUMN: index, ERROR_COLUMN: f'{results.LOST_PREFIX}the case was lost: {value}'}


def _threads(client: Any) -> int:
    """Return the worker threads of the cluster (at least 1)."""
    workers = client.scheduler_info().get('workers', {}).values()
    return max(1, sum(int(w.get('nthreads', 1)) for w in workers))


def cases_per_task_for(case_s: float, cases: int, threads: int) -> int:
    """Return how many cases a task runs: about TASK_TARGET_S of them, spread over the threads.

    case_s: the wall time of one case (s); cases: how many are left to run;
    threads: the cluster's worker threads. At least 1; 1 when case_s is not a
    positive number (a case that failed at once says nothing of the others).
    """
    if not case_s > 0.0:
        return 1
    by_time = int(TASK_TARGET_S / case_s)
    by_spread = cases // (MIN_TASKS_PER_THREAD * max(1, threads))
    return max(1, min(by_time, by_spread))


def dashboard_note(client: Any) -> str:
    """Return where the cluster's dashboard is, or why there is none."""
    try:
        import bokeh  # noqa: F401 (only asks whether the dashboard can run here)
        has_bokeh = True
    except ImportError:
        has_bokeh = False
    services = client.scheduler_info().get('services', {})
    if 'dashboard' in services and (has_bokeh or client.cluster is None):
        return f'dashboard: {client.dashboard_link}'
    if not has_bokeh:
        return 'dashboard: none (it needs bokeh: pip install bokeh)'
    return 'dashboard: none (the scheduler serves none)'


@contextmanager
def connect(scheduler: Optional[str] = None, workers: Optional[int] = None) -> Iterator[Any]:
    """Yield a ``distributed.Client``, closed on exit.

    The client of the cluster at ``scheduler``, or of a new LocalCluster of
    ``workers`` processes (default: one per core) on 127.0.0.1.
    """
    from distributed import Client, LocalCluster
    if scheduler is not None:
        if workers is not None:
            raise ValueError('--workers: a cluster joined with --scheduler has its own workers')
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as err:
            raise OSError(f'--scheduler {scheduler}: cannot connect: {err}') from None
        try:
            yield client
        finally:
            client.close()
        return
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise ValueError(f'--workers: must be >= 1, got {n}')
    import dask
    environment = {k: v for k, v in dask.config.get('distributed.nanny.pre-spawn-environ',
                                                    {}).items()
                   if k not in UNSET_WORKER_ENVIRONMENT}
    with dask.config.set({**LOCAL_CLUSTER_CONFIG,
                          'distributed.nanny.pre-spawn-environ': environment}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host=LOCALHOST, dashboard_address=f'{LOCALHOST}:0',
                               worker_dashboard_address=None, silence_logs=logging.CRITICAL)
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    _EMBEDDED.add(client)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def run_sweep(spec: SweepSpec, *, scheduler: Optional[str] = None,
              workers: Optional[int] = None, client: Any = None,
              done: Optional[list[dict[str, Any]]] = None, output: Any = None,
              progress: Optional[Callable[[int, int, float], None]] = None,
              say: Callable[[str], None] = lambda line: None,
              cases_per_task: Optional[int] = None) -> pd.DataFrame:
    """Run every case of ``spec`` not in ``done``; return the results table (every case).

    client: a ``distributed.Client`` to use (else :func:`connect` to ``scheduler``
    or a LocalCluster of ``workers``). done: rows already run
    (:func:`fes_sim.sweep.results.completed`), kept as they are. output: a
    Parquet file written every :data:`CHECKPOINT_EVERY_S` while the sweep runs,
    on Ctrl-C, and at the end. progress(done, total, elapsed s) after each task;
    say(line) for what the user should know (the cluster, its dashboard).
    cases_per_task: cases one task runs one after the other; more amortise
    Dask's own cost per task over cases of a few milliseconds, the same numbers
    either way. Default: sized from the first case, which runs as a task of
    its own (:func:`cases_per_task_for`; one case a worker thread runs so), and said.
    """
    if cases_per_task is not None and (isinstance(cases_per_task, bool)
                                       or not isinstance(cases_per_task, int)
                                       or cases_per_task < 1):
        raise ValueError(f'--cases-per-task: must be an integer >= 1, got {cases_per_task!r}')
    rows = {r[CASE_COLUMN]: r for r in done or []}
    todo = [i for i in range(len(spec.cases)) if i not in rows]
    if client is None:
        with connect(scheduler, workers) as own:
            return run_sweep(spec, client=own, done=list(rows.values()), output=output,
                             progress=progress, say=say, cases_per_task=cases_per_task)
    # The cluster's size, asked again now and then (each asking is a call to the scheduler).
    threads = [_threads(client), time.monotonic()]
    say(f'{len(todo)} cases to run ({len(rows)} already done) on {threads[0]} workers '
        f'at {client.scheduler.address}; {dashboard_note(client)}')
    if todo:
        client.run(warm_up, spec.base)
        if client in _EMBEDDED:
            client.run(gc.freeze)
    frozen = gc.get_freeze_count() == 0     # else someone else's: left as they are
    if frozen:
        gc.freeze()
    try:
        return _run_cases(spec, client, rows, todo, threads, output, progress, say,
                          cases_per_task)
    finally:
        if frozen:
            gc.unfreeze()


def _run_cases(spec: SweepSpec, client: Any, rows: dict, todo: list, threads: list,
               output: Any, progress: Optional[Callable[[int, int, float], None]],
               say: Callable[[str], None], cases_per_task: Optional[int]) -> pd.DataFrame:
    """Run the cases ``todo`` of ``spec`` on ``client`` (run_sweep's loop); every row."""
    from distributed import as_completed
    total = len(spec.cases)
    start = time.perf_counter()
    last_write = start
    token = spec.token()
    # The shared part once, as a task: every worker fetches it once, and it is computed
    # again from its spec if the workers holding it die (scattered data would be lost).
    base = client.submit(shared, spec.base, key=f'fes-sim-sweep-{token}', pure=False)
    running: dict[str, tuple[list[int], Any]] = {}
    finished = as_completed(loop=client.loop)
    if cases_per_task is None:
        cases_per_task = 1
        if len(todo) > 1:
            # The first cases, one a worker thread, as tasks of their own: the first to
            # end sizes the others' tasks, and no thread waits for it.
            firsts, todo = todo[:threads[0]], todo[threads[0]:]
            futures = client.map(run_case, [base] * len(firsts), firsts,
                                 [spec.cases[i] for i in firsts], pure=False,
                                 key=[f'fes-sim-case-{i}-{token}' for i in firsts])
            running.update((f.key, ([i], f)) for i, f in zip(firsts, futures))
            finished.update(futures)
            batch = finished.next_batch(block=True)
            for future, row in zip(batch, _values(client, batch)):
                index = running.pop(future.key)[0][0]
                rows[index] = _row(index, row)
                future.release()
            case_s = rows[index].get(SECONDS_COLUMN, math.nan)     # none for a lost case
            cases_per_task = cases_per_task_for(case_s, len(todo), threads[0])
            say(f'{cases_per_task} cases per task (the first case took {case_s * 1e3:.0f} ms; '
                f'tasks of about {TASK_TARGET_S:g} s, at least {MIN_TASKS_PER_THREAD} per '
                'worker; --cases-per-task N to choose)')
    # The tasks: groups of cases_per_task cases, in order (unsubmitted: those not taken).
    tasks = [todo[k:k + cases_per_task] for k in range(0, len(todo), cases_per_task)]
    pending = iter(tasks)
    unsubmitted = [len(tasks)]

    def top_up() -> None:
        """Submit cases, in one graph, when no more than half the window is in flight."""
        if time.monotonic() - threads[1] > RECOUNT_WORKERS_S:
            threads[:] = [_threads(client), time.monotonic()]
        window = IN_FLIGHT_PER_THREAD * threads[0]
        if len(running) > window // 2:
            return
        chunk = list(itertools.islice(pending, window - len(running)))
        unsubmitted[0] -= len(chunk)
        if chunk and cases_per_task == 1:
            futures = client.map(run_case, [base] * len(chunk), [c[0] for c in chunk],
                                 [spec.cases[c[0]] for c in chunk], pure=False,
                                 key=[f'fes-sim-case-{c[0]}-{token}' for c in chunk])
        elif chunk:
            futures = client.map(run_cases, [base] * len(chunk), chunk,
                                 [[spec.cases[i] for i in c] for c in chunk], pure=False,
                                 key=[f'fes-sim-cases-{c[0]}-{c[-1]}-{token}' for c in chunk])
        if chunk:
            running.update((f.key, (c, f)) for c, f in zip(chunk, futures))
            finished.update(futures)

    try:
        top_up()
        while not finished.is_empty():
            batch = finished.next_batch(block=True)
            # Let more cases finish, so that one gather and one graph serve several (not
            # once every task is submitted: there is no graph left to serve).
            if unsubmitted[0] and len(running) > len(batch):
                time.sleep(GATHER_EVERY_S)
                batch += finished.next_batch(block=False)
            for future, value in zip(batch, _values(client, batch)):
                cases, _ = running.pop(future.key)
                values = value if isinstance(value, list) else [value] * len(cases)
                for i, row in zip(cases, values):
                    rows[i] = _row(i, row)
            for future in batch:
                future.release()
            top_up()
            if progress is not None:
                progress(len(rows), total, time.perf_counter() - start)
            if output is not None and time.perf_counter() - last_write > CHECKPOINT_EVERY_S:
                results.write(results.frame(spec, rows.values()), output)
                last_write = time.perf_counter()
    finally:
        client.cancel([f for _, f in running.values()] + [base])
        if output is not None:
            results.write(results.frame(spec, rows.values()), output)
    return results.frame(spec, rows.values())
