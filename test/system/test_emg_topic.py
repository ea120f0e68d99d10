"""EMG over a topic: an amplifier's node (examples/emg_amplifier.py) drives the co-simulation.

The amplifier, a process of its own, plays config/voluntary_emg.csv as
fes_sim_msgs/Emg on ``emg`` to config/voluntary_topic.yaml's muscles; the
run starts paused and the amplifier resumes it once its first blocks are out,
so that no step is made without its EMG. The recorded muscle states equal the
engine's run of config/voluntary.yaml (the same samples from the file), bit
for bit, and the recording holds every block the amplifier sent.
"""

import copy
import subprocess
import sys

import numpy as np
import pytest
import yaml

from fes_sim import scenario
from fes_sim.recording import Recording
from fes_sim.sim import engine
from fes_sim.wire.fields import MUSCLE_SIGNALS
from process_helpers import finish, in_process, REPO, start

AMPLIFIER = REPO / 'examples' / 'emg_amplifier.py'
DURATION_S = 0.9          # through the first burst's rise (0.5-0.7 s)
RUN_TIMEOUT_S = 240

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


def emg_diagnostics(rec) -> tuple:
    """(level, {key: value}) of the muscle node's latest ``<node>: EMG`` status."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    found = (None, {})
    for payload in rec.raw_messages('/diagnostics').payloads:
        for status in deserialize_message(bytes(payload), DiagnosticArray).status:
            if status.name.endswith(': EMG'):
                found = (ord(status.level), {kv.key: kv.value for kv in status.values})
    return found


def test_an_amplifiers_topic_gives_the_muscle_states_of_the_file(tmp_path, capfd):
    out = tmp_path / 'run.mcap'
    run = start('run', REPO / 'config' / 'voluntary_topic.yaml', '--duration', DURATION_S,
                '--realtime-factor', '1', '--output', out, '--quiet',
                '--set', 'coordinator.start_paused=true')
    # Muscles and recorder: two subscriptions before the amplifier sends anything.
    # With four bad messages among the blocks: rejected whole, logged, counted, recorded.
    amplifier = subprocess.Popen([sys.executable, str(AMPLIFIER), '--subscribers', '2',
                                  '--resume', '--bad'], cwd=REPO, text=True,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        code, _, err = finish(run, RUN_TIMEOUT_S)
        sent, amp_err = amplifier.communicate(timeout=60)
    finally:
        for process in (run, amplifier):
            if process.poll() is None:
                process.kill()
    assert code == 0, err
    assert amplifier.returncode == 0, amp_err
    assert sent.split()[5:7] == ['4', 'bad'], sent
    reference = engine.run(scenario.load(REPO / 'config' / 'voluntary.yaml'),
                           duration_s=DURATION_S)
    with Recording.open(out) as rec:
        assert rec.complete
        muscles = rec.muscle_states()
        emg = [info for info in rec.topics.values() if info.name == '/emg']
        emg_status = emg_diagnostics(rec)
    for signal in MUSCLE_SIGNALS:
        assert np.array_equal(muscles.signal(signal), reference.muscle[signal]), signal
    assert reference.muscle['activation'][-1, 0] > 0.05      # the drive is on
    # Every block the amplifier sent is in the recording, the bad ones too.
    count = int(sent.split()[1])
    assert emg and emg[0].type == 'fes_sim_msgs/msg/Emg' and emg[0].count == count + 4
    assert count > 45
    level, values = emg_status
    assert level == 2 and values['rejected'] == '4' and values['accepted'] == str(count)
    for reason, number in (('out_of_order', '1'), ('non_finite', '1'), ('sampling_rate', '1'),
                           ('unknown_muscle', '1')):
        assert values[f'rejected_{reason}'] == number, values
    assert values['late'] == '0' and values['gaps'] == '0'
    # The recording's EMG topic as the source of a new run: engine and co-simulation.
    data = copy.deepcopy(scenario.read_yaml(REPO / 'config' / 'voluntary.yaml'))
    for entry in data['muscles'].values():
        entry['voluntary'].pop('file')
        entry['voluntary'].update({'recording': str(out), 'topic': 'emg'})
    again = tmp_path / 'again.yaml'
    again.write_text(yaml.safe_dump(data, sort_keys=False))
    replay = engine.run(scenario.load(again), duration_s=DURATION_S)
    rerun = tmp_path / 'again.mcap'
    code, err = in_process(capfd, 'run', again, '--duration', DURATION_S, '--output', rerun,
                           '-q', '--single-process')
    assert code == 0, err
    with Recording.open(rerun) as rec:
        rerun_muscles = rec.muscle_states()
    for signal in MUSCLE_SIGNALS:
        assert np.array_equal(replay.muscle[signal], reference.muscle[signal]), signal
        assert np.array_equal(rerun_muscles.signal(signal), reference.muscle[signal]), signal
    # Identification from the live run's recording: its EMG topic and its recorded force.
    fit_json = tmp_path / 'fit.json'
    code, err = in_process(capfd, 'identify', out, '--muscle', 'right_quadriceps',
                           '--fit', 'f_m', '--start', 'f_m=450', '-o', fit_json)
    assert code == 0, err
    import json
    fitted = json.loads(fit_json.read_text())
    assert fitted['params']['f_m'] == pytest.approx(
        scenario.load(REPO / 'config' / 'voluntary.yaml').muscle_params[0].f_m, rel=1e-6)
