"""``fes-sim scan``: a scenario run at a series of angles of one held joint.

Each run holds ``joint`` at one angle (``body.joint_angles_rad``, rad; the
command takes degrees) and reports the peak muscle torque on it: the value of
largest magnitude over the run, signed (N m, the joint's positive direction:
:mod:`fes_sim.body.urdf`; at the knee a negative torque extends). Over the
knee of ``config/knee_extension.yaml`` this is the torque-angle curve of an
isometric dynamometer.
"""

import argparse
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

from fes_sim.cli.common import check_duration, check_figure

DESCRIPTION = ('Run a scenario in process (no ROS) once per angle of one held joint (deg) and '
               'print the peak muscle torque on it per angle (N m, signed; at the knee, '
               'negative extends); --output plots the curve.')


@dataclass(frozen=True)
class ScanPoint:
    """One run of a scan: the held angle (deg) and the peak muscle torque on the joint (N m)."""

    angle_deg: float
    peak_torque_n_m: float


def angles(start_deg: float, stop_deg: float, step_deg: float) -> list[float]:
    """start, start + step, ... up to stop (inclusive within 1e-9 deg); ValueError if empty."""
    for option, value in (('--from', start_deg), ('--to', stop_deg), ('--step', step_deg)):
        if not math.isfinite(value):
            raise ValueError(f'{option}: must be finite, got {value:g}')
    if step_deg <= 0.0:
        raise ValueError(f'--step: must be > 0 deg, got {step_deg:g}')
    if stop_deg < start_deg:
        raise ValueError(f'--to {stop_deg:g} must be >= --from {start_deg:g}')
    n = int(math.floor((stop_deg - start_deg) / step_deg + 1e-9))
    if n > 1000:
        raise ValueError(f'--step {step_deg:g}: {n + 1} runs; at most 1001')
    return [start_deg + k * step_deg for k in range(n + 1)]


def scan(data: Mapping[str, Any], joint: str, angles_deg: Sequence[float],
         base_dir: 'str | Path | None' = None,
         duration_s: Optional[float] = None) -> list[ScanPoint]:
    """Run the scenario mapping ``data`` once per angle of the held ``joint``.

    ValueError if the joint is unknown or free in the scenario.
    """
    import numpy as np

    from fes_sim import scenario
    from fes_sim.body.urdf import JOINT_NAMES
    from fes_sim.sim import engine
    if joint not in JOINT_NAMES:
        close = [n for n in JOINT_NAMES if joint in n or n in joint]
        raise ValueError(f'--joint {joint!r} unknown; joints: {", ".join(close or JOINT_NAMES)}')
    body = dict(data.get('body') or {})
    if joint in (body.get('free_joints') or ()):
        raise ValueError(f'--joint {joint}: it is free in the scenario; a scan holds it')
    points = []
    for angle in angles_deg:
        held = {**(body.get('joint_angles_rad') or {}), joint: math.radians(angle)}
        sc = scenario.from_mapping({**data, 'body': {**body, 'joint_angles_rad': held}},
                                   base_dir)
        if joint in sc.body.free_joints:
            raise ValueError(f'--joint {joint}: it is free in the scenario; a scan holds it')
        tau = engine.run(sc, duration_s).torque(joint)
        points.append(ScanPoint(float(angle), float(tau[int(np.argmax(np.abs(tau)))])))
    return points


def format_points(joint: str, points: Sequence[ScanPoint]) -> str:
    """Return the scan as a table: angle (deg), peak torque (N m)."""
    lines = [f'{joint} (deg)  peak muscle torque (N m)']
    lines += [f'{p.angle_deg:10.1f}  {p.peak_torque_n_m:12.2f}' for p in points]
    return '\n'.join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim scan`` to ``parser``."""
    parser.add_argument('scenario', help='scenario YAML file, e.g. config/knee_extension.yaml')
    parser.add_argument('--joint', required=True, help='the held joint to scan, e.g. right_knee')
    parser.add_argument('--from', dest='start', type=float, required=True, metavar='DEG',
                        help='first angle (deg)')
    parser.add_argument('--to', dest='stop', type=float, required=True, metavar='DEG',
                        help='last angle (deg)')
    parser.add_argument('--step', type=float, default=10.0, metavar='DEG',
                        help='angle step (deg, default 10)')
    parser.add_argument('--duration', type=float,
                        help='simulated seconds per run (default: file)')
    parser.add_argument('--output', '-o', metavar='FIG.png', help='plot the curve to this file')


def run(args: argparse.Namespace) -> int:
    """Run the scan of ``args``; print the table, plot it with --output."""
    from fes_sim.cli.figures import torque_angle_figure
    from fes_sim.files import write_atomically
    from fes_sim.scenario import read_yaml
    check_duration(args.duration)
    if args.output:
        check_figure(args.output, '--output')
    data = read_yaml(args.scenario)
    if not isinstance(data, dict):
        raise ValueError(f'scenario {args.scenario}: must be a mapping of keys')
    points = scan(data, args.joint, angles(args.start, args.stop, args.step),
                  Path(args.scenario).parent, args.duration)
    print(format_points(args.joint, points))
    if args.output:
        title = f'{data.get("name", Path(args.scenario).stem)}: {args.joint}'
        write_atomically(Path(args.output), lambda tmp: torque_angle_figure(
            args.joint, [p.angle_deg for p in points], [p.peak_torque_n_m for p in points],
            title, tmp))
        print(f'wrote {args.output}')
    return 0
