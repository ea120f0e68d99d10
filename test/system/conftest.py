"""Recordings of the swing-up that several system tests read, each run once per session.

- ``swing_up_processes``: every node its own process, as fast as possible;
- ``swing_up_single``: every node in this process (``--single-process``);
- ``live_run``: every node its own process, started paused and paced at a quarter
  real time, with a raw subscriber of this process on the published topics.

All three last process_helpers.SWING_UP_S. A test that only reads a recording takes one of these;
a test that changes the run starts its own.
"""

import pytest

from process_helpers import fes_sim, finish, start, SWING_UP, SWING_UP_S, TIMEOUT_S


@pytest.fixture(scope='session')
def swing_up_processes(tmp_path_factory):
    """Record the swing-up with every node its own process; return the file."""
    path = tmp_path_factory.mktemp('swing_up_processes') / 'run.mcap'
    run = fes_sim('run', SWING_UP, '--duration', SWING_UP_S, '--output', path, '-q')
    assert run.returncode == 0, run.stderr
    return path


@pytest.fixture(scope='session')
def swing_up_single(tmp_path_factory):
    """Record the swing-up with every node in this process; return the file."""
    from fes_sim import cli
    path = tmp_path_factory.mktemp('swing_up_single') / 'run.mcap'
    assert cli.main(['run', str(SWING_UP), '--duration', str(SWING_UP_S), '--output', str(path),
                     '-q', '--single-process']) == 0
    return path


@pytest.fixture(scope='session')
def live_run(tmp_path_factory):
    """Run the swing-up with a live raw subscriber; return (dir, recording, received, stderr).

    received: topic -> the serialized messages the subscriber took, in order; not
    /clock (its publisher keeps 1 message: a subscriber may miss ticks) nor
    /diagnostics (volatile, may come before the subscriber is matched).
    """
    from fes_sim_msgs.msg import MuscleStates, Stimulation
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage
    from fes_sim.ros.qos import reliable
    from ros_helpers import private_node, wait_for
    out = tmp_path_factory.mktemp('live_run')
    kinds = {'/joint_states': JointState, '/fes/muscle_states': MuscleStates,
             '/fes/stimulation': Stimulation, '/robot_description': String,
             '/tf': TFMessage, '/tf_static': TFMessage}
    received: dict = {topic: [] for topic in kinds}
    with private_node('recording_live_subscriber') as (node, executor):
        for topic, kind in kinds.items():
            # Deep enough to keep every message of the run until the executor takes it.
            latched = topic in ('/robot_description', '/tf_static')
            qos = reliable(1, latched=True) if latched else reliable(5000)
            node.create_subscription(kind, topic, received[topic].append, qos, raw=True)
        resume = node.create_client(Trigger, 'fes/resume')
        process = start('run', 'config/swing_up.yaml', '--duration', SWING_UP_S,
                        '--output', out / 'run.mcap', '--summary', out / 'summary.json',
                        '--quiet', '--set', 'coordinator.start_paused=true',
                        # Paced, so that this Python subscriber keeps up: the publishers
                        # keep the last 128 messages only, and it is not a lockstep
                        # participant.
                        '--realtime-factor', '0.25')
        try:
            # Participants repeat their t_0 outputs until the run starts (the latched
            # topics keep theirs): wait until every subscription has had one.
            assert wait_for(lambda: all(received.values()) and resume.service_is_ready(),
                            30.0, executor), \
                f'no t_0 output on {[t for t, got in received.items() if not got]} or no ' \
                'fes/resume service'
            future = resume.call_async(Trigger.Request())
            assert wait_for(future.done, 10.0, executor) and future.result().success
            assert wait_for(lambda: process.poll() is not None, TIMEOUT_S, executor)
            code, _, stderr = finish(process)
            assert code == 0, stderr
            executor.spin_once(timeout_sec=0.1)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
    return out, out / 'run.mcap', received, stderr
