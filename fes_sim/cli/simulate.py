"""``fes-sim simulate SCENARIO.yaml [--plot FIG.png] [--duration S]``: the engine, no ROS."""

import argparse
from pathlib import Path
import sys

from fes_sim.cli.common import check_duration, check_figure

DESCRIPTION = ('Run a scenario file with the in-process engine (no ROS) and print its '
               'real-time factor; --plot draws figure 5 of the paper (a ride: cadence, '
               'power and crank torque per muscle).')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim simulate`` to ``parser``."""
    parser.add_argument('scenario', help='scenario YAML file, e.g. config/swing_up.yaml')
    parser.add_argument('--plot', '-p', help="write the paper's figure 5 (a ride: its figure) to "
                        'this PNG/SVG')
    parser.add_argument('--duration', type=float, help='simulated seconds (default: file)')


def _progress(t: float, wall: float) -> None:
    print(f'  t = {t:7.2f} s simulated, {t / wall if wall > 0 else float("inf"):6.3g}x '
          'real time', file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Run the scenario of ``args``; print its real-time factor, draw it with --plot."""
    from fes_sim import scenario
    from fes_sim.cli.figures import figure5_from_result, ride_figure
    from fes_sim.files import write_atomically
    from fes_sim.sim import engine
    sc = scenario.load(args.scenario)
    check_duration(args.duration)
    if args.plot:
        check_figure(args.plot, '--plot')
    result = engine.run(sc, args.duration, progress=_progress)
    print(f'{sc.name}: {result.t[-1]:g} s simulated in {result.wall_time_s:.3f} s '
          f'({result.realtime_factor:.3g}x real time)')
    if sc.cycling is not None:
        last = min(20.0, float(result.t[-1]) / 2.0)
        ride = result.summary(last)
        print(f'ride, last {last:g} s: {ride["mean_cadence_rpm"]:.1f} rpm, muscles '
              f'{ride["mean_power_w"]:.1f} W; {ride["distance_m"]:.0f} m; knee extensors '
              f'{100.0 * ride["knee_extensor_positive_work_share"]:.0f} % of the positive work')
    if args.plot:
        draw = ride_figure if sc.cycling is not None else figure5_from_result
        write_atomically(Path(args.plot), lambda tmp: draw(result, tmp))
        print(f'wrote {args.plot}')
    return 0
