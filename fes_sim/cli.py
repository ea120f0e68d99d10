"""The ``fes-sim`` command: one entry point for the project's tools.

    fes-sim demo [--output DIR]     swing-up figure (seed fig. 5) and isometric muscle figure
    fes-sim simulate SCENARIO.yaml [--plot FIG.png] [--duration S]
                                    run a scenario in process (no ROS) and plot it
    fes-sim urdf [-o FILE] [--height M] [--mass KG]
                                    write the Human 36 URDF (RViz, Foxglove, robot_description)
    fes-sim calibrate               refit the model constants the seed does not publish
    fes-sim validate                the model against published targets (docs/validation.md)
    fes-sim info RUN.mcap           topics, types, counts, duration, scenario of a recording
    fes-sim plot RUN.mcap [-o FIG.png|FIG.svg]   the seed's figure 5 from a recording
    fes-sim export RUN.mcap -o OUT.csv|OUT.parquet   one tidy table per topic

Exit codes: 0 success, 1 failure of the run, 2 bad usage or bad input.
"""

import argparse
from pathlib import Path
import sys


def _progress(t: float, wall: float) -> None:
    print(f'  t = {t:7.2f} s simulated, {t / wall if wall > 0 else float("inf"):6.0f}x '
          'real time', file=sys.stderr)


def _simulate(args: argparse.Namespace) -> int:
    from fes_sim import engine, scenario
    from fes_sim.plots import figure5_from_result
    sc = scenario.load(args.scenario)
    if args.duration is not None and not args.duration > 0.0:
        raise ValueError(f'--duration must be > 0, got {args.duration}')
    result = engine.run(sc, args.duration, progress=_progress)
    print(f'{sc.name}: {result.t[-1]:g} s simulated in {result.wall_time_s:.3f} s '
          f'({result.realtime_factor:.0f}x real time)')
    if args.plot:
        figure5_from_result(result, args.plot)
        print(f'wrote {args.plot}')
    return 0


def _demo(args: argparse.Namespace) -> int:
    from fes_sim import engine, scenario
    from fes_sim.muscle_demo import make_figure
    from fes_sim.paths import config_dir
    from fes_sim.plots import figure5_from_result
    out = Path(args.output)
    sc = scenario.load(config_dir() / 'swing_up.yaml')
    result = engine.run(sc, progress=_progress)
    print(f'swing_up: {result.t[-1]:g} s simulated in process in {result.wall_time_s:.3f} s '
          f'({result.realtime_factor:.0f}x real time)')
    figure = figure5_from_result(result, out / 'swing_up.png')
    print(f'wrote {out / "swing_up.png"} ({len(figure)} panels)')
    print(f'wrote {make_figure(out / "muscle_demo.png")}')
    return 0


def _urdf(args: argparse.Namespace) -> int:
    from fes_sim.body.anthropometry import Anthropometry
    from fes_sim.body.urdf import human36_urdf
    text = human36_urdf(Anthropometry.from_subject(args.height, args.mass))
    if args.output in (None, '-'):
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    tmp = out.with_name(out.name + '.part')
    tmp.write_text(text, encoding='utf-8')
    tmp.replace(out)
    print(f'wrote {out}', file=sys.stderr)
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from fes_sim.muscle import calibration
    return calibration.main([])


def _validate(args: argparse.Namespace) -> int:
    from fes_sim import validation
    return validation.main([])


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='fes-sim', description=__doc__.splitlines()[0],
        epilog='recordings: fes-sim info|plot|export RUN.mcap ... (each has its own --help)')
    sub = parser.add_subparsers(dest='command', required=True)
    demo = sub.add_parser('demo', help='swing-up and isometric muscle figures')
    demo.add_argument('--output', '-o', default='out', help='output directory (default: out)')
    demo.set_defaults(func=_demo)
    simulate = sub.add_parser('simulate', help='run a scenario in process (no ROS)')
    simulate.add_argument('scenario', help='scenario YAML file, e.g. config/swing_up.yaml')
    simulate.add_argument('--plot', '-p', help='write the seed figure 5 to this PNG/SVG')
    simulate.add_argument('--duration', type=float, help='simulated seconds (default: file)')
    simulate.set_defaults(func=_simulate)
    urdf = sub.add_parser('urdf', help='write the Human 36 URDF')
    urdf.add_argument('--output', '-o', help='file to write (default: standard output)')
    urdf.add_argument('--height', type=float, default=1.741, help='subject height (m)')
    urdf.add_argument('--mass', type=float, default=73.0, help='subject mass (kg)')
    urdf.set_defaults(func=_urdf)
    calibrate = sub.add_parser('calibrate', help='refit calibrated muscle constants')
    calibrate.set_defaults(func=_calibrate)
    validate = sub.add_parser('validate', help='the model against published targets')
    validate.set_defaults(func=_validate)
    return parser


def _analysis_tools() -> dict:
    """Recording tools with parsers of their own (fes_sim.recording.analysis)."""
    from fes_sim.recording import analysis
    return {'info': analysis.main_info, 'plot': analysis.main_plot,
            'export': analysis.main_export}


ANALYSIS_COMMANDS = ('info', 'plot', 'export')


def main(argv: 'list[str] | None' = None) -> int:
    """Run the fes-sim command line; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ANALYSIS_COMMANDS:
        return _analysis_tools()[argv[0]](argv[1:])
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
