"""A ride in the in-process engine: real-time factor of config/cycling.yaml, median of repeats.

The shipped 60 s trike ride (8 path muscles under the EMA team's
crank-angle pattern, the crank on its exact one-degree-of-freedom equation)
and the isokinetic ride (config/cycling_isokinetic.yaml), each after a
warm-up (compilation and numba's cache excluded). Target: cycling.yaml >=
50x real time. Also the parts of a step, each in a compiled loop of its
own: the muscle kernel (8 muscles stimulated at 30 Hz), the 8 paths at a
joint state, one RK4 step of the crank.

    .venv/bin/python bench/bench_cycling.py [--repeats N] [--json OUT.json]
"""

import sys
import time

from numba import njit
import numpy as np

from bench_cli import repeats_main
from fes_sim import scenario
from fes_sim.body.cycling.crank import crank_step
from fes_sim.body.paths.kernels import path_strains_into
from fes_sim.files import config_dir
from fes_sim.muscle import kernel
from fes_sim.sim import engine
from fes_sim.sim.cycling import Ride

TARGET_CYCLING_RTF = 50.0


@njit(cache=False)
def _kernel_loop(n, state, table, pw, amp, freq, eps, deps, dt, out):
    for k in range(n):
        kernel.step(state, table, pw, amp, freq, eps, deps, k * dt, dt, out)


@njit(cache=False)
def _paths_loop(n, ints, floats, l0, position, velocity, eps, deps, arms, lengths, rates):
    for k in range(n):
        position[0] = 1.0 + 1e-6 * k
        path_strains_into(ints, floats, l0, position, velocity, eps, deps, arms, lengths, rates)


@njit(cache=False)
def _crank_loop(n, tau, legs, crank, dt, kin):
    theta, omega = 0.3, 5.0
    for _ in range(n):
        theta, omega, _, _, _ = crank_step(theta, omega, tau, legs, crank, dt, 1, kin)
    return theta


def step_parts(sc: scenario.Scenario, repeats: int, n: int = 5000) -> dict:
    """Return a ride step's parts, us per step: the muscle kernel, the paths, the crank."""
    ride = Ride(sc)
    muscles, rider = ride.muscles, ride.rider
    m = len(muscles)
    ints, floats, l0 = ride.path_terms
    position, velocity = rider.joint_state(0.3, 5.0)
    found: dict = {'kernel_us': [], 'paths_us': [], 'crank_us': []}
    for r in range(repeats + 1):
        state, out = muscles.state.copy(), muscles.out.copy()
        start = time.perf_counter()
        _kernel_loop(n, state, muscles.table, np.full(m, 5e-4), np.full(m, 0.04),
                     np.full(m, 30.0), np.zeros(m), np.zeros(m), sc.step_s, out)
        kernel_us = (time.perf_counter() - start) / n * 1e6
        start = time.perf_counter()
        _paths_loop(n, ints, floats, l0, position.copy(), velocity, np.empty(m), np.empty(m),
                    np.zeros((m, len(position))), np.empty(m), np.empty(m))
        paths_us = (time.perf_counter() - start) / n * 1e6
        start = time.perf_counter()
        _crank_loop(n, np.array([3.0, -2.0, 3.0, -2.0]), rider.legs, rider.crank, sc.step_s,
                    np.empty((2, 6)))
        crank_us = (time.perf_counter() - start) / n * 1e6
        if r:                    # the first round compiles the loops
            found['kernel_us'].append(kernel_us)
            found['paths_us'].append(paths_us)
            found['crank_us'].append(crank_us)
    return {k: float(np.median(v)) for k, v in found.items()} | {'muscles': m}


def measure(repeats: int = 5, say=print) -> dict:
    """Real-time factors of the shipped rides and the parts of a step."""
    figures = {}
    say(f'ride in the in-process engine, median real-time factor of {repeats} runs')
    for name in ('cycling', 'cycling_isokinetic'):
        sc = scenario.load(config_dir() / f'{name}.yaml')
        engine.run(sc, duration_s=0.05)
        runs = [engine.run(sc) for _ in range(repeats)]
        rtf = float(np.median([r.realtime_factor for r in runs]))
        summary = runs[0].summary(20.0)
        say(f'{name:>19}: {sc.duration_s:g} s in {sc.duration_s / rtf:.2f} s, {rtf:.0f}x real '
            f'time, {sc.step_s / rtf * 1e6:.2f} us per step; mean cadence '
            f'{summary["mean_cadence_rpm"]:.1f} rpm, mean power {summary["mean_power_w"]:.1f} W '
            f'(last 20 s)')
        figures[name] = {'rtf': rtf, 'us_per_step': sc.step_s / rtf * 1e6,
                         'duration_s': sc.duration_s,
                         'mean_cadence_rpm': summary['mean_cadence_rpm'],
                         'mean_power_w': summary['mean_power_w']}
    ok = figures['cycling']['rtf'] >= TARGET_CYCLING_RTF
    say(f'cycling target >= {TARGET_CYCLING_RTF:g}x: {"met" if ok else "NOT met"}')
    parts = step_parts(scenario.load(config_dir() / 'cycling.yaml'), repeats)
    figures['cycling'].update(parts)
    say(f'ride step parts, each in a compiled loop: kernel of {parts["muscles"]} stimulated '
        f'muscles {parts["kernel_us"]:.2f} us, their paths {parts["paths_us"]:.2f} us, the '
        f'crank (RK4) {parts["crank_us"]:.2f} us (whole step '
        f'{figures["cycling"]["us_per_step"]:.2f} us)')
    return figures


def rows(f: dict) -> list[tuple]:
    """Return the headline rows of run_all's table."""
    out = [(f'engine ride {name}', f'{v["rtf"]:.0f}x real time',
            f'{v["us_per_step"]:.2f} us per step; {v["mean_cadence_rpm"]:.1f} rpm, '
            f'{v["mean_power_w"]:.1f} W' + ('; target >= 50x' if name == 'cycling' else ''))
           for name, v in f.items()]
    v = f.get('cycling', {})
    if 'kernel_us' in v:
        out.append(('engine ride, its parts', f'kernel {v["kernel_us"]:.2f} us',
                    f'paths {v["paths_us"]:.2f} us, crank {v["crank_us"]:.2f} us; each in a '
                    f'compiled loop of its own'))
    return out


def main() -> int:
    repeats_main(__doc__, measure, 'cycling', repeats=5)
    return 0


if __name__ == '__main__':
    sys.exit(main())
