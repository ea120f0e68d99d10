"""``fes-sim identify`` as a user runs it: from a CSV and a recording, its files and exit codes.

A fit from a CSV, one from a recording and the help run as separate processes;
the refusals, which need no fit, run in this process.
"""

import copy
import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from fes_sim import cli, scenario
from fes_sim.files import config_dir
from fes_sim.identify import fit as fit_module
from fes_sim.sim import engine
from process_helpers import fes_sim, in_process  # noqa: I100

MUSCLE = 'right_quadriceps'
# The data's true values (the scenario starts from the defaults f_m = 500 N, u_p = 18.43 1/s).
TRUE = {'f_m': 560.0, 'u_p': 15.0}


def short_protocol(directory: Path, duration: float = 3.0) -> Path:
    """config/identification.yaml cut to its first ``duration`` s, written into directory."""
    data = scenario.read_yaml(config_dir() / 'identification.yaml')
    data['duration'] = duration
    data['stimulation'] = [b for b in data['stimulation']
                           if b.get('time', b.get('start', 0.0)) < duration - 0.5]
    path = directory / 'protocol.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def write_csv(path: Path, t: np.ndarray, y: np.ndarray, column: str = 'force') -> None:
    with path.open('w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(['time', column, 'other'])
        for a, b in zip(t, y):
            writer.writerow([f'{a:.6f}', repr(float(b)), '0'])


@pytest.fixture(scope='module')
def measured(tmp_path_factory):
    """Write a protocol scenario and the force its muscle gives with TRUE, as a CSV."""
    directory = tmp_path_factory.mktemp('identify')
    path = short_protocol(directory)
    sc = scenario.load(path)
    muscles = list(sc.muscle_params)
    from dataclasses import replace
    muscles[0] = replace(muscles[0], **TRUE)
    result = engine.run(replace(sc, muscle_params=tuple(muscles)))
    t = np.arange(0.0, 2.99, 2.5e-3) + 1e-4
    y = np.interp(t, result.t, result.signal(MUSCLE, 'force'))
    data = directory / 'data.csv'
    write_csv(data, t, y)
    return path, data


def test_a_csv_fit_writes_the_json_the_plot_and_a_scenario_that_runs(measured, tmp_path):
    path, data = measured
    out, figure, fitted = tmp_path / 'fit.json', tmp_path / 'fit.png', tmp_path / 'fit.yaml'
    run = fes_sim('identify', '--scenario', str(path), '--data', str(data), '--muscle', MUSCLE,
                  '--fit', 'f_m,u_p', '-o', str(out), '--plot', str(figure),
                  '--write-scenario', str(fitted))
    assert run.returncode == 0, run.stderr
    fit = json.loads(out.read_text())
    for key in ('muscle', 'model', 'params', 'stderr', 'correlation', 'rmse', 'r2',
                'n_samples', 'converged', 'message'):
        assert key in fit, key
    assert fit['muscle'] == MUSCLE and fit['model'] == 'demar' and fit['converged'] is True
    for name, value in TRUE.items():
        assert fit['params'][name] == pytest.approx(value, rel=1e-3), name
        assert fit['stderr'][name] >= 0.0
    assert np.array(fit['correlation']).shape == (2, 2)
    assert fit['n_samples'] == 1196
    # Two twitches and a 10 Hz train barely tell the maximal force from the contraction rate.
    assert 'f_m and u_p are not separated by these data (correlation -0.999)' in run.stdout
    assert figure.stat().st_size > 10_000
    again = scenario.load(fitted)
    assert again.muscle_params[0].f_m == pytest.approx(TRUE['f_m'], rel=1e-3)
    assert fes_sim('simulate', str(fitted), '--duration', '0.5').returncode == 0


@pytest.mark.parametrize('change, message', [
    (['--fit', 'f_mm'], "demar has no parameter 'f_mm' (did you mean 'f_m'?)"),
    (['--muscle', 'left_quadriceps'],
     "--muscle 'left_quadriceps': not a muscle of the scenario"),
    (['--signal', 'torque:right_knee'], "no column 'torque:right_knee' for --signal"),
    (['--bounds', 'f_m=900:100'], '--bounds: f_m needs LO < HI'),
    (['--fit', 'tau_fat'], 'tau_fat acts only with fatigue'),
])
def test_bad_input_exits_2_with_one_line_naming_it(measured, change, message, capsys):
    path, data = measured
    args = {'--scenario': str(path), '--data': str(data), '--muscle': MUSCLE, '--fit': 'f_m'}
    extra = []
    if change[0] in args:
        args[change[0]] = change[1]
    else:
        extra = change
    code, err = in_process(capsys, 'identify', *[x for kv in args.items() for x in kv], *extra)
    assert code == 2, err
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_a_csv_without_the_time_column_is_refused(measured, tmp_path, capsys):
    path, _ = measured
    bad = tmp_path / 'bad.csv'
    bad.write_text('t,force\n0,1\n0.1,2\n')
    code, err = in_process(capsys, 'identify', '--scenario', path, '--data', bad, '--muscle',
                           MUSCLE, '--fit', 'f_m')
    assert code == 2
    assert 'no column "time" (s); columns: t, force' in err


def test_a_fit_that_does_not_converge_exits_1_and_says_why(measured, tmp_path, monkeypatch,
                                                           capsys):
    path, data = measured
    monkeypatch.setattr(fit_module, 'MAX_EVALUATIONS_PER_PARAMETER', 1)
    out = tmp_path / 'fit.json'
    code = cli.main(['identify', '--scenario', str(path), '--data', str(data), '--muscle',
                     MUSCLE, '--fit', 'f_m,u_p', '-o', str(out)])
    assert code == 1
    fit = json.loads(out.read_text())
    assert fit['converged'] is False
    assert fit['message'].startswith('not converged')
    assert 'NOT converged' in capsys.readouterr().out


def test_a_recording_brings_its_scenario_and_its_signal(tmp_path, capfd):
    path = short_protocol(tmp_path, duration=1.5)
    data = scenario.read_yaml(path)
    data['muscles'][MUSCLE]['params'] = dict(TRUE)
    truth = tmp_path / 'truth.yaml'
    truth.write_text(yaml.safe_dump(data, sort_keys=False))
    recording = tmp_path / 'run.mcap'
    code, err = in_process(capfd, 'run', truth, '--single-process', '-o', recording, '-q')
    assert code == 0, err
    out = tmp_path / 'fit.json'
    run = fes_sim('identify', str(recording), '--muscle', MUSCLE, '--fit', 'f_m,u_p',
                  '--start', 'f_m=450,u_p=20', '-o', str(out))
    assert run.returncode == 0, run.stderr
    fit = json.loads(out.read_text())
    for name, value in TRUE.items():
        assert fit['params'][name] == pytest.approx(value, rel=1e-6), name
    assert fit['n_samples'] == 1501
    both = fes_sim('identify', str(recording), '--scenario', str(path), '--muscle', MUSCLE,
                   '--fit', 'f_m')
    assert both.returncode == 2
    assert 'brings its own scenario and data' in both.stderr


def test_identify_has_its_own_help():
    run = fes_sim('identify', '--help')
    assert run.returncode == 0
    assert run.stdout.startswith('usage: fes-sim identify')
    for option in ('--muscle', '--fit', '--signal', '--bounds', '--start', '--starts',
                   '--plot', '--write-scenario'):
        assert option in run.stdout, option


def test_activation_parameters_from_emg_and_a_force_csv(tmp_path, capfd):
    """The voluntary drive's delay and shape with f_m, from its EMG file and a force CSV."""
    data = scenario.read_yaml(config_dir() / 'voluntary.yaml')
    data['muscles'] = {MUSCLE: data['muscles'][MUSCLE]}
    data['duration'] = 3.0
    path = tmp_path / 'will.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    truth = copy.deepcopy(data)
    truth['muscles'][MUSCLE]['voluntary'].update({'emd_s': 0.05, 'shape_a': -1.0})
    truth['muscles'][MUSCLE]['params'] = {'f_m': 560.0}
    result = engine.run(scenario.from_mapping(truth, config_dir()))
    write_csv(tmp_path / 'force.csv', result.t, result.signal(MUSCLE, 'force'))
    code, err = in_process(capfd, 'identify', '--scenario', path, '--data',
                           tmp_path / 'force.csv', '--muscle', MUSCLE,
                           '--fit', 'f_m,emd_s,shape_a', '-o', tmp_path / 'fit.json',
                           '--write-scenario', tmp_path / 'fitted.yaml')
    assert code == 0, err
    fit = json.loads((tmp_path / 'fit.json').read_text())
    assert fit['params']['emd_s'] == pytest.approx(0.05, abs=1e-12)
    assert fit['params']['f_m'] == pytest.approx(560.0, rel=1e-6)
    assert fit['params']['shape_a'] == pytest.approx(-1.0, abs=1e-6)
    assert set(fit['stderr']) == {'f_m', 'emd_s', 'shape_a'}
    fitted = yaml.safe_load((tmp_path / 'fitted.yaml').read_text())['muscles'][MUSCLE]
    assert fitted['params']['f_m'] == pytest.approx(560.0, rel=1e-6)
    assert fitted['voluntary']['emd_s'] == pytest.approx(0.05, abs=1e-12)
    assert fitted['voluntary']['file'] == 'voluntary_emg.csv'
