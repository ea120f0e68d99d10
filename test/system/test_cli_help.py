"""``fes-sim --help`` lists every command with a one-line description."""

import subprocess
import sys

import pytest

from fes_sim import cli

COMMANDS = ('demo', 'simulate', 'scan', 'run', 'params', 'info', 'plot', 'export', 'play',
            'urdf', 'calibrate', 'validate', 'identify', 'sweep')


def test_help_lists_every_command_with_a_description(capsys):
    assert cli.main(['--help']) == 0
    out = capsys.readouterr().out
    listing = out.split('COMMAND', 2)[2]
    for command in COMMANDS:
        entry = listing.split(f'\n    {command}', 1)
        assert len(entry) == 2, command
        assert entry[1].split('\n')[0].strip() or entry[1].split('\n')[1].strip(), command
    assert '``' not in out


def test_an_invalid_command_names_every_command(capsys):
    assert cli.main(['bogus']) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'bogus'" in err
    assert all(f"'{command}'" in err for command in COMMANDS)


@pytest.mark.parametrize('command', COMMANDS)
def test_each_command_has_its_own_help_with_a_description(command, capsys):
    # argparse exits after --help; the recording tools' own parsers return the code.
    try:
        code = cli.main([command, '--help'])
    except SystemExit as stop:
        code = stop.code
    out, err = capsys.readouterr()
    assert code == 0, err
    usage, description = out.split('\n\n')[:2]
    assert usage.startswith(f'usage: fes-sim {command}')
    assert description.strip() and not description.startswith(('positional', 'options'))
    assert '``' not in out


def test_help_imports_no_command_module_and_no_numerics():
    code = ('import sys\n'
            'from fes_sim import cli\n'
            'from fes_sim.cli.main import COMMANDS\n'
            "assert cli.main(['--help']) == 0\n"
            "heavy = ('numpy', 'matplotlib', 'rclpy', 'pinocchio', 'dask')\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy\n"
            "             or m.startswith('fes_sim.cli.') and m.split('.')[2] in COMMANDS))\n")
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert run.stdout.splitlines()[-1] == '[]'
