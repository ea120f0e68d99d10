"""An outside controller rides: examples/cycling_controller.py against fes-sim run.

config/cycling_external.yaml has no internal protocol; the example reads the
crank from joint_states and stimulates by the shipped crank-angle windows, a
PI law on the intensity holding a target cadence. The run waits for the
controller's publisher (``wait_for_publishers``), so the test does not depend
on how long DDS discovery takes.
"""
import subprocess
import sys

import numpy as np
import pytest

from fes_sim.recording import Recording
from fes_sim.wire.messages import header_of_cdr
from process_helpers import finish_with_controller, REPO, start  # noqa: I100

EXAMPLE = REPO / 'examples' / 'cycling_controller.py'
RIDE = REPO / 'config' / 'cycling_external.yaml'
RUN_TIMEOUT_S = 240
TARGET_RPM = 50.0      # the ride starts at 40 rpm
DURATION_S = 8.0
WAIT_FOR_IT = ['--set', 'muscles.wait_for_publishers=[cycling_controller]',
               '--set', 'recorder.wait_for_publishers=[cycling_controller]']

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


def test_the_example_cycling_controller_brings_the_cadence_to_its_target(tmp_path):
    out = tmp_path / 'ride.mcap'
    run = start('run', RIDE, '--duration', DURATION_S, '--output', out, '--quiet',
                '--startup-timeout', '60', *WAIT_FOR_IT)
    example = subprocess.Popen([sys.executable, str(EXAMPLE), '--ros-args', '-p',
                                f'target_rpm:={TARGET_RPM}'], cwd=REPO, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    finish_with_controller(run, example, RUN_TIMEOUT_S)
    with Recording.open(out) as rec:
        assert rec.complete
        senders = {header_of_cdr(bytes(p))[2]
                   for p in rec.raw_messages('/fes/stimulation').payloads}
        ride = rec.cycling()
        stimulation = rec.stimulation()
    assert senders == {'cycling_controller'}
    # One command per 5 ms of simulated time, nearly all of the run.
    assert len(stimulation) > 0.8 * DURATION_S / 0.005
    cadence = ride.cadence
    assert cadence[0] == 40.0
    last = ride.t > DURATION_S - 2.0
    assert abs(np.mean(cadence[last]) - TARGET_RPM) < 2.0, np.mean(cadence[last])
    # The windows switch the channels: each muscle is on for part of a turn only.
    intensity = np.array([row for row in stimulation.intensity if len(row) == 8])
    assert np.all(np.max(intensity, axis=0) > 0.01) and np.all(np.min(intensity, axis=0) == 0.0)


def test_a_bad_target_is_one_line_naming_it():
    bad = subprocess.run([sys.executable, str(EXAMPLE), '--ros-args', '-p', 'target_rpm:=-5.0'],
                         cwd=REPO, text=True, capture_output=True, timeout=120)
    assert bad.returncode == 2, bad.stderr
    assert 'Traceback' not in bad.stderr
    assert 'cycling_controller: error: cycling controller: target_rpm must be a finite number ' \
        '>= 0, got -5.0' in bad.stderr, bad.stderr
