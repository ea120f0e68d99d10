"""``fes-sim sweep`` as a user runs it: an embedded LocalCluster and a Dask cluster by address.

Every server these tests start (LocalCluster, ``dask scheduler``, ``dask
worker``) listens on 127.0.0.1 only, which the first test checks on the
sockets of the processes themselves. The cluster by address is started the
way README.md shows, its workers without nannies so that one can be killed
(SIGKILL) while it runs cases.
"""

from dataclasses import dataclass
import json
import math
from pathlib import Path
import signal
import subprocess
import sys
import time

import pandas as pd
import psutil
import pytest
import yaml

from fes_sim import cli, scenario, sweep
from fes_sim.sim import engine
from process_helpers import finish

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / 'config' / 'sweep_knee_extension.yaml'
KNEE = REPO / 'config' / 'knee_extension.yaml'
FES_SIM = [sys.executable, '-m', 'fes_sim.cli']
DASK = [sys.executable, '-m', 'dask']
LOCALHOST = '127.0.0.1'


def listening(root: psutil.Process) -> set:
    """(ip, port) of every listening socket of ``root`` and its children."""
    found = set()
    for process in [root, *root.children(recursive=True)]:
        try:
            found |= {(c.laddr.ip, c.laddr.port) for c in process.net_connections('inet')
                      if c.status == psutil.CONN_LISTEN}
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return found


def write_sweep(path: Path, **data) -> Path:
    """Write a sweep file over config/knee_extension.yaml to ``path``."""
    path.write_text(yaml.safe_dump({'scenario': str(KNEE), **data}), encoding='utf-8')
    return path


def reference(spec: sweep.SweepSpec, index: int, tmp_path: Path) -> dict:
    """Return case ``index``'s metrics from its scenario file, run as `simulate` runs it."""
    path = tmp_path / f'case_{index}.yaml'
    path.write_text(yaml.safe_dump(spec.case_scenario(index)), encoding='utf-8')
    result = engine.run(scenario.load(path))
    return {m.name: m.of(result) for m in spec.metrics}


@dataclass
class Cluster:
    address: str
    client: object
    workers: dict          # name -> subprocess.Popen of `dask worker`


@pytest.fixture(scope='module')
def dask_cluster(tmp_path_factory):
    """Start a scheduler and two workers with `dask scheduler` and `dask worker`."""
    from distributed import Client
    where = tmp_path_factory.mktemp('dask')
    scheduler_file = where / 'scheduler.json'
    logs = open(where / 'dask.log', 'w')
    scheduler = subprocess.Popen(
        [*DASK, 'scheduler', '--host', LOCALHOST, '--port', '0', '--dashboard-address',
         f'{LOCALHOST}:0', '--scheduler-file', str(scheduler_file)],
        stdout=logs, stderr=subprocess.STDOUT)
    workers = {}
    client = None
    try:
        deadline = time.monotonic() + 60.0
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.2)                  # the file is written whole, then read
        address = json.loads(scheduler_file.read_text())['address']
        for name in ('w0', 'w1'):
            workers[name] = subprocess.Popen(
                [*DASK, 'worker', address, '--host', LOCALHOST, '--dashboard-address',
                 f'{LOCALHOST}:0', '--no-nanny', '--nthreads', '1', '--name', name],
                stdout=logs, stderr=subprocess.STDOUT)
        client = Client(address, timeout=60)
        client.wait_for_workers(2, timeout=120)
        for process in (scheduler, *workers.values()):
            assert {ip for ip, _ in listening(psutil.Process(process.pid))} == {LOCALHOST}
        yield Cluster(address, client, workers)
    finally:
        if client is not None:
            client.close()
        for process in (*workers.values(), scheduler):
            if process.poll() is None:
                process.terminate()
        for process in (*workers.values(), scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        logs.close()


def test_the_sample_sweep_on_a_local_cluster_equals_simulate_and_stays_on_localhost(tmp_path):
    out = tmp_path / 'knee.parquet'
    process = subprocess.Popen([*FES_SIM, 'sweep', str(SAMPLE), '-o', str(out),
                                '--workers', '2'], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    root = psutil.Process(process.pid)
    sockets = set()
    deadline = time.monotonic() + 300.0
    while process.poll() is None and time.monotonic() < deadline:
        sockets |= listening(root)
        time.sleep(0.2)
    code, stdout, stderr = finish(process, 60.0)
    assert code == 0, stderr
    assert '8 cases to run (0 already done) on 2 workers at tcp://127.0.0.1:' in stdout
    assert 'dashboard: ' in stdout
    assert f'wrote {out}: 8 cases (0 failed)' in stdout
    assert '8/8 cases' in stderr and 'cases/s' in stderr
    # Scheduler, its HTTP server, and per worker its server and its nanny's.
    assert len(sockets) >= 6 and {ip for ip, _ in sockets} == {LOCALHOST}, sockets
    table = pd.read_parquet(out)
    spec = sweep.load(SAMPLE)
    assert list(table.columns) == spec.columns and table['case'].tolist() == list(range(8))
    assert (table['error'] == '').all() and (table['seconds'] > 0.0).all()
    for index in range(8):
        for name, value in reference(spec, index, tmp_path).items():
            assert table.loc[index, name] == value, (index, name)


def _environment() -> dict:
    import os
    return {k: os.environ.get(k) for k in ('MALLOC_TRIM_THRESHOLD_', 'OMP_NUM_THREADS')}


def test_the_embedded_workers_keep_glibc_s_dynamic_mmap_threshold():
    """No MALLOC_TRIM_THRESHOLD_ in their environment (cluster.UNSET_WORKER_ENVIRONMENT)."""
    with sweep.connect(workers=1) as client:
        (seen,) = client.run(_environment).values()
    assert seen == {'MALLOC_TRIM_THRESHOLD_': None, 'OMP_NUM_THREADS': '1'}


def _freeze_count() -> int:
    import gc
    return gc.get_freeze_count()


def test_a_sweep_freezes_the_client_s_objects_only_while_it_runs_and_the_workers_for_good():
    """No full collection over every object Dask holds in the middle of a sweep (cluster.py)."""
    import gc
    with sweep.connect(workers=1) as client:
        table = sweep.run_sweep(sweep.load(SAMPLE), client=client)
        (frozen,) = client.run(_freeze_count).values()
    assert (table['error'] == '').all()
    assert gc.get_freeze_count() == 0 and frozen > 0


def test_a_misspelt_key_is_refused_before_anything_runs(tmp_path, capsys):
    bad = write_sweep(tmp_path / 'bad.yaml',
                      grid={'body.joint_angle_rad.right_knee': [0.0, 0.5]},
                      metrics={'t': {'signal': 'torque', 'joint': 'right_knee',
                                     'reduce': 'min'}})
    out = tmp_path / 'r.parquet'
    assert cli.main(['sweep', str(bad), '-o', str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith('fes-sim sweep: error: sweep.grid: '
                                   "'body.joint_angle_rad.right_knee': body has no key "
                                   "'joint_angle_rad' (did you mean 'joint_angles_rad'?)")
    assert captured.out == '' and not out.exists()


@pytest.mark.parametrize('args, message', [
    (['--workers', '0'], '--workers: must be >= 1'),
    (['--workers', '2', '--scheduler', 'tcp://127.0.0.1:8786'], 'has its own workers'),
    (['--scheduler', 'nowhere'], "--scheduler 'nowhere': give an address"),
    (['--cases-per-task', '0'], '--cases-per-task: must be >= 1'),
])
def test_bad_options_are_refused_naming_them(tmp_path, capsys, args, message):
    assert cli.main(['sweep', str(SAMPLE), '-o', str(tmp_path / 'r.parquet'), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith('fes-sim sweep: error: ') and message in err, err


def test_an_output_that_cannot_be_written_is_refused(tmp_path, capsys):
    assert cli.main(['sweep', str(SAMPLE), '-o', str(tmp_path / 'no' / 'r.parquet')]) == 2
    assert 'does not exist' in capsys.readouterr().err


def run_sweep_command(path: Path, out: Path, address: str, *extra: str) -> tuple:
    process = subprocess.Popen([*FES_SIM, 'sweep', str(path), '-o', str(out), '--scheduler',
                                address, *extra], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    return finish(process, 300.0)


def test_a_failing_case_is_a_row_with_its_error_not_a_failed_sweep(tmp_path, dask_cluster):
    path = write_sweep(tmp_path / 'sweep.yaml', duration=0.5,
                       cases=[{'muscles.right_vasti.params.f_m': 4000.0},
                              {'muscles.right_vasti.params.f_m': -1.0}],
                       metrics={'f': {'signal': 'force', 'muscle': 'right_vasti',
                                      'reduce': 'max'}})
    out = tmp_path / 'r.parquet'
    code, stdout, stderr = run_sweep_command(path, out, dask_cluster.address)
    assert code == 0, stderr
    assert '2 cases (1 failed)' in stdout and 'first failure, case 1:' in stdout
    table = pd.read_parquet(out)
    assert table.loc[0, 'error'] == '' and table.loc[0, 'f'] > 100.0
    assert 'f_m' in table.loc[1, 'error'] and math.isnan(table.loc[1, 'f'])


def test_resume_runs_only_the_cases_not_in_results(tmp_path, dask_cluster):
    out = tmp_path / 'knee.parquet'
    code, _, stderr = run_sweep_command(SAMPLE, out, dask_cluster.address)
    assert code == 0, stderr
    full = pd.read_parquet(out)
    full.iloc[[0, 1, 5]].to_parquet(out, index=False)
    code, stdout, stderr = run_sweep_command(SAMPLE, out, dask_cluster.address, '--resume')
    assert code == 0, stderr
    assert '3 already in' in stdout and '5 cases to run (3 already done)' in stdout
    resumed = pd.read_parquet(out)
    assert resumed.drop(columns='seconds').equals(full.drop(columns='seconds'))
    # The kept rows were not run again: their wall times are the first run's.
    assert resumed['seconds'].iloc[[0, 1, 5]].tolist() == full['seconds'].iloc[[0, 1, 5]].tolist()


def test_several_cases_per_task_give_the_same_table(tmp_path, dask_cluster):
    one = tmp_path / 'one.parquet'
    code, _, stderr = run_sweep_command(SAMPLE, one, dask_cluster.address)
    assert code == 0, stderr
    three = tmp_path / 'three.parquet'
    code, stdout, stderr = run_sweep_command(SAMPLE, three, dask_cluster.address,
                                             '--cases-per-task', '3')
    assert code == 0, stderr
    assert f'wrote {three}: 8 cases (0 failed)' in stdout and '8/8 cases' in stderr
    assert pd.read_parquet(three).drop(columns='seconds').equals(
        pd.read_parquet(one).drop(columns='seconds'))


def test_a_worker_killed_mid_sweep_loses_nothing(tmp_path, dask_cluster):
    path = write_sweep(tmp_path / 'sweep.yaml', duration=4.0,
                       grid={'body.joint_angles_rad.right_knee': [0.1 * k for k in range(12)],
                             'muscles.right_vasti.params.f_m': [3000.0, 5000.0]},
                       metrics={'t': {'signal': 'torque', 'joint': 'right_knee',
                                      'reduce': 'min'},
                                'fatigue': {'signal': 'fatigue', 'muscle': 'right_vasti',
                                            'reduce': 'last'}})
    out = tmp_path / 'r.parquet'
    client = dask_cluster.client
    address_of = {w['name']: a for a, w in client.scheduler_info()['workers'].items()}
    victim = address_of['w0']
    process = subprocess.Popen([*FES_SIM, 'sweep', str(path), '-o', str(out), '--scheduler',
                                dask_cluster.address], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    lost = []
    deadline = time.monotonic() + 120.0
    while not lost and process.poll() is None and time.monotonic() < deadline:
        lost = [k for k in client.processing().get(victim, ()) if 'fes-sim-case' in str(k)]
        time.sleep(0.02)
    assert lost, 'the sweep never ran a case on w0'
    dask_cluster.workers['w0'].send_signal(signal.SIGKILL)
    code, stdout, stderr = finish(process, 300.0)
    assert code == 0, stderr
    assert dask_cluster.workers['w0'].wait(timeout=10) == -signal.SIGKILL
    assert victim not in client.scheduler_info()['workers']
    table = pd.read_parquet(out)
    spec = sweep.load(path)
    assert table['case'].tolist() == list(range(24)) and (table['error'] == '').all()
    for index in range(24):
        for name, value in reference(spec, index, tmp_path).items():
            assert table.loc[index, name] == value, (index, name)
