"""``fes-sim --help`` lists every command with a one-line description."""

import pytest

from fes_sim import cli

COMMANDS = ('demo', 'simulate', 'scan', 'run', 'params', 'info', 'plot', 'export', 'play',
            'urdf', 'calibrate', 'validate', 'identify', 'sweep')


def test_help_lists_every_command_with_a_description(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(['--help'])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    listing = out.split('COMMAND', 2)[2]
    for command in COMMANDS:
        entry = listing.split(f'\n    {command}', 1)
        assert len(entry) == 2, command
        assert entry[1].split('\n')[0].strip() or entry[1].split('\n')[1].strip(), command
    assert '``' not in out


def test_an_invalid_command_names_every_command(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(['bogus'])
    assert stop.value.code == 2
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
