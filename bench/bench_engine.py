"""In-process engine speed on the shipped scenarios: real-time factor, median of repeats.

Runs each scenario after a warm-up (compilation and cache loading excluded),
with the compiled loop (the default) and step by step in Python, which must
give identical numbers. Target: swing-up >= 100x real time.

    .venv/bin/python bench/bench_engine.py [--repeats N] [--json OUT.json]
"""

import argparse
import json
import sys

import numpy as np

from fes_sim import scenario
from fes_sim.paths import config_dir
from fes_sim.sim import engine

TARGET_SWING_UP_RTF = 100.0


def measure(repeats: int = 5, say=print) -> dict:
    """Real-time factors of the shipped scenarios, compiled loop and step by step."""
    figures = {}
    say(f'in-process engine, median real-time factor of {repeats} runs')
    say(f'{"scenario":>10} {"sim s":>6} {"fused x":>9} {"python x":>9} {"ratio":>6} '
        f'{"us/step":>8}')
    for name in ('swing_up', 'pendulum', 'isometric'):
        sc = scenario.load(config_dir() / f'{name}.yaml')
        engine.run(sc, duration_s=0.05)
        engine.run(sc, duration_s=0.05, fused=False)
        fused = [engine.run(sc).realtime_factor for _ in range(repeats)]
        python = [engine.run(sc, fused=False).realtime_factor for _ in range(repeats)]
        f, p = float(np.median(fused)), float(np.median(python))
        us_step = sc.step_s / f * 1e6
        say(f'{name:>10} {sc.duration_s:>6g} {f:>9.0f} {p:>9.0f} {f / p:>5.1f}x '
            f'{us_step:>8.2f}')
        figures[name] = {'fused_rtf': f, 'python_rtf': p, 'us_per_step_fused': us_step}
    ok = figures['swing_up']['fused_rtf'] >= TARGET_SWING_UP_RTF
    say(f'swing-up target >= {TARGET_SWING_UP_RTF:g}x: {"met" if ok else "NOT met"}')
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--json', help='write the figures to this JSON file')
    args = parser.parse_args()
    figures = measure(args.repeats)
    if args.json:
        with open(args.json, 'w') as out:
            json.dump({'engine': figures}, out, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
