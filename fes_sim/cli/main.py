"""fes-sim: simulate, co-simulate over ROS 2, record and analyse FES-driven motion.

One argparse tree holds every subcommand (``fes-sim --help`` lists them).
The recording tools (info, plot, export, play) keep parsers of their own in
fes_sim.cli.analysis and fes_sim.ros.player, which also parse their
arguments here; they are registered in the tree so that they are listed.

Exit codes: the table in README.md ("Exit codes"), checked by
test/system/test_exit_codes.py.
"""

import argparse
import math
import os
from pathlib import Path
import sys
from typing import Any

from fes_sim.cli import analysis
from fes_sim.exit_codes import run_command


def _progress(t: float, wall: float) -> None:
    print(f'  t = {t:7.2f} s simulated, {t / wall if wall > 0 else float("inf"):6.3g}x '
          'real time', file=sys.stderr)


def _simulate(args: argparse.Namespace) -> int:
    from fes_sim import scenario
    from fes_sim.cli.plots import figure5_from_result
    from fes_sim.sim import engine
    sc = scenario.load(args.scenario)
    if args.duration is not None and not args.duration > 0.0:
        raise ValueError(f'--duration must be > 0, got {args.duration}')
    if args.plot:
        _check_figure(args.plot, '--plot')
    result = engine.run(sc, args.duration, progress=_progress)
    print(f'{sc.name}: {result.t[-1]:g} s simulated in {result.wall_time_s:.3f} s '
          f'({result.realtime_factor:.3g}x real time)')
    if args.plot:
        analysis.write_atomically(Path(args.plot),
                                  lambda tmp: figure5_from_result(result, tmp))
        print(f'wrote {args.plot}')
    return 0


def _demo(args: argparse.Namespace) -> int:
    """Run the main job: the swing-up as a ROS 2 co-simulation, recorded, plotted, checked."""
    import numpy as np

    from fes_sim import scenario
    from fes_sim.muscle.demo import make_figure
    from fes_sim.files import check_writable, config_dir
    from fes_sim.recording import Recording
    from fes_sim.ros import launcher
    from fes_sim.sim import engine
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise ValueError(f'--output {out}: is not a directory')
    check_writable(out, '--output', directory=True)
    out.mkdir(parents=True, exist_ok=True)
    path = config_dir() / 'swing_up.yaml'
    recording = out / 'swing_up.mcap'
    print(f'swing_up: co-simulation, every node its own process, recording to {recording}')
    code = launcher.run(path, output=str(recording), overwrite=True, progress=True)
    if code != 0:
        print(f'fes-sim demo: the co-simulation failed (exit code {code})', file=sys.stderr)
        return code
    with Recording.open(recording) as rec:
        print(analysis.format_info(rec))
        figure = analysis.plot_recording(rec, out / 'swing_up.png')
        joints = rec.joint_states()
        muscles = rec.muscle_states()
    print(f'wrote {out / "swing_up.png"} ({len(figure)} panels)')
    # The in-process engine is the reference the co-simulation must reproduce.
    result = engine.run(scenario.load(path))
    columns = [muscles.index(m) for m in result.muscle_names]
    pairs = ((joints.position, result.position),
             (muscles.force[:, columns], result.muscle['force']))
    difference = max(float(np.max(np.abs(got - want)) / np.max(np.abs(want)))
                     for got, want in pairs)
    print(f'in-process engine: {result.realtime_factor:.3g}x real time; largest relative '
          f'difference from the co-simulation (joint angles, muscle forces): {difference:g}')
    analysis.write_atomically(out / 'muscle_demo.png', make_figure)
    print(f'wrote {out / "muscle_demo.png"} (twitch, unfused and fused tetanus)')
    return 0 if difference <= 1e-12 else 1


def _positive(option: str, value: float) -> float:
    """``value`` of ``option`` if finite and > 0, else ValueError naming the option."""
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{option}: must be positive and finite, got {value:g}')
    return value


def _urdf(args: argparse.Namespace) -> int:
    from fes_sim.body.anthropometry import Anthropometry
    from fes_sim.body.urdf import human36_urdf
    from fes_sim.files import check_writable
    height = _positive('--height', args.height)
    mass = _positive('--mass', args.mass)
    if args.output not in (None, '-'):
        check_writable(args.output, '--output')
    text = human36_urdf(Anthropometry.from_subject(height, mass))
    if args.output in (None, '-'):
        sys.stdout.write(text)
        return 0
    out = Path(args.output)
    tmp = out.with_name(out.name + '.part')
    tmp.write_text(text, encoding='utf-8')
    tmp.replace(out)
    print(f'wrote {out}', file=sys.stderr)
    return 0


def _check_figure(path: str, option: str) -> None:
    """Refuse a figure path (``option``) with an unknown suffix or that cannot be written."""
    from fes_sim.files import check_writable
    if Path(path).suffix.lower() not in analysis.PLOT_SUFFIXES:
        raise ValueError(f'{option} {path}: a figure is one of '
                         f'{", ".join(analysis.PLOT_SUFFIXES)}')
    check_writable(path, option)


def _scan(args: argparse.Namespace) -> int:
    from fes_sim.cli import scan
    from fes_sim.scenario import read_yaml
    if args.duration is not None and not args.duration > 0.0:
        raise ValueError(f'--duration must be > 0, got {args.duration}')
    if args.output:
        _check_figure(args.output, '--output')
    data = read_yaml(args.scenario)
    if not isinstance(data, dict):
        raise ValueError(f'scenario {args.scenario}: must be a mapping of keys')
    points = scan.scan(data, args.joint, scan.angles(args.start, args.stop, args.step),
                       Path(args.scenario).parent, args.duration)
    print(scan.format_points(args.joint, points))
    if args.output:
        title = f'{data.get("name", Path(args.scenario).stem)}: {args.joint}'
        analysis.write_atomically(Path(args.output),
                                  lambda tmp: scan.plot_points(args.joint, points, title, tmp))
        print(f'wrote {args.output}')
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from fes_sim.cli import sweep
    return sweep.main(args)


def _calibrate(args: argparse.Namespace) -> int:
    from fes_sim.muscle import calibration
    return calibration.main([])


def _validate(args: argparse.Namespace) -> int:
    from fes_sim.cli import validate as validation
    return validation.main(['--strict'] if args.strict else [])


def _identify(args: argparse.Namespace) -> int:
    from fes_sim.cli import identify
    return identify.run(args)


def _parse_sets(items: 'list[str]') -> dict:
    """--set NODE.PARAMETER=VALUE (VALUE in YAML) -> {node: {parameter: value}}."""
    import yaml
    out: dict = {}
    for item in items or []:
        key, sep, text = item.partition('=')
        node, dot, name = key.partition('.')
        if not sep or not dot or not node or not name:
            raise ValueError(f'--set {item!r}: expected NODE.PARAMETER=VALUE')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f'--set {item!r}: value is not YAML') from None
        out.setdefault(node, {})[name] = value
    return out


def _run_options(args: argparse.Namespace) -> dict:
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f'--duration: must be > 0 s, got {args.duration}')
    if args.realtime_factor is not None and not (math.isfinite(args.realtime_factor)
                                                 and args.realtime_factor >= 0):
        raise ValueError(f'--realtime-factor: must be >= 0, got {args.realtime_factor}')
    # The coordinator's own lower bound for its timeout parameter.
    if not (math.isfinite(args.timeout) and args.timeout >= 0.01):
        raise ValueError(f'--timeout: must be >= 0.01 s, got {args.timeout}')
    if args.startup_timeout is not None and not (math.isfinite(args.startup_timeout)
                                                 and args.startup_timeout >= 0.1):
        raise ValueError(f'--startup-timeout: must be >= 0.1 s, got {args.startup_timeout}')
    if args.muscle_nodes < 1:
        raise ValueError(f'--muscle-nodes: must be >= 1, got {args.muscle_nodes}')
    return {'output': getattr(args, 'output', None), 'duration_s': args.duration,
            'realtime_factor': args.realtime_factor, 'muscle_nodes': args.muscle_nodes,
            'controller': args.controller, 'timeout_s': args.timeout,
            'startup_timeout_s': args.startup_timeout, 'overrides': _parse_sets(args.set)}


def _run(args: argparse.Namespace) -> int:
    from fes_sim.ros import launcher
    if args.from_recording:
        return _run_from(args)
    if not args.scenario:
        raise ValueError('give a SCENARIO file, or --from RUN.mcap')
    options = _run_options(args)
    options['summary_file'] = args.summary or ''
    options['progress'] = not args.quiet
    options['compression'] = args.compression or 'zstd'
    options['bag_dir'] = args.bag_dir
    options['overwrite'] = args.overwrite
    return launcher.run(args.scenario, single_process=args.single_process, **options)


def _run_from(args: argparse.Namespace) -> int:
    """``fes-sim run --from RUN.mcap``: the recorded run again; only what changes no data."""
    from fes_sim.ros import launcher
    from fes_sim.sim.lockstep.step_time import STALL_TIMEOUT_S
    if args.scenario:
        raise ValueError(f'--from {args.from_recording}: re-runs the recorded scenario; do not '
                         f'also give {args.scenario}')
    changed = [flag for flag, given in (
        ('--duration', args.duration is not None), ('--muscle-nodes', args.muscle_nodes != 1),
        ('--controller', args.controller), ('--set', bool(args.set))) if given]
    if changed:
        raise ValueError(f'--from re-runs the recorded parameters exactly; {", ".join(changed)} '
                         f'would change them (run the scenario file instead)')
    _run_options(args)
    return launcher.rerun(
        args.from_recording, single_process=args.single_process, output=args.output,
        bag_dir=args.bag_dir, summary_file=args.summary or '', progress=not args.quiet,
        realtime_factor=args.realtime_factor,
        timeout_s=args.timeout if args.timeout != STALL_TIMEOUT_S else None,
        startup_timeout_s=args.startup_timeout,
        compression=args.compression,
        overwrite=args.overwrite)


def _params(args: argparse.Namespace) -> int:
    from fes_sim.files import check_writable
    from fes_sim.ros import launcher
    from fes_sim.ros.run_plan import write_parameter_file
    from fes_sim.scenario import load
    check_writable(args.output, '--output')
    path = Path(args.scenario).resolve()
    options = _run_options(args)
    # --output here is the parameter file; the recorder's file is --recording.
    options['output'] = str(Path(args.recording).resolve()) if args.recording else None
    specs = launcher.build_specs(load(path), **options, progress=False)
    out = write_parameter_file(args.output, str(path), specs)
    print(f'wrote {out}; start each node with --ros-args -r __node:=NAME --params-file {out}:')
    for spec in specs:
        print(f'  .venv/lib/fes_sim/{spec.executable} --ros-args -r __node:={spec.name} '
              f'--params-file {out}')
    return 0


def _add_run_arguments(parser: argparse.ArgumentParser, scenario_required: bool = True) -> None:
    from fes_sim.sim.lockstep.step_time import STALL_TIMEOUT_S, STARTUP_TIMEOUT_S
    parser.add_argument('scenario', nargs=None if scenario_required else '?',
                        help='scenario YAML file (e.g. config/swing_up.yaml)')
    parser.add_argument('--duration', type=float, default=None,
                        help="simulated duration (s; default: the scenario's)")
    parser.add_argument('--realtime-factor', type=float, default=None,
                        help='simulated time per wall time, 0: as fast as possible (default: 1 '
                        'for a free-running scenario, else 0; with --from, the recorded one)')
    parser.add_argument('--muscle-nodes', type=int, default=1,
                        help='split the muscles over this many muscle nodes (default 1)')
    parser.add_argument('--controller', action='store_true',
                        help='also start the example PID controller '
                        '(fes_sim.ros.nodes.controller)')
    parser.add_argument('--timeout', type=float, default=STALL_TIMEOUT_S,
                        help='a participant silent this long (s, wall) ends the run '
                             f'(default {STALL_TIMEOUT_S:g})')
    parser.add_argument('--startup-timeout', type=float, default=None, metavar='S',
                        help='fail if the run has not started this long (s, wall) after '
                        f'every node was up (default {STARTUP_TIMEOUT_S:g})')
    parser.add_argument('--set', action='append', metavar='NODE.PARAMETER=VALUE',
                        help='set a node parameter (VALUE in YAML), e.g. controller.target=0.4')


# Subcommand -> (one-line help in ``fes-sim --help``, description in its own --help).
COMMANDS = {
    'demo': ('the swing-up co-simulated, recorded, plotted and checked; the muscle figure',
             'Run the swing-up as a ROS 2 co-simulation (every node its own process), '
             'record it, draw its figure and the isometric muscle figure, and check it '
             'against the in-process engine.'),
    'simulate': ('run a scenario in process (no ROS), optionally plot it',
                 'Run a scenario file with the in-process engine (no ROS) and print its '
                 'real-time factor; --plot draws figure 5 of the paper.'),
    'scan': ('run a scenario at a series of angles of one held joint: peak torque per angle',
             'Run a scenario in process (no ROS) once per angle of one held joint (deg) and '
             'print the peak muscle torque on it per angle (N m, signed; at the knee, '
             'negative extends); --output plots the curve.'),
    'sweep': ('run every case of a sweep file on Dask: one row per case in a Parquet table',
              'Run every case of a sweep file (a scenario, a grid or list of cases over its '
              'keys, metrics) on the in-process engine, one Dask task per case, on an '
              'embedded LocalCluster (one worker per core, on 127.0.0.1) or a running Dask '
              'cluster (--scheduler), and write one row per case to a Parquet table '
              '(docs/sweep.md).'),
    'run': ('run a scenario as a ROS 2 co-simulation, optionally recorded',
            'Run a scenario as a ROS 2 co-simulation: every node its own process (or one '
            'process with --single-process), in lockstep in simulated time, recorded to '
            'MCAP with --output or --bag-dir.'),
    'params': ('write the ROS parameter file of a run, to start its nodes by hand',
               'Write the ROS 2 parameter file of a run and print the command that starts '
               'each node with it.'),
    'info': ('describe a recording: topics, counts, duration, scenario',
             analysis.INFO_DESCRIPTION),
    'plot': ("draw the paper's figure 5 from a recording", analysis.PLOT_DESCRIPTION),
    'export': ('export a recording as tidy CSV or Parquet tables',
               analysis.EXPORT_DESCRIPTION),
    'play': ('publish a recording again, with /clock',
             'Publish a recording again, with /clock (fes-sim play --help for its options).'),
    'urdf': ('write the Human 36 URDF of a subject',
             'Write the Human 36 URDF (for RViz, Foxglove or robot_description) of a '
             'subject of the given height and mass.'),
    'calibrate': ('refit the muscle constants the paper does not publish',
                  'Refit the calibrated muscle constants (docs/calibration.md).'),
    'identify': ('fit a muscle model to a recording or a CSV measurement, with uncertainty',
                 'Fit parameters of one muscle to a measured force, joint torque or angle '
                 '(docs/identification.md).'),
    'validate': ('compare the model with published targets',
                 'Compare the model with published validation targets '
                 '(docs/validation.md): each figure, its target and whether it is within.'),
}

# Commands whose own main(argv) parses their arguments (see the module docstring).
ANALYSIS_COMMANDS = ('info', 'plot', 'export', 'play')


def _add_command(sub: Any, name: str) -> argparse.ArgumentParser:
    summary, description = COMMANDS[name]
    return sub.add_parser(name, help=summary, description=description)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``fes-sim`` argument parser: every subcommand (:data:`COMMANDS`)."""
    parser = argparse.ArgumentParser(
        prog='fes-sim', description='Simulate, co-simulate over ROS 2, record and analyse '
        'human motion under Functional Electrical Stimulation.',
        epilog='fes-sim COMMAND --help describes each command. Exit codes: 0 success, '
        '1 the run failed, 2 bad input or usage, 130 Ctrl-C, 143 SIGTERM (README.md).')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    demo = _add_command(sub, 'demo')
    demo.add_argument('--output', '-o', default='out', help='output directory (default: out)')
    demo.set_defaults(func=_demo)
    simulate = _add_command(sub, 'simulate')
    simulate.add_argument('scenario', help='scenario YAML file, e.g. config/swing_up.yaml')
    simulate.add_argument('--plot', '-p', help="write the paper's figure 5 to this PNG/SVG")
    simulate.add_argument('--duration', type=float, help='simulated seconds (default: file)')
    simulate.set_defaults(func=_simulate)
    scan = _add_command(sub, 'scan')
    scan.add_argument('scenario', help='scenario YAML file, e.g. config/knee_extension.yaml')
    scan.add_argument('--joint', required=True, help='the held joint to scan, e.g. right_knee')
    scan.add_argument('--from', dest='start', type=float, required=True, metavar='DEG',
                      help='first angle (deg)')
    scan.add_argument('--to', dest='stop', type=float, required=True, metavar='DEG',
                      help='last angle (deg)')
    scan.add_argument('--step', type=float, default=10.0, metavar='DEG',
                      help='angle step (deg, default 10)')
    scan.add_argument('--duration', type=float, help='simulated seconds per run (default: file)')
    scan.add_argument('--output', '-o', metavar='FIG.png', help='plot the curve to this file')
    scan.set_defaults(func=_scan)
    from fes_sim.cli.sweep import arguments as sweep_arguments
    sweep_arguments(_add_command(sub, 'sweep'))
    sub.choices['sweep'].set_defaults(func=_sweep)
    run = _add_command(sub, 'run')
    _add_run_arguments(run, scenario_required=False)
    run.add_argument('--from', dest='from_recording', default=None, metavar='RUN.mcap',
                     help='run again the run recorded in this file: its scenario and every '
                     "node's parameters (then no SCENARIO)")
    run.add_argument('--output', '-o', default=None, metavar='RUN.mcap',
                     help='record every topic to this MCAP file (not an existing one '
                     'unless --overwrite)')
    run.add_argument('--overwrite', action='store_true',
                     help='replace an existing --output file')
    run.add_argument('--bag-dir', default=None, metavar='DIR',
                     help='record as a rosbag2 bag directory instead: DIR/DIR_0.mcap and '
                     'DIR/metadata.yaml (DIR new or empty)')
    run.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default=None,
                     help='chunk compression of the recording (default zstd; with --from, '
                     'the recorded one)')
    run.add_argument('--single-process', action='store_true',
                     help='all nodes in this process on one EventsExecutor')
    run.add_argument('--summary', default=None, metavar='SUMMARY.json',
                     help="write the coordinator's summary (steps, wall time) here")
    run.add_argument('--quiet', '-q', action='store_true', help='no progress line')
    run.set_defaults(func=_run)
    params = _add_command(sub, 'params')
    _add_run_arguments(params)
    params.add_argument('--output', '-o', required=True, metavar='PARAMS.yaml',
                        help='parameter file to write')
    params.add_argument('--recording', default=None, metavar='RUN.mcap',
                        help='include a recorder node writing this file')
    params.set_defaults(func=_params)
    analysis.info_arguments(_add_command(sub, 'info'))
    analysis.plot_arguments(_add_command(sub, 'plot'))
    analysis.export_arguments(_add_command(sub, 'export'))
    # play's options are fes_sim.ros.player's; here it is listed (its --help is its own).
    _add_command(sub, 'play').add_argument('arguments', nargs=argparse.REMAINDER,
                                           help="RUN.mcap and play's options")
    urdf = _add_command(sub, 'urdf')
    urdf.add_argument('--output', '-o', help='file to write (default: standard output)')
    urdf.add_argument('--height', type=float, default=1.741, help='subject height (m)')
    urdf.add_argument('--mass', type=float, default=73.0, help='subject mass (kg)')
    urdf.set_defaults(func=_urdf)
    calibrate = _add_command(sub, 'calibrate')
    calibrate.set_defaults(func=_calibrate)
    from fes_sim.cli import identify as identification
    identify = sub.add_parser('identify', help=COMMANDS['identify'][0],
                              description=identification.DESCRIPTION)
    identification.add_arguments(identify)
    identify.set_defaults(func=_identify)
    validate = _add_command(sub, 'validate')
    validate.add_argument('--strict', action='store_true',
                          help='exit 1 if a figure is outside its target band')
    validate.set_defaults(func=_validate)
    return parser


def _analysis_tools() -> dict:
    """Run a recording tool with a parser of its own (fes_sim.cli.analysis, fes_sim.ros.player)."""
    from fes_sim.ros import player as replay
    return {'info': analysis.main_info, 'plot': analysis.main_plot,
            'export': analysis.main_export, 'play': replay.main_play}


def main(argv: 'list[str] | None' = None) -> int:
    """Run the fes-sim command line; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    from fes_sim.ros.dds import apply_localhost_defaults
    try:
        apply_localhost_defaults()      # before any ROS starts, here or in a child node
    except ValueError as err:
        print(f'fes-sim: error: {err}', file=sys.stderr)
        return 2
    if argv and argv[0] in ANALYSIS_COMMANDS:
        return _analysis_tools()[argv[0]](argv[1:])
    args = build_parser().parse_args(argv)
    return run_command(f'fes-sim {args.command}', args.func, args)


def console_main() -> None:
    """Run :func:`main` as the ``fes-sim`` executable and ``python -m fes_sim.cli``, then exit.

    After ``fes-sim run`` has stopped every node and waited for it, the process
    ends without the interpreter's teardown of numba, Pinocchio and scipy
    (0.3-1 s on these machines, more when loaded), so that a run that fails or
    is interrupted returns promptly.
    """
    argv = sys.argv[1:]
    code = main(argv)
    if argv[:1] == ['run']:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
    sys.exit(code)


if __name__ == '__main__':
    console_main()
