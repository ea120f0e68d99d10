"""``fes-sim identify``: fit a muscle's model parameters to a recording or a CSV measurement.

    fes-sim identify RUN.mcap --muscle NAME --fit P1,P2,... [--signal S] [-o FIT.json]
    fes-sim identify --scenario SCENARIO.yaml --data DATA.csv --muscle NAME --fit P1,...

Exit codes: 0 converged, 1 the fit did not converge (FIT.json says why),
2 bad input (an unknown parameter of the family, a CSV without the column,
a muscle not in the scenario, ...), one line on stderr.
"""

import argparse
import json
from pathlib import Path
from typing import Any

from fes_sim.exit_codes import BAD_INPUT, FAILED, SUCCESS

DESCRIPTION = (
    'Fit parameters of one muscle of a scenario to a measured signal: the force of the '
    'muscle, a joint torque or a free joint angle, from a recording (its scenario and its '
    'recorded signal) or from a CSV file (time column in s and the signal column) beside '
    "a scenario. Least squares (trust-region reflective, bounds) on the engine's step; "
    'standard errors and correlations from the Jacobian at the optimum. Exit 0 converged, '
    '1 not converged, 2 bad input (docs/identification.md).')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``fes-sim identify`` to ``parser``."""
    parser.add_argument('recording', nargs='?', metavar='RUN.mcap',
                        help='a recording: its scenario and recorded signal (or --scenario and '
                        '--data)')
    parser.add_argument('--scenario', metavar='SCENARIO.yaml',
                        help='the protocol, body and start values (with --data)')
    parser.add_argument('--data', metavar='DATA.csv',
                        help='the measurement: a time column (s) and the signal column')
    parser.add_argument('--muscle', required=True, help='the muscle whose parameters are fitted')
    parser.add_argument('--fit', required=True, metavar='P1,P2,...',
                        help="parameters of the muscle's model family, e.g. f_m,k_s,u_p; for a "
                        'muscle with a voluntary drive also its activation parameters '
                        'emd_s,gamma1,gamma2,shape_a (fitted from its EMG)')
    parser.add_argument('--signal', default='force', metavar='S',
                        help='force (N, default), torque:JOINT (N m, joint_states.effort) or '
                        'angle:JOINT (rad, a free joint)')
    parser.add_argument('--bounds', action='append', metavar='P=LO:HI',
                        help='bounds of a parameter (SI units; default: start / 10 to start x 10)')
    parser.add_argument('--start', action='append', metavar='P=V',
                        help="start value of a parameter (default: the scenario's)")
    parser.add_argument('--starts', type=int, default=1, metavar='N',
                        help='number of starting points, the others drawn inside the bounds '
                        '(default 1)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the drawn starting points (default 0)')
    parser.add_argument('--output', '-o', metavar='FIT.json', help='write the fit here (JSON)')
    parser.add_argument('--plot', metavar='FIT.png', help='draw data, fit and residuals here')
    parser.add_argument('--write-scenario', metavar='FIT.yaml',
                        help='write the scenario with the fitted values (fes-sim run FIT.yaml)')


def summary(fit: Any) -> str:
    """Return the fit as printed: values with standard errors, quality, identifiability."""
    lines = [f'{fit.muscle} ({fit.model}), {fit.signal}: {fit.n_samples} samples, '
             f'{fit.evaluations} model runs, {fit.wall_time_s:.1f} s']
    width = max(len(n) for n in fit.params)
    for name, value in fit.params.items():
        se = fit.stderr[name]
        shown = f'+- {se:.3g}' if se is not None and se == se and se != float('inf') \
            else '+- (undetermined)'
        lines.append(f'  {name:<{width}} = {value:.6g} {shown}  (start {fit.start[name]:.6g})')
    lines.append(f'  rmse {fit.rmse:.4g} {fit.unit}, r2 {fit.r2:.6f}; '
                 f'{"converged" if fit.converged else "NOT converged"}: {fit.message}')
    lines += [f'  {line}' for line in fit.identifiability]
    return '\n'.join(lines)


def _write_scenario(measurement: Any, fit: Any, target: Path) -> None:
    """Write the scenario with the fitted values under the muscle's params; load it back."""
    import copy

    import yaml

    from fes_sim.scenario import load
    data = copy.deepcopy(dict(measurement.scenario.data))
    from fes_sim.identify.parameters import ACTIVATION_PARAMS
    entry = dict(data['muscles'][fit.muscle] or {})
    family = {n: v for n, v in fit.params.items() if n not in ACTIVATION_PARAMS}
    activation = {n: v for n, v in fit.params.items() if n in ACTIVATION_PARAMS}
    if family:
        entry['params'] = {**dict(entry.get('params') or {}), **family}
    if activation:
        # The activation parameters belong to the voluntary block (docs/emg.md).
        entry['voluntary'] = {**dict(entry['voluntary']), **activation}
    data['muscles'][fit.muscle] = entry
    data['description'] = (f'{data.get("description", "")} Fitted by fes-sim identify to '
                           f'{measurement.source}: '
                           + ', '.join(f'{n} = {v:.6g}' for n, v in fit.params.items())).strip()
    target.write_text(yaml.safe_dump(data, sort_keys=False, width=99), encoding='utf-8')
    try:
        load(target)
    except ValueError as err:
        raise ValueError(f'--write-scenario {target}: the written scenario does not load '
                         f'({err}); a geometry file it names must lie beside it or in config/'
                         ) from None


def run(args: argparse.Namespace) -> int:
    """Run ``fes-sim identify``; raises ValueError on bad input (exit 2)."""
    from fes_sim.cli.common import PLOT_SUFFIXES
    from fes_sim.files import check_writable, write_atomically
    from fes_sim.identify import check_request, data, identify, parse_signal
    from fes_sim.identify.parameters import parse_bounds, parse_starts
    from fes_sim.scenario import load
    if args.recording and (args.scenario or args.data):
        raise ValueError(f'{args.recording}: a recording brings its own scenario and data; '
                         f'do not also give --scenario or --data')
    if not args.recording and not (args.scenario and args.data):
        raise ValueError('give a recording RUN.mcap, or both --scenario SCENARIO.yaml and '
                         '--data DATA.csv')
    signal = parse_signal(args.signal)
    names = [n.strip() for n in args.fit.split(',')]
    start = parse_starts(args.start)
    bounds = parse_bounds(args.bounds)
    for option, path in (('--output', args.output), ('--plot', args.plot),
                         ('--write-scenario', args.write_scenario)):
        if path:
            check_writable(path, option)
    if args.plot and Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f'--plot {args.plot}: a figure is one of {", ".join(PLOT_SUFFIXES)}')
    if args.recording:
        measurement = data.from_recording(args.recording, args.muscle, signal)
    else:
        # The request is checked against the scenario before the data are read.
        sc = load(args.scenario)
        check_request(sc, args.muscle, names, start, bounds)
        measurement = data.from_csv(sc, args.data, signal)
    fit = identify(measurement.scenario, args.muscle, measurement.t, measurement.y, names,
                   signal, start, bounds, args.starts, args.seed)
    print(summary(fit))
    if args.output:
        text = json.dumps(fit.to_json(), indent=1) + '\n'
        write_atomically(Path(args.output), lambda tmp: tmp.write_text(text, encoding='utf-8'))
        print(f'wrote {args.output}')
    if args.plot:
        from fes_sim.identify.plot import plot_fit
        write_atomically(Path(args.plot), lambda tmp: plot_fit(fit, tmp))
        print(f'wrote {args.plot}')
    if args.write_scenario:
        _write_scenario(measurement, fit, Path(args.write_scenario))
        print(f'wrote {args.write_scenario}')
    return SUCCESS if fit.converged else FAILED


__all__ = ['BAD_INPUT', 'DESCRIPTION', 'add_arguments', 'run', 'summary']
