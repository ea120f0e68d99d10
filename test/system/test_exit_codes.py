"""Every row of README.md's exit-code table, run: its example gives its code.

The table is read from README.md ("## Exit codes"); each row's example maps
to a case below that runs it. A row without a case, or a case without a
row, fails, so that the table and the commands cannot drift apart.
"""

import re
import signal
import subprocess
import sys

import pytest

from fes_sim import cli
from process_helpers import CONFIG, in_process, RealTimeRun, REPO, start, SWING_UP  # noqa: I100
sys.path.insert(0, str(REPO / 'test' / 'unit'))
import recording_samples as samples  # noqa: E402  (the unit tests' synthetic recordings)


def exit_code_table() -> list[tuple[int, str, str]]:
    """(code, meaning, example) of each row of README.md's exit-code table."""
    text = (REPO / 'README.md').read_text()
    section = text.split('\n## Exit codes\n', 1)[1].split('\n## ', 1)[0]
    rows = []
    for line in section.splitlines():
        match = re.fullmatch(r'\| (\d+) \| (.+) \| (.+) \|', line.strip())
        if match:
            rows.append((int(match.group(1)), match.group(2), match.group(3)))
    return rows


# ------------------------------------------------------------- the cases, by example

def info_of_a_recording(tmp_path, capsys):
    path = tmp_path / 'run.mcap'
    samples.write_sample(path, n_steps=300)
    return [in_process(capsys, 'info', path)[0]]


def validate_strict(tmp_path, capsys, request):
    # The shipped model's figures, computed once per session (test/conftest.py): what
    # this row checks is the exit code --strict gives them.
    from fes_sim.cli import validation
    checks = request.getfixturevalue('validation_checks')
    monkeypatch = request.getfixturevalue('monkeypatch')
    monkeypatch.setattr(validation, 'checks', lambda: checks)
    return [in_process(capsys, 'validate', '--strict')[0]]


def unknown_command(tmp_path, capsys):
    return [cli.main(['simulte', str(SWING_UP)])]


def misspelt_scenario(tmp_path, capsys):
    return [in_process(capsys, 'run', CONFIG / 'swing_up.yml')[0]]


def misspelt_set(tmp_path, capsys):
    return [in_process(capsys, 'run', CONFIG / 'external_control.yaml', '--controller',
                       '--set', 'controller.targt=0.4')[0]]


def unwritable_outputs(tmp_path, capsys):
    path = tmp_path / 'run.mcap'
    samples.write_sample(path, n_steps=300)
    cases = [['run', SWING_UP, '--output', '/proc/x.mcap'],
             ['run', SWING_UP, '--bag-dir', '/proc/bag'],
             ['run', SWING_UP, '--output', tmp_path / 'run.txt'],
             ['plot', path, '-o', '/proc/x.png'],
             ['export', path, '-o', '/proc/x.csv'],
             ['demo', '--output', '/proc/out'],
             ['urdf', '-o', '/proc/x.urdf'],
             ['params', SWING_UP, '-o', '/proc/params.yaml']]
    codes = []
    for argv in cases:
        code = cli.main([str(a) for a in argv])
        err = capsys.readouterr().err
        # One line, naming the path as given, before anything ran or was written.
        assert len(err.strip().splitlines()) == 1 and str(argv[-1]) in err, err
        codes.append(code)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.mcap']
    return codes


def existing_recording(tmp_path, capsys):
    old = tmp_path / 'OLD.mcap'
    old.write_bytes(b'precious')
    code, _ = in_process(capsys, 'run', SWING_UP, '--output', old)
    assert old.read_bytes() == b'precious'
    return [code]


def info_of_a_text_file(tmp_path, capsys):
    return [in_process(capsys, 'info', REPO / 'README.md')[0]]


def info_of_a_cut_recording(tmp_path, capsys):
    full = tmp_path / 'run.mcap'
    samples.write_sample(full, n_steps=300)
    cut = tmp_path / 'CUT.mcap'
    cut.write_bytes(full.read_bytes()[:full.stat().st_size // 2])
    code = cli.main(['info', str(cut)])
    out, err = capsys.readouterr()
    assert 'NOT finalised' in out and 'warning' in err
    return [code]


def _real_time_run(tmp_path, act) -> list:
    """[exit code] of ``fes-sim run`` of the swing-up at real time, after ``act(run)``.

    The checks of test_faults.py come with it (process_helpers.RealTimeRun):
    no process left, the recording finalised.
    """
    run = RealTimeRun(tmp_path)
    try:
        return [act(run)]
    finally:
        run.cleanup()


def run_with_a_node_killed(tmp_path, capsys):
    return _real_time_run(tmp_path, lambda run: run.kill_node('body'))


def run_interrupted(tmp_path, capsys, sig=signal.SIGINT):
    return _real_time_run(tmp_path, lambda run: run.interrupt(sig))


def run_terminated(tmp_path, capsys):
    return run_interrupted(tmp_path, capsys, signal.SIGTERM)


def play_interrupted(tmp_path, capsys):
    path = tmp_path / 'run.mcap'
    samples.write_sample(path, n_steps=400)
    proc = start('play', path, '--rate', '0.02', stdout=subprocess.DEVNULL)
    proc.stderr.readline()        # the plan line: from here SIGINT stops the replay
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=30)
    proc.stderr.close()
    return [code]


CASES = {
    '`fes-sim info RUN.mcap`': info_of_a_recording,
    '`fes-sim run config/swing_up.yaml` while a node is killed': run_with_a_node_killed,
    '`fes-sim validate --strict`': validate_strict,
    '`fes-sim simulte config/swing_up.yaml`': unknown_command,
    '`fes-sim run config/swing_up.yml`': misspelt_scenario,
    '`fes-sim run config/external_control.yaml --controller --set controller.targt=0.4`':
        misspelt_set,
    '`fes-sim run config/swing_up.yaml --output /proc/x.mcap`': unwritable_outputs,
    '`fes-sim run config/swing_up.yaml --output OLD.mcap`': existing_recording,
    '`fes-sim info README.md`': info_of_a_text_file,
    '`fes-sim info CUT.mcap`': info_of_a_cut_recording,
    '`fes-sim run config/swing_up.yaml`, then Ctrl-C': run_interrupted,
    '`fes-sim play RUN.mcap`, then Ctrl-C': play_interrupted,
    '`fes-sim run config/swing_up.yaml`, then SIGTERM': run_terminated,
}
# Cases known to fail (xfail), each with the reason.
PENDING: dict = {}
# Cases that run a co-simulation at real time.
REAL_TIME = {run_with_a_node_killed, run_interrupted, run_terminated}


def _row_params():
    for code, _, example in exit_code_table():
        marks = [pytest.mark.xfail(strict=False, reason=PENDING[example])] \
            if example in PENDING else []
        if CASES.get(example) in REAL_TIME:
            marks += [pytest.mark.slow, pytest.mark.realtime]
        name = CASES[example].__name__ if example in CASES else 'no-case'
        yield pytest.param(code, example, marks=marks, id=f'{code}-{name}')


def test_the_table_has_a_row_for_each_case_and_a_case_for_each_row():
    table = exit_code_table()
    assert len(table) >= 10
    assert sorted(example for _, _, example in table) == sorted(CASES)
    assert {0, 1, 2, 130, 143} <= {code for code, _, _ in table}


@pytest.mark.parametrize('code, example', list(_row_params()))
def test_each_row_of_the_exit_code_table(tmp_path, capsys, request, code, example):
    assert example in CASES, f'README.md exit-code row without a case: {example}'
    case = CASES[example]
    codes = case(tmp_path, capsys, request) if case is validate_strict else \
        case(tmp_path, capsys)
    assert codes and codes == [code] * len(codes), codes
