"""Time of a 5-parameter DEMAR fit on 10 s of 1 kHz data: target under 60 s on this machine.

The data: config/identification.yaml (twitches, trains at 10-50 Hz, pulse
widths and intensities; knee held) simulated with f_m, k_s, u_p, u_m, t_c 15 %
off their defaults, plus Gaussian noise of 2 % of the peak force (a new noise
draw per repeat); the fit starts from the defaults. Two ways of predicting
the signal, measured in the same run:

- the muscle's force, its own compiled step alone (what ``fes-sim identify``
  uses for a force with every joint held);
- the knee torque, through the whole engine (what it uses for a torque or an
  angle).

Prints the median and largest wall time of ``repeats`` fits, the model runs
per fit and the time per model run.

    .venv/bin/python bench/bench_identify.py [--repeats 5] [--json OUT.json]
"""

import sys
import time

import numpy as np

from bench_cli import repeats_main

TARGET_S = 60.0
NAMES = ('f_m', 'k_s', 'u_p', 'u_m', 't_c')
OFFSET = 1.15    # true values: the defaults times this


def measure(repeats: int = 5, say=print) -> dict:
    """Median wall time (s) of ``repeats`` 5-parameter fits, per way of predicting."""
    from fes_sim import scenario
    from fes_sim.identify import identify, parse_signal
    from fes_sim.identify.simulate import simulator, with_values
    from fes_sim.files import config_dir
    sc = scenario.load(config_dir() / 'identification.yaml')
    base = sc.muscle_params[0]
    true = with_values(base, {n: getattr(base, n) * OFFSET for n in NAMES})
    figures = {}
    for label, signal in (('force, muscle alone', 'force'),
                          ('knee torque, whole engine', 'torque:right_knee')):
        sim = simulator(sc, 'right_quadriceps', parse_signal(signal), sc.duration_s)
        clean = sim.trace(true)
        identify(sc, 'right_quadriceps', sim.t, clean, ['f_m'])     # compile, warm up
        walls, runs, errors = [], [], []
        rng = np.random.default_rng(0)
        for _ in range(repeats):
            y = clean + rng.normal(0.0, 0.02 * np.max(np.abs(clean)), clean.size)
            start = time.perf_counter()
            fit = identify(sc, 'right_quadriceps', sim.t, y, list(NAMES), signal=signal)
            walls.append(time.perf_counter() - start)
            runs.append(fit.evaluations)
            errors.append(max(abs(fit.params[n] / (getattr(base, n) * OFFSET) - 1.0)
                              for n in NAMES))
        median = float(np.median(walls))
        figures[label] = {'median_s': median, 'max_s': float(np.max(walls)),
                          'model_runs': float(np.median(runs)),
                          'ms_per_run': 1e3 * median / float(np.median(runs)),
                          'largest_relative_error': float(np.max(errors)),
                          'samples': int(sim.t.size), 'target_s': TARGET_S}
        say(f'{label}: median {median:.2f} s (max {np.max(walls):.2f} s) over {repeats} fits, '
            f'{np.median(runs):.0f} model runs each ({figures[label]["ms_per_run"]:.1f} ms '
            f'per run); largest relative error {np.max(errors):.2%}; target < {TARGET_S:g} s: '
            f'{"met" if median < TARGET_S else "NOT met"}')
    return figures


def main() -> int:
    repeats_main(__doc__, measure, 'identify', repeats=5)
    return 0


if __name__ == '__main__':
    sys.exit(main())
