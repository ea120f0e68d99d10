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


def test_an_amplifiers_topic_gives_the_muscle_states_of_the_file(tmp_path, capfd):
    out = tmp_path / 'run.mcap'
    run = start('run', REPO / 'config' / 'voluntary_topic.yaml', '--duration', DURATION_S,
                '--realtime-factor', '1', '--output', out, '--quiet',
                '--set', 'coordinator.start_paused=true')
    # Muscles and recorder: two subscriptions before the amplifier sends anything.
    amplifier = subprocess.Popen([sys.executable, str(AMPLIFIER), '--subscribers', '2',
                                  '--resume'], cwd=REPO, text=True, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE)
    try:
        code, _, err = finish(run, RUN_TIMEOUT_S)
        sent, amp_err = amplifier.communicate(timeout=60)
    finally:
        for process in (run, amplifier):
            if process.poll() is None:
                process.kill()
    assert code == 0, err
    assert amplifier.returncode == 0, amp_err
    reference = engine.run(scenario.load(REPO / 'config' / 'voluntary.yaml'),
                           duration_s=DURATION_S)
    with Recording.open(out) as rec:
        assert rec.complete
        muscles = rec.muscle_states()
        emg = [info for info in rec.topics.values() if info.name == '/emg']
    for signal in MUSCLE_SIGNALS:
        assert np.array_equal(muscles.signal(signal), reference.muscle[signal]), signal
    assert reference.muscle['activation'][-1, 0] > 0.05      # the drive is on
    # Every block the amplifier sent is in the recording.
    count = int(sent.split()[1])
    assert emg and emg[0].type == 'fes_sim_msgs/msg/Emg' and emg[0].count == count > 45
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
