"""In-process engine speed on the shipped scenarios: real-time factor, median of repeats.

Runs each scenario after a warm-up (compilation and cache loading excluded),
with the compiled loop (the default) and step by step in Python, which must
give identical numbers. Targets: swing-up >= 100x real time; the fatigue
scenario (180 s simulated, Bickel 2004's protocol) >= 100x with each muscle
model family (the shipped Ding 2003 and the others by its `model` key; step by
step in Python once, it is long); the lower limb (config/lower_limb.yaml):
all 18 muscles stimulated with the right knee free (the compiled path loop)
>= 100x, and the shipped knee_extension (knees held) and kick (hip, knee and
ankle free: a chain, on the compiled tree step) and standing (both legs on a
vertical pelvis, feet on the floor).
Also the parts of the 18-muscle step, each in a compiled loop of its own:
the muscle kernel with every muscle stimulated at 50 Hz, and the paths of
the muscles the free knee moves. And the scenarios on the compiled tree
dynamics (chains of free joints, a floating base: :mod:`fes_sim.body.tree`)
side by side with the same scenario stepped with ``pinocchio.aba`` from
Python (``body.compiled: false``), with their ratio: kick >= 100x real time,
standing >= 20x.

    .venv/bin/python bench/bench_engine.py [--repeats N] [--json OUT.json]
"""

import sys
import time

from numba import njit
import numpy as np

from bench_cli import repeats_main
from fes_sim import scenario
from fes_sim.body.paths.kernels import path_kinematics_into, path_work, unpack
from fes_sim.files import config_dir
from fes_sim.muscle import kernel
from fes_sim.sim import engine

TARGET_SWING_UP_RTF = 100.0
TARGET_FATIGUE_RTF = 100.0
TARGET_LOWER_LIMB_RTF = 100.0
# Scenarios on the tree dynamics and their real-time targets (x) [project targets].
TREE_TARGETS_RTF = {'kick': 100.0, 'standing': 20.0}
# Simulated time (s) of the one run through pinocchio.aba from Python (it is slow).
PINOCCHIO_RUN_S = 2.0


def lower_limb_scenario() -> scenario.Scenario:
    """All 18 lower-limb muscles, seated, right knee free, every muscle at 50 Hz, 2 s."""
    from fes_sim.body.paths.geometry import PathGeometry
    names = list(PathGeometry.from_yaml().muscle_names)
    data = {'name': 'lower_limb_18', 'duration': 2.0,
            'body': {'posture': 'seated', 'free_joints': ['right_knee'],
                     'passive': {'damping_n_m_s_per_rad': 0.3, 'knee_ligament': True}},
            'geometry': 'lower_limb.yaml', 'muscles': {n: {} for n in names},
            'stimulation': [{'type': 'train', 'channels': names, 'start': 0.1,
                             'duration': 1.5, 'pulse_width': 3e-4, 'intensity': 0.05,
                             'frequency': 50.0}]}
    return scenario.from_mapping(data, config_dir())


@njit(cache=False)
def _kernel_loop(n, state, table, pw, amp, freq, eps, deps, dt, out):
    for k in range(n):
        kernel.step(state, table, pw, amp, freq, eps, deps, k * dt, dt, out)


@njit(cache=False)
def _paths_loop(n, ints, floats, position, velocity, free, joints, muscles, lengths, rates,
                arms):
    a = unpack(ints, floats)
    work = path_work(a.j_q.shape[0])
    for k in range(n):
        position[free[0]] = 0.5 + 1e-6 * k
        path_kinematics_into(position, velocity, a, joints, muscles, work, lengths, rates, arms)


def step_parts(sc: scenario.Scenario, repeats: int, n: int = 2000) -> dict:
    """Return the 18-muscle step's kernel (all stimulated) and moving paths, us per step."""
    coupling = engine.Engine(sc).coupling
    muscles = coupling.new_muscles()
    m = len(muscles)
    stim = (np.full(m, 3e-4), np.full(m, 0.05), np.full(m, 50.0))
    ints, floats, _, free, _, posture, _, _ = coupling.path_terms
    joints, moving, _ = coupling.moving_parts()
    found: dict = {'kernel_us': [], 'moving_paths_us': []}
    for r in range(repeats + 1):
        state, out = muscles.state.copy(), muscles.out.copy()
        start = time.perf_counter()
        _kernel_loop(n, state, muscles.table, *stim, np.zeros(m), np.zeros(m), sc.step_s, out)
        kernel_us = (time.perf_counter() - start) / n * 1e6
        position = posture.copy()
        arrays = (np.empty(m), np.empty(m), np.zeros((m, len(posture))))
        start = time.perf_counter()
        _paths_loop(n, ints, floats, position, np.zeros(len(posture)), free, joints, moving,
                    *arrays)
        paths_us = (time.perf_counter() - start) / n * 1e6
        if r:                    # the first round compiles the loops
            found['kernel_us'].append(kernel_us)
            found['moving_paths_us'].append(paths_us)
    return {'kernel_us': float(np.median(found['kernel_us'])),
            'moving_paths_us': float(np.median(found['moving_paths_us'])),
            'moving_muscles': int(len(moving)), 'muscles': m}


def tree_dynamics(repeats: int, say=print) -> dict:
    """Return the tree-dynamics scenarios' real-time factors, compiled and via Pinocchio.

    Compiled: the engine's fused loop on the tree step (median of
    ``repeats``, the whole scenario); Pinocchio: the same scenario with
    ``body.compiled: false`` (``pinocchio.aba`` from Python, one run of its
    first PINOCCHIO_RUN_S: it is slow).
    """
    from dataclasses import replace
    say('tree dynamics in the engine: compiled vs pinocchio.aba from Python')
    say(f'{"scenario":>17} {"sim s":>6} {"compiled x":>11} {"pinocchio x":>12} {"ratio":>7} '
        f'{"target":>7}')
    figures = {}
    for name, target in TREE_TARGETS_RTF.items():
        sc = scenario.load(config_dir() / f'{name}.yaml')
        slow = replace(sc, body=replace(sc.body, compiled=False))
        engine.run(sc, duration_s=0.05)
        engine.run(slow, duration_s=0.05)
        compiled = float(np.median([engine.run(sc).realtime_factor for _ in range(repeats)]))
        python = engine.run(slow, duration_s=min(sc.duration_s, PINOCCHIO_RUN_S)
                            ).realtime_factor
        met = 'met' if compiled >= target else 'NOT met'
        say(f'{name:>17} {sc.duration_s:>6g} {compiled:>11.0f} {python:>12.3g} '
            f'{compiled / python:>6.0f}x {target:>5g}x {met}')
        figures[name] = {'compiled_rtf': compiled, 'pinocchio_rtf': python,
                         'ratio': compiled / python, 'target_rtf': target}
    return figures


def fatigue_scenarios() -> dict:
    """config/fatigue.yaml with each muscle model family (fatigue on), by label."""
    from fes_sim.muscle.models import FAMILY_NAMES
    data = scenario.read_yaml(config_dir() / 'fatigue.yaml')
    shipped = data['muscles']['right_quadriceps']['model']
    found = {'fatigue': scenario.from_mapping(data, config_dir())}
    for family in FAMILY_NAMES:
        if family != shipped:
            data['muscles']['right_quadriceps']['model'] = family
            found[f'fatigue/{family}'] = scenario.from_mapping(data, config_dir())
    return found


def measure(repeats: int = 5, say=print) -> dict:
    """Real-time factors of the shipped scenarios, compiled loop and step by step."""
    figures = {}
    say(f'in-process engine, median real-time factor of {repeats} runs')
    say(f'{"scenario":>17} {"sim s":>6} {"fused x":>9} {"python x":>9} {"ratio":>6} '
        f'{"us/step":>8}')
    cases = {name: scenario.load(config_dir() / f'{name}.yaml')
             for name in ('swing_up', 'pendulum', 'isometric')}
    cases.update(fatigue_scenarios())
    cases['lower_limb_18'] = lower_limb_scenario()
    cases.update({name: scenario.load(config_dir() / f'{name}.yaml')
                  for name in ('knee_extension', 'kick')})
    for name, sc in cases.items():
        engine.run(sc, duration_s=0.05)
        engine.run(sc, duration_s=0.05, fused=False)
        # Without a compiled loop (kick: chained free joints) the default run is step by step.
        fuses = engine.can_fuse(engine.Engine(sc))
        fused = [engine.run(sc).realtime_factor for _ in range(repeats if fuses else 1)]
        python = ([engine.run(sc, fused=False).realtime_factor
                   for _ in range(1 if name.startswith('fatigue') else repeats)]
                  if fuses else fused)
        f, p = float(np.median(fused)), float(np.median(python))
        us_step = sc.step_s / f * 1e6
        say(f'{name:>17} {sc.duration_s:>6g} {f:>9.0f} {p:>9.0f} {f / p:>5.1f}x '
            f'{us_step:>8.2f}')
        figures[name] = {'fused_rtf': f, 'python_rtf': p, 'us_per_step_fused': us_step}
    ok = figures['swing_up']['fused_rtf'] >= TARGET_SWING_UP_RTF
    say(f'swing-up target >= {TARGET_SWING_UP_RTF:g}x: {"met" if ok else "NOT met"}')
    slow = [n for n, v in figures.items() if n.startswith('fatigue')
            and v['fused_rtf'] < TARGET_FATIGUE_RTF]
    say(f'fatigue target >= {TARGET_FATIGUE_RTF:g}x, every family: '
        f'{"met" if not slow else "NOT met: " + ", ".join(slow)}')
    ok = figures['lower_limb_18']['fused_rtf'] >= TARGET_LOWER_LIMB_RTF
    say(f'18 lower-limb muscles target >= {TARGET_LOWER_LIMB_RTF:g}x: '
        f'{"met" if ok else "NOT met"}')
    parts = step_parts(cases['lower_limb_18'], repeats)
    figures['lower_limb_18'].update(parts)
    say(f'lower_limb_18 step parts, each in a compiled loop: kernel of {parts["muscles"]} '
        f'stimulated muscles {parts["kernel_us"]:.2f} us, paths of the '
        f'{parts["moving_muscles"]} muscles the knee moves {parts["moving_paths_us"]:.2f} us '
        f'(whole step {figures["lower_limb_18"]["us_per_step_fused"]:.2f} us)')
    figures['tree_dynamics'] = tree_dynamics(repeats, say)
    return figures


def main() -> int:
    repeats_main(__doc__, measure, 'engine', repeats=5)
    return 0


if __name__ == '__main__':
    sys.exit(main())
