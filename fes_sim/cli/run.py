"""``fes-sim run SCENARIO.yaml``: the ROS 2 co-simulation, every node its own process, recorded.

``fes-sim run --from RUN.mcap`` runs a recorded run again: its scenario and
every node's parameters. The options the co-simulation shares with ``fes-sim
params`` (:func:`add_run_arguments`, :func:`launch_options`) are here; the
launch itself is :mod:`fes_sim.ros.launcher`'s.
"""

import argparse
import math

from fes_sim.recording.live_server import add_live_arguments, live_target

DESCRIPTION = ('Run a scenario as a ROS 2 co-simulation: every node its own process (or one '
               'process with --single-process), in lockstep in simulated time, recorded to '
               'MCAP with --output or --bag-dir.')


def add_run_arguments(parser: argparse.ArgumentParser, scenario_required: bool = True) -> None:
    """Add the options of a co-simulated run (``fes-sim run`` and ``fes-sim params``)."""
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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim run`` to ``parser``."""
    add_run_arguments(parser, scenario_required=False)
    parser.add_argument('--from', dest='from_recording', default=None, metavar='RUN.mcap',
                        help='run again the run recorded in this file: its scenario and every '
                        "node's parameters (then no SCENARIO)")
    parser.add_argument('--output', '-o', default=None, metavar='RUN.mcap',
                        help='record every topic to this MCAP file (not an existing one '
                        'unless --overwrite)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing --output file')
    parser.add_argument('--bag-dir', default=None, metavar='DIR',
                        help='record as a rosbag2 bag directory instead: DIR/DIR_0.mcap and '
                        'DIR/metadata.yaml (DIR new or empty)')
    parser.add_argument('--compression', choices=('zstd', 'lz4', 'none'), default=None,
                        help='chunk compression of the recording (default zstd; with --from, '
                        'the recorded one)')
    parser.add_argument('--single-process', action='store_true',
                        help='all nodes in this process on one EventsExecutor')
    parser.add_argument('--summary', default=None, metavar='SUMMARY.json',
                        help="write the coordinator's summary (steps, wall time) here")
    parser.add_argument('--quiet', '-q', action='store_true', help='no progress line')
    add_live_arguments(parser, 'every topic of the run')


def parse_sets(items: 'list[str] | None') -> dict:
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


def launch_options(args: argparse.Namespace) -> dict:
    """Check the options of :func:`add_run_arguments`; return the launcher's keywords."""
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
            'startup_timeout_s': args.startup_timeout, 'overrides': parse_sets(args.set)}


def run(args: argparse.Namespace) -> int:
    """Run the scenario of ``args`` (or ``--from`` a recording) as a co-simulation."""
    from fes_sim.ros import launcher
    if args.from_recording:
        return _run_from(args)
    if not args.scenario:
        raise ValueError('give a SCENARIO file, or --from RUN.mcap')
    options = launch_options(args)
    options['summary_file'] = args.summary or ''
    options['progress'] = not args.quiet
    options['compression'] = args.compression or 'zstd'
    options['bag_dir'] = args.bag_dir
    options['overwrite'] = args.overwrite
    options['live'] = live_target(args)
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
    launch_options(args)
    live = live_target(args)
    return launcher.rerun(
        args.from_recording, single_process=args.single_process, output=args.output,
        bag_dir=args.bag_dir, summary_file=args.summary or '', progress=not args.quiet,
        realtime_factor=args.realtime_factor,
        timeout_s=args.timeout if args.timeout != STALL_TIMEOUT_S else None,
        startup_timeout_s=args.startup_timeout,
        compression=args.compression,
        overwrite=args.overwrite, live=live)
