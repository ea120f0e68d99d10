"""An external controller joins a free-running run: examples/my_controller.py, as a user runs it.

The run waits for the controller (``wait_for_publishers``), so these tests do
not depend on how long DDS discovery takes; the startup timeout counts from
when the run's own nodes are up, never through their loading and compiling.
"""
import signal
import subprocess
import sys

from fes_sim_msgs.msg import RunState, StepAck, Stimulation
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from fes_sim.recording import Recording
from fes_sim.ros.qos import CONTROL_QOS
from fes_sim.wire.messages import header_of_cdr
from process_helpers import EXTERNAL, finish, finish_with_controller, REPO, start  # noqa: I100
from ros_helpers import last_guard_counts, private_node, tear_down, wait_for

EXAMPLE = REPO / 'examples' / 'my_controller.py'
OUTSIDE = REPO / 'test' / 'system' / 'outside_controller.py'
RUN_TIMEOUT_S = 180
WAIT_FOR_IT = ['--set', 'muscles.wait_for_publishers=[my_controller]',
               '--set', 'recorder.wait_for_publishers=[my_controller]']

pytestmark = [pytest.mark.slow, pytest.mark.realtime]


def example_controller() -> subprocess.Popen:
    """examples/my_controller.py as a user starts it, stdout and stderr piped."""
    return subprocess.Popen([sys.executable, str(EXAMPLE)], cwd=REPO, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_a_controller_that_never_comes_is_named_within_the_startup_timeout(tmp_path):
    run = start('run', EXTERNAL, '--duration', '1', '--output', tmp_path / 'run.mcap',
                '--startup-timeout', '2', *WAIT_FOR_IT)
    code, _, err = finish(run, RUN_TIMEOUT_S)
    assert code == 1, err
    assert 'Traceback' not in err
    errors = [line for line in err.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1, err
    # On a loaded machine the run's own nodes may not have heard each other yet
    # after 2 s either: the line then names those waits too.
    assert errors[0].startswith('fes-sim: error: the run did not start: waiting for '), err
    assert "publisher 'my_controller' on /fes/stimulation (muscles, recorder wait for it)" \
        in errors[0], err
    assert errors[0].endswith(' for 2 s after every node was up (--startup-timeout)'), err
    assert err.count('t = 0.000 / 1.000 s, starting') == 1, err
    assert 'fes-sim run: external_control, 1 s simulated at real time' in err


def test_the_example_controller_drives_the_knee_and_exits_when_the_run_ends(tmp_path):
    out = tmp_path / 'run.mcap'
    # Both at once: the run waits for the controller's publisher (up to 60 s here, for
    # a loaded machine), the controller for the run.
    run = start('run', EXTERNAL, '--duration', '2', '--output', out, '--quiet',
                '--startup-timeout', '60', *WAIT_FOR_IT)
    # The run over, the example hears it on fes/run_state and exits by itself.
    finish_with_controller(run, example_controller(), RUN_TIMEOUT_S)
    with Recording.open(out) as rec:
        assert rec.complete
        stimulation = rec.raw_messages('/fes/stimulation').payloads
        run_state = rec.raw_messages('/fes/run_state').payloads
        joints = rec.joint_states()
    senders = {header_of_cdr(bytes(p))[2] for p in stimulation}
    assert senders == {'my_controller'}
    assert len(stimulation) > 50         # one command per 20 ms of the 2 s run, nearly all
    states = [deserialize_message(bytes(p), RunState).state for p in run_state]
    assert states == ['starting', 'running', 'finished']
    knee = joints.position[:, joints.index('right_knee')]
    # From straight towards 0.3 rad (the example's P-D law settles near 0.15 rad).
    assert abs(knee[0]) < 1e-9
    assert 0.08 < np.mean(knee[joints.t > 1.0]) < 0.4


def test_the_example_controller_exits_when_the_run_is_stopped(tmp_path):
    """Ctrl-C on fes-sim run: the example controller exits by itself.

    The coordinator says 'failed' before it goes, and the example, which
    would otherwise wait for ever, exits.
    """
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('run_state_watcher', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    states: list = []
    node.create_subscription(RunState, 'fes/run_state', lambda m: states.append(m.state),
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    run = start('run', EXTERNAL, '--duration', '600', '--quiet', '--startup-timeout', '60',
                WAIT_FOR_IT[0], WAIT_FOR_IT[1])
    example = example_controller()
    try:
        assert wait_for(lambda: 'running' in states or run.poll() is not None, RUN_TIMEOUT_S,
                        executor), states
        run.send_signal(signal.SIGINT)
        code, _, err = finish(run, 30)
        example_code, _, example_err = finish(example, 30)
    finally:
        tear_down((run, example), executor, node, context)
    assert code == 130, err
    assert example_code == 0, example_err
    assert 'the run is failed the run was stopped before its end' in example_err


def test_every_command_of_an_outside_controller_once_the_run_runs_is_applied_and_recorded(
        tmp_path):
    """The run starts once the muscles and the recorder have matched the controller.

    The controller (test/system/outside_controller.py, a process of its own)
    starts once the muscles and the recorder wait for it alone, and sends a
    command every 20 ms from the first joint state it sees. Shown in the graph is
    not enough: on a loaded machine the recorder's subscription matched the
    controller's publisher up to 0.8 s later, and the first commands of the
    run were missing from the recording.
    """
    name = 'outside_controller'
    out = tmp_path / 'run.mcap'
    duration_s = 2.0
    run = start('run', EXTERNAL, '--duration', duration_s, '--realtime-factor', '1',
                '--output', out, '--quiet', '--startup-timeout', '60',
                '--set', f'muscles.wait_for_publishers=[{name}]',
                '--set', f'recorder.wait_for_publishers=[{name}]')
    controller = busy = None
    try:
        # Start the controller once the muscles and the recorder wait for it alone.
        with private_node('ack_watcher') as (node, executor):
            waits: dict = {}
            node.create_subscription(
                StepAck, 'fes/ack', lambda m: waits.__setitem__(m.header.frame_id, m.message)
                if m.kind == StepAck.WAITING else None, CONTROL_QOS)
            alone = f"publisher '{name}' on /fes/stimulation"
            wait_for(lambda: run.poll() is not None or waits.get('muscles') == alone ==
                     waits.get('recorder'), RUN_TIMEOUT_S, executor)
            assert run.poll() is None, finish(run, 10)[2]
        # A busy process beside them: on a loaded machine the graph shows a
        # publisher well before a subscription matches it.
        busy = subprocess.Popen([sys.executable, '-c', 'while True: pass'])
        controller = subprocess.Popen([sys.executable, str(OUTSIDE), name], cwd=REPO, text=True,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        code, _, err = finish(run, RUN_TIMEOUT_S)
        busy.kill()
        controller_code, controller_out, controller_err = finish(controller, 30)
    finally:
        for process in (run, controller, busy):
            if process is not None and process.poll() is None:
                process.kill()
                process.communicate()
    assert code == 0, err
    assert controller_code == 0, controller_err
    sent = [(int(n), float(t), r == '1')
            for n, t, r in (line.split() for line in controller_out.splitlines())]
    with Recording.open(out) as rec:
        recorded = [deserialize_message(bytes(p), Stimulation)
                    for p in rec.raw_messages('/fes/stimulation').payloads]
        accepted = int(last_guard_counts(rec)['accepted'])
    numbers = {round(m.pulse_width[0] / 1e-6) for m in recorded}
    assert {m.header.frame_id for m in recorded} == {name}
    # Sent once the controller heard that the run runs, before its last joint state.
    running = [n for n, t, was_running in sent if was_running and t < duration_s]
    assert len(running) > 50, sent             # one a 20 ms of the 2 s, nearly all
    # Each is recorded, and the muscles took each (their counts start with the run;
    # those of the last 0.1 s may come after their final report).
    assert set(running) <= numbers, sorted(set(running) - numbers)
    assert accepted >= sum(1 for n, t, r in sent if r and t < duration_s - 0.1)
    # Sent before: what went out before the recorder matched the controller is
    # lost (a volatile publisher keeps nothing for later), but from the first one
    # recorded on, none is missing.
    assert numbers == set(range(min(numbers), max(numbers) + 1))
