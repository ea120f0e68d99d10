"""``fes-sim calibrate``: refit the muscle constants the paper does not publish.

The fits are :mod:`fes_sim.muscle.calibration`'s (docs/calibration.md); this
prints the figures each reaches.
"""

import argparse

DESCRIPTION = 'Refit the calibrated muscle constants (docs/calibration.md).'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add nothing: ``fes-sim calibrate`` takes no arguments."""


def run(args: argparse.Namespace) -> int:
    """Refit every calibrated constant and print the figures reached."""
    from fes_sim.muscle import calibration
    return calibration.main([])
