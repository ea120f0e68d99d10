"""``fes-sim sweep``: every case of a sweep file on Dask, one row each in a Parquet table.

    fes-sim sweep SWEEP.yaml -o RESULTS.parquet [--scheduler tcp://HOST:PORT]
                  [--workers N] [--resume] [--cases-per-task N]

The sweep file and the output are checked before any worker starts (exit 2
naming what is wrong). The progress bar goes to stderr: redrawn in place on a
terminal, a line per tenth of the cases otherwise. docs/sweep.md describes
the file, the table and the fault behaviour.
"""

import argparse
import math
import sys
import time
from typing import TextIO

DESCRIPTION = ('Run every case of a sweep file (a scenario, a grid or list of cases over its '
               'keys, metrics) on the in-process engine, one Dask task per case, on an '
               'embedded LocalCluster (one worker per core, on 127.0.0.1) or a running Dask '
               'cluster (--scheduler), and write one row per case to a Parquet table '
               '(docs/sweep.md).')
BAR_WIDTH = 30          # characters of the bar
REDRAW_EVERY_S = 0.2    # s, fastest redraw on a terminal [chosen: smooth, not flickering]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``fes-sim sweep`` to ``parser``."""
    parser.add_argument('sweep', metavar='SWEEP.yaml',
                        help='sweep file, e.g. config/sweep_knee_extension.yaml')
    parser.add_argument('--output', '-o', required=True, metavar='RESULTS.parquet',
                        help='results table to write (one row per case)')
    parser.add_argument('--scheduler', metavar='tcp://HOST:PORT', default=None,
                        help='join this running Dask cluster (default: an embedded '
                        'LocalCluster on 127.0.0.1)')
    parser.add_argument('--workers', type=int, default=None, metavar='N',
                        help='worker processes of the embedded cluster (default: one per core)')
    parser.add_argument('--resume', action='store_true',
                        help='keep the cases already in RESULTS and run only the others')
    parser.add_argument('--cases-per-task', type=int, default=None, metavar='N',
                        help='cases one Dask task runs one after the other (default: as many '
                        'as take about 0.3 s, timed on the first case, at least 4 tasks per '
                        'worker; same results either way)')


def format_duration(seconds: float) -> str:
    """Return ``seconds`` as '42 s', '3 min 05 s' or '2 h 10 min'."""
    if not math.isfinite(seconds):
        return '?'
    s = int(round(seconds))
    if s < 60:
        return f'{s} s'
    if s < 3600:
        return f'{s // 60} min {s % 60:02d} s'
    return f'{s // 3600} h {s % 3600 // 60:02d} min'


def progress_line(done: int, total: int, elapsed: float, started: int = 0) -> str:
    """Return the progress bar: cases done of total, rate (cases/s) and time left.

    started: cases already done before this run (not in the rate).
    """
    filled = int(BAR_WIDTH * done / total) if total else BAR_WIDTH
    ran = done - started
    rate = ran / elapsed if elapsed > 0 and ran > 0 else 0.0
    left = (total - done) / rate if rate > 0 else math.inf
    return (f'[{"#" * filled}{"." * (BAR_WIDTH - filled)}] {done}/{total} cases, '
            f'{rate:.3g} cases/s, {format_duration(left)} left')


class ProgressBar:
    """Draws :func:`progress_line` on ``stream``: in place on a terminal, else every tenth."""

    def __init__(self, total: int, started: int, stream: TextIO = sys.stderr) -> None:
        self.total = total
        self.started = started
        self.stream = stream
        self.tty = stream.isatty()
        self._last_draw = -math.inf
        self._last_tenth = started * 10 // total if total else 10

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        line = progress_line(done, total, elapsed, self.started)
        if self.tty:
            now = time.monotonic()
            if now - self._last_draw >= REDRAW_EVERY_S or done == total:
                self.stream.write('\r' + line + ('\n' if done == total else ''))
                self.stream.flush()
                self._last_draw = now
            return
        tenth = done * 10 // total
        if tenth > self._last_tenth:
            self._last_tenth = tenth
            print(line, file=self.stream, flush=True)


def run(args: argparse.Namespace) -> int:
    """Run ``fes-sim sweep``: check the file and the options, run every case, write the table."""
    from fes_sim import sweep
    from fes_sim.files import check_writable
    if args.workers is not None and args.workers < 1:
        raise ValueError(f'--workers: must be >= 1, got {args.workers}')
    if args.cases_per_task is not None and args.cases_per_task < 1:
        raise ValueError(f'--cases-per-task: must be >= 1, got {args.cases_per_task}')
    if args.workers is not None and args.scheduler is not None:
        raise ValueError('--workers: a cluster joined with --scheduler has its own workers')
    if args.scheduler is not None and '://' not in args.scheduler and ':' not in args.scheduler:
        raise ValueError(f'--scheduler {args.scheduler!r}: give an address, '
                         f'e.g. tcp://127.0.0.1:8786')
    spec = sweep.load(args.sweep)
    check_writable(args.output, '--output')
    done = sweep.completed(spec, args.output) if args.resume else []
    total = len(spec.cases)
    print(f'{args.sweep}: {total} cases, {len(spec.keys)} swept keys, '
          f'{len(spec.metrics)} metrics' + (f'; {len(done)} already in {args.output}'
                                            if args.resume else ''))
    bar = ProgressBar(total, len(done))
    start = time.perf_counter()
    table = sweep.run_sweep(spec, scheduler=args.scheduler, workers=args.workers, done=done,
                            output=args.output, progress=bar,
                            say=lambda line: print(line, flush=True),
                            cases_per_task=args.cases_per_task)
    wall = time.perf_counter() - start
    failed = int((table['error'] != '').sum())
    print(f'wrote {args.output}: {total} cases ({failed} failed) in {format_duration(wall)}')
    if failed:
        first = table[table['error'] != ''].iloc[0]
        print(f'  first failure, case {first["case"]}: {first["error"]}')
    return 0
