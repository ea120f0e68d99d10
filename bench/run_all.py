"""Every fes_sim benchmark in one run: their own output, one table, and a JSON file.

Runs bench_muscle, bench_engine, bench_cycling, bench_body, bench_paths, bench_analysis,
bench_replay, bench_cosim, bench_live, bench_startup, bench_identify, bench_sweep and
bench_gym (each figure measured in the same run as the figure it is compared with), prints
one table of the headline figures and writes every figure, with the machine (CPU model,
cores, Python, load average before and after, date, commit), to ``out/bench.json``. ``make
bench`` runs it.

    .venv/bin/python bench/run_all.py [--json out/bench.json] [--quick] [--only NAME ...]

--quick: smaller runs (a check that everything works, not figures to quote).
"""

import argparse
from datetime import datetime, timezone
import importlib
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import time
from typing import Any, Callable

BENCH_DIR = Path(__file__).resolve().parent
REPO_ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))
sys.path.insert(0, str(REPO_ROOT))

# name -> (full run, quick run): keyword arguments of the script's measure().
SETTINGS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    'bench_muscle': ({}, {}),
    'bench_engine': ({'repeats': 5}, {'repeats': 1}),
    'bench_cycling': ({'repeats': 5}, {'repeats': 1}),
    'bench_body': ({'repeats': 5, 'steps': 20000}, {'repeats': 1, 'steps': 2000}),
    'bench_paths': ({'repeats': 5, 'steps': 20000}, {'repeats': 1, 'steps': 2000}),
    'bench_analysis': ({'minutes': 10.0, 'repeats': 3, 'ros2_repeats': 1},
                       {'minutes': 0.2, 'repeats': 1, 'ros2_repeats': 1}),
    'bench_replay': ({'seconds': 60.0, 'paced_seconds': 10.0},
                     {'seconds': 3.0, 'paced_seconds': 1.0}),
    'bench_cosim': ({'repeats': 3, 'duration_s': 2.0},
                    {'repeats': 1, 'duration_s': 0.3, 'pings': 200}),
    'bench_live': ({'repeats': 3, 'duration_s': 2.0}, {'repeats': 1, 'duration_s': 0.3}),
    'bench_startup': ({'repeats': 5}, {'repeats': 1}),
    'bench_identify': ({'repeats': 5}, {'repeats': 1}),
    'bench_sweep': ({'repeats': 3, 'cases': 200}, {'repeats': 1, 'cases': 40}),
    'bench_gym': ({'repeats': 5, 'steps': 4000}, {'repeats': 1, 'steps': 400}),
}


def machine() -> dict[str, Any]:
    """Describe the machine the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                cpu = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO_ROOT,
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                                    cwd=REPO_ROOT, capture_output=True, text=True).stdout)
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = '', False
    return {'cpu': cpu, 'cores': os.cpu_count(), 'python': platform.python_version(),
            'platform': platform.platform(), 'commit': commit, 'uncommitted_changes': dirty,
            'date_utc': datetime.now(timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ')}


def _rows_muscle(f: dict) -> list[tuple]:
    rows = []
    families = f.get('families', {})
    for n, v in f.items():
        if n == 'families':
            continue
        speed_up = v['interpreted_us'] / v['step_us']
        rows.append((f'muscle step, {n} muscles', f'{v["step_us"]:.2f} us',
                     f'interpreted {v["interpreted_us"]:.0f} us ({speed_up:.0f}x)'
                     + (f'; target <= {v["target_us"]:g} us' if v['target_us'] else '')))
    for label, v in families.items():
        if label != 'demar mix':
            rows.append((f'kernel step, {label}', f'{v[4]:.2f} / {v[64]:.2f} us (4 / 64)',
                         f'{v[4] / families["demar mix"][4]:.2f}x / '
                         f'{v[64] / families["demar mix"][64]:.2f}x the DEMAR mix'
                         + ('; target <= 2x' if 'fatigue' in label else '')))
    return rows


def _rows_engine(f: dict) -> list[tuple]:
    return [(f'engine {name}', f'{v["fused_rtf"]:.0f}x real time',
             f'step by step in Python {v["python_rtf"]:.0f}x; {v["us_per_step_fused"]:.2f} us '
             'per step' + ('; target >= 100x' if name in ('swing_up', 'lower_limb_18') or
                           name.startswith('fatigue') else ''))
            for name, v in f.items() if name != 'tree_dynamics'] + [
        (f'engine {name}, tree dynamics', f'{v["compiled_rtf"]:.0f}x real time',
         f'pinocchio.aba from Python {v["pinocchio_rtf"]:.3g}x ({v["ratio"]:.0f}x faster); '
         f'target >= {v["target_rtf"]:g}x')
        for name, v in f.get('tree_dynamics', {}).items()] + [
        ('engine lower_limb_18, its parts', f'kernel {v["kernel_us"]:.2f} us',
         f'paths of the {v["moving_muscles"]} muscles the knee moves {v["moving_paths_us"]:.2f} '
         f'us; each in a compiled loop of its own')
        for v in [f.get('lower_limb_18', {})] if 'kernel_us' in v]


def _rows_cycling(f: dict) -> list[tuple]:
    import bench_cycling
    return bench_cycling.rows(f)


def _rows_body(f: dict) -> list[tuple]:
    return [(f'body: {label}', f'{v["us_per_step"]:.2f} us', f'{v["rtf"]:.1f}x real time')
            for label, v in f.items()]


def _rows_paths(f: dict) -> list[tuple]:
    import bench_paths
    return bench_paths.rows(f)


def _rows_analysis(f: dict) -> list[tuple]:
    return [(f'load {f["minutes"]:g} min at 1 kHz ({f["messages"]} msgs, {f["size_mb"]:.0f} MB)',
             f'{f["fes_sim_s"]:.2f} s', f'mcap_ros2 decoder {f["mcap_ros2_s"]:.1f} s: '
             f'{f["ratio"]:.1f}x faster')]


def _rows_replay(f: dict) -> list[tuple]:
    r, z, p = f['read'], f['rate_0'], f['paced']
    return [(f'replay: read {f["seconds"]:g} s in order, streaming', f'{r["streaming_s"]:.2f} s',
             f'all at once {r["all_s"]:.2f} s; peak memory {r["streaming_peak_mb"]:.1f} MB '
             f'vs {r["all_peak_mb"]:.1f} MB'),
            ('replay: rate 0 to a subscriber', f'{z["events_per_s"] / 1e3:.1f}k events/s',
             f'{z["rtf"]:.1f}x real time; received {z["received"]} of {z["messages"]}'),
            *[('replay: rate 0, volatile topics only', f'{v["events_per_s"] / 1e3:.1f}k events/s',
               f'{v["rtf"]:.1f}x real time; received {v["received"]} of {v["messages"]}')
              for v in [f.get('rate_0_volatile')] if v],
            (f'replay: paced at rate {p["rate"]:g}', f'late {p["late_median_ms"]:.2f} ms median',
             f'p99 {p["late_p99_ms"]:.2f} ms; received {p["received"]} of {p["messages"]}')]


def _rows_cosim(f: dict) -> list[tuple]:
    cross, single = f['cross_process_us_per_step'], f['single_process_us_per_step']
    ratio, rtf = f['cross_process_ratio_to_rtt'], f['single_process_rtf']
    rows = [('rclpy round trip, two processes', f'{f["rtt_cross_process_us"]:.0f} us',
             f'one process {f["rtt_in_process_us"]:.0f} us'),
            ('co-sim across processes, per step', f'{cross["no_recorder"]:.0f} us',
             f'{ratio["no_recorder"]:.2f} x RTT (target <= 1.5); with recorder '
             f'{cross["recorder"]:.0f} us = {ratio["recorder"]:.2f} x RTT'),
            ('co-sim --single-process', f'{rtf["no_recorder"]:.1f}x real time',
             f'{single["no_recorder"]:.0f} us per step (target >= 10x); with the recorder '
             f'{rtf["recorder"]:.1f}x ({single["recorder"]:.0f} us)'),
            ('in-process engine, swing-up', f'{f["engine_rtf"]:.0f}x real time', ''),
            ('recording overhead (with / without)',
             f'{f["recording_overhead"]["single_process"]:.2f} one process',
             f'{f["recording_overhead"]["cross_process"]:.2f} across processes')]
    if 'recording_overhead_long' in f:
        long = f['recording_overhead_long']
        rows.append(('recording overhead, 20 s runs', f'{long["single_process"]:.2f} one process',
                     f'{long["cross_process"]:.2f} across processes (target <= 1.15)'))
    for n, v in f['muscles_us_per_step'].items():
        rows.append((f'{n} muscles, per step', f'engine {v["engine"]:.1f} us',
                     f'one process {v["single_process"]:.0f} us; across processes '
                     f'{v["cross_process"]:.0f} us'))
    rows.append(('muscle nodes 1 / 2 / 4, per step',
                 ' / '.join(f'{v:.0f}' for v in f['muscle_nodes_us_per_step'].values()) + ' us',
                 'across processes'))
    for name, rtf in f.get('body_scenarios_rtf_recorded', {}).items():
        rows.append((f'co-sim {name} across processes, recorded', f'{rtf:.2f}x real time',
                     'target >= 1x'))
    return rows


def _rows_live(f: dict) -> list[tuple]:
    import bench_live
    return bench_live.rows(f)


def _rows_startup(f: dict) -> list[tuple]:
    import bench_startup
    return bench_startup.rows(f)


def _rows_identify(f: dict) -> list[tuple]:
    return [(f'identify: 5 DEMAR parameters, 10 s at 1 kHz, {label}',
             f'{v["median_s"]:.1f} s median',
             f'max {v["max_s"]:.1f} s; {v["model_runs"]:.0f} model runs, '
             f'{v["ms_per_run"]:.1f} ms each; target < {v["target_s"]:g} s')
            for label, v in f.items()]


def _rows_sweep(f: dict) -> list[tuple]:
    cpu = f['cpu_ms_per_case']
    return [(f'sweep, {f["cases"]} cases of 1 s, LocalCluster of {f["workers"]}',
             f'{f["dask_cases_per_s"]:.1f} cases/s',
             f'one process {f["serial_cases_per_s"]:.1f} cases/s: {f["ratio"]:.2f}x '
             f'(target >= {f["target_ratio"]:g}x), {f["ratio_of_ceiling"]:.2f} of two processes\' '
             f'{f["two_process_ratio"]:.2f}x on the same cases (target >= '
             f'{f["target_of_ceiling"]:g}); start-up '
             f'{f["startup_s"]:.1f} s, counted {f["ratio_with_startup"]:.2f}x'),
            ('sweep, CPU per case', f'{cpu["one_process"]:.1f} ms one process',
             f'Dask workers {cpu["dask_workers"]:.1f} ms + client and scheduler '
             f'{cpu["dask_client_scheduler"]:.1f} ms'),
            (f'sweep, {f["cases_per_task"]} cases per task',
             f'{f["ratio_cases_per_task"]:.2f}x one process',
             f'tasks of arithmetic as long as a case: two processes '
             f'{f["two_process_arithmetic_ratio"]:.2f}x, the LocalCluster '
             f'{f["dask_floor_ratio"]:.2f}x')]


def _rows_gym(f: dict) -> list[tuple]:
    import bench_gym
    return bench_gym.rows(f)


ROWS: dict[str, Callable[[dict], list[tuple]]] = {
    'bench_muscle': _rows_muscle, 'bench_engine': _rows_engine,
    'bench_cycling': _rows_cycling, 'bench_body': _rows_body,
    'bench_paths': _rows_paths,
    'bench_analysis': _rows_analysis, 'bench_replay': _rows_replay, 'bench_cosim': _rows_cosim,
    'bench_live': _rows_live, 'bench_startup': _rows_startup,
    'bench_identify': _rows_identify, 'bench_sweep': _rows_sweep, 'bench_gym': _rows_gym}


def table(results: dict[str, Any]) -> str:
    rows = [('figure', 'value', 'compared with')]
    for name, figures in results.items():
        if isinstance(figures, dict) and 'error' not in figures:
            rows += ROWS[name](figures)
        else:
            rows.append((name, 'FAILED', str(figures.get('error', ''))[:60]))
    widths = [max(len(str(r[i])) for r in rows) for i in range(2)]
    lines = [f'{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]}' for r in rows]
    lines.insert(1, '-' * min(120, max(len(line) for line in lines)))
    return '\n'.join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--json', type=Path, default=REPO_ROOT / 'out' / 'bench.json')
    parser.add_argument('--quick', action='store_true', help='small runs, to check the set-up')
    parser.add_argument('--only', nargs='+', choices=sorted(SETTINGS), help='these benches only')
    args = parser.parse_args()
    names = args.only or list(SETTINGS)
    info = machine()
    info['load_average_before'] = list(os.getloadavg())
    results: dict[str, Any] = {}
    durations: dict[str, float] = {}
    failed = False
    for name in names:
        print(f'== {name}', flush=True)
        start = time.perf_counter()
        try:
            module = importlib.import_module(name)
            kwargs = SETTINGS[name][1 if args.quick else 0]
            results[name] = module.measure(**kwargs, say=lambda line: print(line, flush=True))
        except Exception as err:  # noqa: B902 (report any bench's failure, run the others)
            failed = True
            results[name] = {'error': f'{type(err).__name__}: {err}'}
            print(f'{name} failed: {type(err).__name__}: {err}', file=sys.stderr, flush=True)
        durations[name] = time.perf_counter() - start
    info['load_average_after'] = list(os.getloadavg())
    info['bench_wall_s'] = durations
    info['quick'] = args.quick
    print()
    print(f'fes_sim benchmarks, {info["date_utc"]}, commit {info["commit"] or "?"}'
          f'{" (with uncommitted changes)" if info["uncommitted_changes"] else ""}')
    print(f'{info["cpu"]}, {info["cores"]} cores, Python {info["python"]}; load average '
          f'{info["load_average_before"][0]:.1f} before, {info["load_average_after"][0]:.1f} '
          f'after{"; QUICK run" if args.quick else ""}')
    print(table(results))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    partial = args.json.with_name(args.json.name + '.partial')
    partial.write_text(json.dumps({'machine': info, 'results': results}, indent=1,
                                  default=str) + '\n')
    partial.replace(args.json)
    print(f'wrote {args.json}')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
