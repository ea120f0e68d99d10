"""The ``fes-sim`` command: one entry point for the project's tools.

    fes-sim demo [--output DIR]     isometric muscle demo figure
    fes-sim calibrate               refit the model constants the seed does not publish

Exit codes: 0 success, 1 failure of the run, 2 bad usage or bad input.
"""

import argparse
from pathlib import Path
import sys


def _demo(args: argparse.Namespace) -> int:
    from fes_sim.muscle_demo import make_figure
    out = Path(args.output)
    png = make_figure(out / 'muscle_demo.png')
    print(f'wrote {png}')
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from fes_sim.muscle import calibration
    return calibration.main([])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='fes-sim', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    demo = sub.add_parser('demo', help='isometric muscle demo figure')
    demo.add_argument('--output', '-o', default='out', help='output directory (default: out)')
    demo.set_defaults(func=_demo)
    calibrate = sub.add_parser('calibrate', help='refit calibrated muscle constants')
    calibrate.set_defaults(func=_calibrate)
    return parser


def main(argv: 'list[str] | None' = None) -> int:
    """Run the fes-sim command line; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:
        print(f'fes-sim {args.command}: error: {err}', file=sys.stderr)
        return 2
    except OSError as err:
        print(f'fes-sim {args.command}: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'fes-sim {args.command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
