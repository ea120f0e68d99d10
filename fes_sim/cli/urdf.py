"""``fes-sim urdf [-o FILE] [--height M] [--mass KG]``: the Human 36 URDF of a subject."""

import argparse
from pathlib import Path
import sys

from fes_sim.cli.common import check_positive

DESCRIPTION = ('Write the Human 36 URDF (for RViz, Foxglove or robot_description) of a '
               'subject of the given height and mass.')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``fes-sim urdf`` to ``parser``."""
    parser.add_argument('--output', '-o', help='file to write (default: standard output)')
    parser.add_argument('--height', type=float, default=1.741, help='subject height (m)')
    parser.add_argument('--mass', type=float, default=73.0, help='subject mass (kg)')


def run(args: argparse.Namespace) -> int:
    """Write the URDF to ``args.output`` (through a temporary file) or standard output."""
    from fes_sim.body.anthropometry import Anthropometry
    from fes_sim.body.urdf import human36_urdf
    from fes_sim.files import check_writable, write_atomically
    height = check_positive('--height', args.height)
    mass = check_positive('--mass', args.mass)
    to_stdout = args.output in (None, '-')
    if not to_stdout:
        check_writable(args.output, '--output')
    text = human36_urdf(Anthropometry.from_subject(height, mass))
    if to_stdout:
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    write_atomically(out, lambda tmp: tmp.write_text(text, encoding='utf-8'))
    print(f'wrote {out}', file=sys.stderr)
    return 0
