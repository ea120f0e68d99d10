"""``fes-sim validate [--strict]``: the model against published targets (docs/validation.md).

The figures and their bands are :mod:`fes_sim.cli.validation`'s. Exit code
0; with ``--strict``, 1 if a figure is outside its band.
"""

import argparse

DESCRIPTION = ('Compare the model with published validation targets (docs/validation.md): '
               'each figure, its target and whether it is within.')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``fes-sim validate`` to ``parser``."""
    parser.add_argument('--strict', action='store_true',
                        help='exit 1 if a figure is outside its target band')


def run(args: argparse.Namespace) -> int:
    """Print every validation figure, its target band and whether it is within."""
    from fes_sim.cli import validation
    print(f'pendulum: seated, released {validation.PENDULUM_RELEASE_FROM_REST_RAD} rad from '
          'rest; isometric: full recruitment, knee straight')
    found = validation.checks()
    print(validation.format_table(found))
    outside = [c.name for c in found if not c.within]
    print(f'{len(found) - len(outside)} of {len(found)} figures within their target band'
          + (f', {len(outside)} outside' if outside else ''))
    return 1 if args.strict and outside else 0
