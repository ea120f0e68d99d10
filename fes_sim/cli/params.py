"""``fes-sim params SCENARIO.yaml -o PARAMS.yaml``: the parameter file to start nodes by hand."""

import argparse
from pathlib import Path

from fes_sim.cli.run import add_run_arguments, launch_options

DESCRIPTION = ('Write the ROS 2 parameter file of a run and print the command that starts '
               'each node with it.')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim params`` to ``parser``."""
    add_run_arguments(parser)
    parser.add_argument('--output', '-o', required=True, metavar='PARAMS.yaml',
                        help='parameter file to write')
    parser.add_argument('--recording', default=None, metavar='RUN.mcap',
                        help='include a recorder node writing this file')


def run(args: argparse.Namespace) -> int:
    """Write the parameter file of ``args``; print how to start each node with it."""
    from fes_sim.files import check_writable
    from fes_sim.ros import launcher
    from fes_sim.ros.run_plan import write_parameter_file
    from fes_sim.scenario import load
    check_writable(args.output, '--output')
    path = Path(args.scenario).resolve()
    options = launch_options(args)
    # --output here is the parameter file; the recorder's file is --recording.
    options['output'] = str(Path(args.recording).resolve()) if args.recording else None
    specs = launcher.build_specs(load(path), **options, progress=False)
    out = write_parameter_file(args.output, str(path), specs)
    print(f'wrote {out}; start each node with --ros-args -r __node:=NAME --params-file {out}:')
    for spec in specs:
        print(f'  .venv/lib/fes_sim/{spec.executable} --ros-args -r __node:={spec.name} '
              f'--params-file {out}')
    return 0
