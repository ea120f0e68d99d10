"""Synthetic recovery: simulate known parameters on the identification protocol, fit them back.

For each family, ``sets`` parameter sets are drawn uniformly within
:data:`SPREAD` of the family's defaults; each is simulated on
config/identification.yaml (10 s at 1 kHz, the right quadriceps), fitted
from the defaults noise-free and with Gaussian noise of standard deviation
:data:`NOISE_FRACTION` of the trace's peak, and the relative errors
(fitted - true) / true are summarised per parameter. docs/identification.md
quotes the table this prints::

    .venv/bin/python -m fes_sim.identify.recovery [--sets 20] [--family demar ...]
"""

import argparse
import copy
import sys
import time
from typing import Callable, Optional, Sequence

import numpy as np

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.identify.fit import identify
from fes_sim.identify.simulate import parse_signal, simulator, with_values

MUSCLE = 'right_quadriceps'
# Parameters fitted per family: the five each family's protocol is meant to identify.
FITTED = {
    'demar': ('f_m', 'k_s', 'u_p', 'u_m', 't_c'),
    'ding2003': ('a_rest', 'km_rest', 'tau1_rest', 'tau2', 'tau_c'),
    'ding2007': ('a_scale', 'km_rest', 'tau1_rest', 'pd0', 'pdt'),
    'hmed2018': ('a_rest', 'km_rest', 'tau1_rest', 'b_s', 'i_s'),
}
# True values are drawn within this fraction of the defaults [chosen: +-30 % spans the
# spread of the published fits of one model between subjects (Ding 2003, Benoussaad 2013)].
SPREAD = 0.3
# Measurement noise: standard deviation, a fraction of the trace's peak [the 2 % asked of
# the validation].
NOISE_FRACTION = 0.02


def protocol(model: str) -> scenario.Scenario:
    """config/identification.yaml with its muscle of family ``model`` (defaults, no fatigue)."""
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'identification.yaml'))
    entry = dict(data['muscles'][MUSCLE])
    entry['model'] = model
    if model != 'demar':
        entry.pop('variant', None)
    data['muscles'] = {MUSCLE: entry}
    return scenario.from_mapping(data, config_dir())


def recover(model: str, sets: int = 20, seed: int = 0,
            say: Callable[[str], None] = print) -> dict:
    """Relative errors of the fitted parameters of ``sets`` drawn sets, noise-free and noisy.

    Returns {'names', 'true' (sets, p), 'noise_free' and 'noisy' (sets, p) relative
    errors, 'stderr' (sets, p) relative standard errors of the noisy fits, 'seconds'
    (sets, 2) fit times, 'converged' (sets, 2)}.
    """
    sc = protocol(model)
    base = sc.muscle_params[0]
    names = FITTED[model]
    sim = simulator(sc, MUSCLE, parse_signal('force'), sc.duration_s)
    rng = np.random.default_rng(seed)
    out = {key: np.zeros((sets, len(names))) for key in ('true', 'noise_free', 'noisy',
                                                         'stderr')}
    seconds = np.zeros((sets, 2))
    converged = np.zeros((sets, 2), dtype=bool)
    for k in range(sets):
        true = {n: getattr(base, n) * (1.0 + rng.uniform(-SPREAD, SPREAD)) for n in names}
        clean = sim.trace(with_values(base, true))
        noisy = clean + rng.normal(0.0, NOISE_FRACTION * np.max(np.abs(clean)), clean.size)
        out['true'][k] = [true[n] for n in names]
        for j, (key, y) in enumerate((('noise_free', clean), ('noisy', noisy))):
            start = time.perf_counter()
            fit = identify(sc, MUSCLE, sim.t, y, names)
            seconds[k, j] = time.perf_counter() - start
            converged[k, j] = fit.converged
            out[key][k] = [fit.params[n] / true[n] - 1.0 for n in names]
            if key == 'noisy':
                out['stderr'][k] = [fit.stderr[n] / abs(true[n]) for n in names]
        say(f'{model} set {k + 1}/{sets}: largest error noise-free '
            f'{np.max(np.abs(out["noise_free"][k])):.2e}, noisy '
            f'{np.max(np.abs(out["noisy"][k])):.2e} ({seconds[k].sum():.1f} s)')
    return {'names': names, **out, 'seconds': seconds, 'converged': converged}


def table(results: dict) -> str:
    """Markdown table: per family and parameter, the distribution of |relative error| (%)."""
    rows = ['| family | parameter | noise-free: max | 2 % noise: median | 90th pct | max | '
            'median stderr |', '|---|---|---|---|---|---|---|']
    for model, r in results.items():
        for j, name in enumerate(r['names']):
            clean = 100.0 * np.abs(r['noise_free'][:, j])
            noisy = 100.0 * np.abs(r['noisy'][:, j])
            se = 100.0 * r['stderr'][:, j]
            rows.append(f'| {model} | `{name}` | {clean.max():.2g} % | {np.median(noisy):.2g} % '
                        f'| {np.percentile(noisy, 90):.2g} % | {noisy.max():.2g} % | '
                        f'{np.median(se):.2g} % |')
    return '\n'.join(rows)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the recovery of every family (or those given) and print the table."""
    parser = argparse.ArgumentParser(prog='python -m fes_sim.identify.recovery',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--sets', type=int, default=20)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--family', nargs='+', choices=sorted(FITTED), default=list(FITTED))
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    results = {}
    for model in args.family:
        results[model] = recover(model, args.sets, args.seed)
    print(table(results))
    for model, r in results.items():
        print(f'{model}: {int(r["converged"].sum())} of {r["converged"].size} fits converged; '
              f'fit time median {np.median(r["seconds"]):.2f} s, max {r["seconds"].max():.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
