"""Cost of the lower-limb muscle path geometry (18 muscles) per 1 ms step, in microseconds.

Prints medians over repeats of the mean cost per call of
:func:`fes_sim.body.paths.kernels.path_kinematics` (lengths, dL/dt and moment arms of
all muscles at once), three ways: called from a compiled loop (as the engine's
fused step would call it: no Python dispatch) and called from Python (one
dispatch per call, with the packed arrays and with the tuple of arrays),
at random postures; and the real-time factor the
geometry alone would allow at a 1 ms step. Run from the repository root
with fes_sim importable: python bench/bench_paths.py [--repeats N] [--steps N]
"""

import statistics
import time
from typing import Callable

from numba import njit
import numpy as np

from bench_cli import repeats_and_steps_main
from fes_sim.body.paths.geometry import PathGeometry
from fes_sim.body.paths.kernels import path_kinematics, path_kinematics_packed
from fes_sim.body.urdf import JOINT_NAMES

STEP_S = 1e-3


@njit(cache=True, nogil=True)
def _compiled_loop(qs, v, arrays, lengths, rates, arms):
    status = 0
    for k in range(qs.shape[0]):
        status |= path_kinematics(qs[k], v, arrays, lengths, rates, arms)
    return status


def postures(n: int, seed: int = 1) -> np.ndarray:
    """Return n random postures over JOINT_NAMES (rad), leg joints in their nominal ranges."""
    rng = np.random.default_rng(seed)
    qs = np.zeros((n, len(JOINT_NAMES)))
    for side in ('right', 'left'):
        for joint, low, high in (('hip_flexion', -0.3, 1.8), ('hip_rotation', -0.5, 0.5),
                                 ('hip_adduction', -0.4, 0.3), ('knee', 0.0, 2.2),
                                 ('ankle_dorsiflexion', -0.7, 0.3),
                                 ('ankle_inversion', -0.2, 0.5)):
            qs[:, JOINT_NAMES.index(f'{side}_{joint}')] = rng.uniform(low, high, n)
    return qs


def measure(repeats: int = 5, steps: int = 20000, say: Callable[[str], None] = print) -> dict:
    """Median cost per call (us) compiled-loop and from Python, and the real-time factor.

    The signature bench/run_all.py calls (``say`` prints a line of output).
    """
    geometry = PathGeometry.from_yaml()
    n_m = len(geometry.muscle_names)
    qs = postures(steps)
    v = np.full(len(JOINT_NAMES), 0.5)
    lengths = np.empty(n_m)
    rates = np.empty(n_m)
    arms = np.zeros((n_m, len(JOINT_NAMES)))
    a = geometry.arrays
    _compiled_loop(qs[:10], v, a, lengths, rates, arms)   # compile / warm up
    ints, floats = geometry.packed
    path_kinematics_packed(qs[0], v, ints, floats, lengths, rates, arms)
    loop, packed, python = [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        _compiled_loop(qs, v, a, lengths, rates, arms)
        loop.append((time.perf_counter() - start) / steps * 1e6)
        start = time.perf_counter()
        for k in range(steps):
            path_kinematics_packed(qs[k], v, ints, floats, lengths, rates, arms)
        packed.append((time.perf_counter() - start) / steps * 1e6)
        start = time.perf_counter()
        for k in range(steps):
            path_kinematics(qs[k], v, a, lengths, rates, arms)
        python.append((time.perf_counter() - start) / steps * 1e6)
    compiled_us = statistics.median(loop)
    r = {'muscles': n_m, 'compiled_loop_us': compiled_us, 'compiled_loop_min_us': min(loop),
         'python_call_packed_us': statistics.median(packed),
         'python_call_tuple_us': statistics.median(python),
         'real_time_factor_geometry_only': STEP_S * 1e6 / compiled_us}
    say(f'path geometry, {n_m} muscles, per step (median of {repeats} x {steps} steps):')
    say(f'  from a compiled loop   {r["compiled_loop_us"]:8.2f} us  '
        f'(geometry alone: {r["real_time_factor_geometry_only"]:.0f}x real time at 1 ms)')
    say(f'  (fastest repeat        {r["compiled_loop_min_us"]:8.2f} us)')
    say(f'  from Python, packed    {r["python_call_packed_us"]:8.2f} us  '
        f'(path_kinematics_packed: 3 data arrays)')
    say(f'  from Python, tuple     {r["python_call_tuple_us"]:8.2f} us  '
        f'(path_kinematics: a tuple of 24 arrays)')
    return r


def rows(f: dict) -> list[tuple]:
    """Return the rows of bench/run_all.py's table for the figures of :func:`measure`."""
    return [(f'muscle path geometry, {f["muscles"]} muscles', f'{f["compiled_loop_us"]:.2f} us',
             f'{f["real_time_factor_geometry_only"]:.0f}x real time alone; from Python '
             f'{f["python_call_packed_us"]:.1f} us (packed)')]


def main() -> None:
    repeats_and_steps_main(__doc__, measure, repeats=5, steps=20000)


if __name__ == '__main__':
    main()
