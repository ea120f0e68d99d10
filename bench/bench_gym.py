"""Environment steps per second of the Gymnasium tasks KneeTracking-v0 and Cycling-v0 (20 ms).

Prints medians over repeats of the control steps per second of one environment
(the bare FesEnv, and as ``gymnasium.make`` wraps it), of vectorised ones
(``gymnasium.make_vec``, sync and async, steps of every environment counted),
and, to compare, the control periods per second of the engine alone running
the task's scenario (``fes_sim.sim.engine.run``: the same compiled steps with
no agent in between); and the steps per second of one fes_sim/Cycling-v0
environment (the bare FesEnv on the ride's compiled loop). Actions: random,
drawn before the clock starts; an episode (400 steps; 1000 cycling) that ends
is reset inside the timing. Run from the
repository root with fes_sim importable:
python bench/bench_gym.py [--repeats N] [--steps N]
"""

import statistics
import time
from typing import Callable

import gymnasium
import numpy as np

from bench_cli import repeats_and_steps_main
from fes_sim.gym import register_envs
from fes_sim.gym.env import FesEnv
from fes_sim.scenario import load
from fes_sim.sim.engine import run

ENV_ID = 'fes_sim/KneeTracking-v0'
TARGET_STEPS_PER_S = 2000.0      # one environment [issue target: >= 2000 control steps/s]
CYCLING_ID = 'fes_sim/Cycling-v0'
CYCLING_TARGET_STEPS_PER_S = 1000.0   # one environment [issue target: >= 1000 steps/s]
VECTOR_ENVS = 2                  # one per core of the reference machine


def _steps_per_s(env: gymnasium.Env, steps: int, vector: int = 0) -> float:
    """Return the steps per second of ``steps`` steps of ``env`` (vector: number of sub-envs)."""
    rng = np.random.default_rng(0)
    space = env.single_action_space if vector else env.action_space
    actions = rng.uniform(space.low, space.high, size=(steps, max(vector, 1), space.shape[0]))
    if not vector:
        actions = actions[:, 0]
    env.reset(seed=0)
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if not vector and (terminated or truncated):
            env.reset()
    return steps * max(vector, 1) / (time.perf_counter() - start)


def measure(repeats: int = 5, steps: int = 4000, say: Callable[[str], None] = print) -> dict:
    """Median steps per second: one env, wrapped, vectorised sync and async, and the engine.

    The signature bench/run_all.py calls (``say`` prints a line of output).
    """
    register_envs()
    bare = FesEnv(ENV_ID)
    made = gymnasium.make(ENV_ID)
    cycling = FesEnv(CYCLING_ID)
    _steps_per_s(bare, 50)                      # compile / warm up
    _steps_per_s(cycling, 50)
    figures: dict[str, list[float]] = {'one_env': [], 'one_env_make': [], 'sync': [],
                                       'async': [], 'engine': [], 'cycling': []}
    vectors = {mode: gymnasium.make_vec(ENV_ID, num_envs=VECTOR_ENVS, vectorization_mode=mode)
               for mode in ('sync', 'async')}
    scenario = load(bare.task.scenario_path())
    try:
        for mode, env in vectors.items():
            _steps_per_s(env, 20, VECTOR_ENVS)
        run(scenario, duration_s=0.1)
        for _ in range(repeats):
            figures['one_env'].append(_steps_per_s(bare, steps))
            figures['one_env_make'].append(_steps_per_s(made, steps))
            for mode, env in vectors.items():
                figures[mode].append(_steps_per_s(env, steps // VECTOR_ENVS, VECTOR_ENVS))
            result = run(scenario)
            figures['engine'].append(result.realtime_factor / bare.task.control_period_s)
            figures['cycling'].append(_steps_per_s(cycling, steps))
    finally:
        for env in vectors.values():
            env.close()
    r = {name: statistics.median(values) for name, values in figures.items()}
    r.update({'envs': VECTOR_ENVS, 'control_period_s': bare.task.control_period_s,
              'target_steps_per_s': TARGET_STEPS_PER_S, 'steps': steps, 'repeats': repeats,
              'cycling_target_steps_per_s': CYCLING_TARGET_STEPS_PER_S})
    say(f'{ENV_ID}, control steps per second (median of {repeats} x {steps} steps, '
        f'{bare.task.control_period_s * 1e3:g} ms each):')
    say(f'  one env (FesEnv)             {r["one_env"]:8.0f}  (target >= {TARGET_STEPS_PER_S:g})')
    say(f'  one env (gymnasium.make)     {r["one_env_make"]:8.0f}')
    say(f'  {VECTOR_ENVS} envs, make_vec sync       {r["sync"]:8.0f}')
    say(f'  {VECTOR_ENVS} envs, make_vec async      {r["async"]:8.0f}')
    say(f'  engine alone, same scenario  {r["engine"]:8.0f}  (fes_sim.sim.engine.run)')
    say(f'{CYCLING_ID}, one env (FesEnv) {r["cycling"]:8.0f}  '
        f'(target >= {CYCLING_TARGET_STEPS_PER_S:g})')
    return r


def rows(f: dict) -> list[tuple]:
    """Return the rows of bench/run_all.py's table for the figures of :func:`measure`."""
    return [('gym KneeTracking-v0, one env', f'{f["one_env"]:.0f} steps/s',
             f'target >= {f["target_steps_per_s"]:g}; gymnasium.make {f["one_env_make"]:.0f}; '
             f'engine alone {f["engine"]:.0f}'),
            (f'gym KneeTracking-v0, {f["envs"]} envs', f'{f["async"]:.0f} steps/s (async)',
             f'sync {f["sync"]:.0f} steps/s'),
            ('gym Cycling-v0, one env', f'{f["cycling"]:.0f} steps/s',
             f'target >= {f["cycling_target_steps_per_s"]:g}')]


def main() -> None:
    repeats_and_steps_main(__doc__, measure, repeats=5, steps=4000)


if __name__ == '__main__':
    main()
