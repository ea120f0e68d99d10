"""fes-sim: simulate, co-simulate over ROS 2, record and analyse FES-driven motion.

:data:`COMMANDS` is the one table of the subcommands: command NAME is the
module fes_sim.cli.NAME, with ``DESCRIPTION`` (its --help text),
``add_arguments(parser)`` and ``run(args) -> int``. :func:`main` lists every
command in the parser and imports and adds the arguments of the one it runs
only, so that ``fes-sim --help`` loads none of them and a command loads what
it needs alone.

Exit codes: the table in README.md ("Exit codes"), checked by
test/system/test_exit_codes.py.
"""

import argparse
import importlib
import os
import sys
from types import ModuleType
from typing import Iterable, Optional

from fes_sim.exit_codes import BAD_INPUT, run_command


# Every subcommand and its line in ``fes-sim --help``, in the order listed there.
COMMANDS = {
    'demo': 'the swing-up co-simulated, recorded, plotted and checked; the muscle figure',
    'simulate': 'run a scenario in process (no ROS), optionally plot it',
    'scan': 'run a scenario at a series of angles of one held joint: peak torque per angle',
    'sweep': 'run every case of a sweep file on Dask: one row per case in a Parquet table',
    'run': 'run a scenario as a ROS 2 co-simulation, optionally recorded',
    'params': 'write the ROS parameter file of a run, to start its nodes by hand',
    'info': 'describe a recording: topics, counts, duration, scenario',
    'plot': "draw the paper's figure 5 from a recording",
    'export': 'export a recording as tidy CSV or Parquet tables',
    'play': 'publish a recording again, with /clock',
    'urdf': 'write the Human 36 URDF of a subject',
    'calibrate': 'refit the muscle constants the paper does not publish',
    'identify': 'fit a muscle model to a recording or a CSV measurement, with uncertainty',
    'validate': 'compare the model with published targets',
}


def command_module(name: str) -> ModuleType:
    """Import the module of the command ``name``: fes_sim.cli.NAME."""
    if name not in COMMANDS:
        raise ValueError(f'no command {name!r}; commands: {", ".join(COMMANDS)}')
    return importlib.import_module(f'fes_sim.cli.{name}')


def build_parser(with_arguments: Optional[Iterable[str]] = None) -> argparse.ArgumentParser:
    """Return the ``fes-sim`` argument parser: every subcommand of :data:`COMMANDS`.

    with_arguments: the commands whose modules are imported to add their
    description and arguments (default: every command).
    """
    chosen = set(COMMANDS if with_arguments is None else with_arguments)
    parser = argparse.ArgumentParser(
        prog='fes-sim', description='Simulate, co-simulate over ROS 2, record and analyse '
        'human motion under Functional Electrical Stimulation.',
        epilog='fes-sim COMMAND --help describes each command. Exit codes: 0 success, '
        '1 the run failed, 2 bad input or usage, 130 Ctrl-C, 143 SIGTERM (README.md).')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name, summary in COMMANDS.items():
        if name not in chosen:
            sub.add_parser(name, help=summary)
            continue
        module = command_module(name)
        module.add_arguments(sub.add_parser(name, help=summary, description=module.DESCRIPTION))
    return parser


def _run(args: argparse.Namespace) -> int:
    """Run the parsed command; its errors are reported under its own name."""
    return run_command(f'fes-sim {args.command}', command_module(args.command).run, args)


def main(argv: 'list[str] | None' = None) -> int:
    """Run the fes-sim command line; return the exit code (also of a usage error or --help)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    from fes_sim.ros.dds import apply_localhost_defaults
    try:
        apply_localhost_defaults()      # before any ROS starts, here or in a child node
    except ValueError as err:
        print(f'fes-sim: error: {err}', file=sys.stderr)
        return BAD_INPUT
    # The command is the first argument (fes-sim has no options of its own but --help).
    parser = build_parser(argv[:1] if argv and argv[0] in COMMANDS else ())
    return run_command('fes-sim', _run, parser=parser, argv=argv)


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
