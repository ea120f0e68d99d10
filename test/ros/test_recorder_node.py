"""The recorder node at the end of a run, driven by hand (no other node, no DDS peer).

A participant's DONE acknowledgement (with its published counts) comes after its
final report: the muscles' last diagnostics. However long a participant takes
to get there (the muscles may wait up to 1 s for their diagnostics writer to
match, then 0.3 s for acknowledgements), the recorder waits for its counts and
for the messages they count before it finalises the file.
"""
from pathlib import Path
import time
from types import SimpleNamespace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fes_sim_msgs.msg import StepAck, StepPermit
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from fes_sim.recording import Recording
from fes_sim.recording.provenance import read_count_check
from fes_sim.ros.fast_io import MuscleStatesReader
from fes_sim.ros.nodes.recorder import RecorderNode
from fes_sim.ros.participant import done_report
from fes_sim.ros.topics import TOPIC_DIAGNOSTICS, TOPIC_MUSCLE_STATES
from fes_sim.sim.lockstep.recorder_rules import Rule
from fes_sim.wire.messages import encode_stamped, STEP_ACK_FIELDS

REPO = Path(__file__).resolve().parents[2]
SWING_UP = REPO / 'config' / 'swing_up.yaml'


def spin(executor, seconds: float, until=lambda: False) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not until():
        executor.spin_once(timeout_sec=0.01)


def test_the_final_report_of_a_slow_participant_is_recorded(tmp_path):
    out = tmp_path / 'run.mcap'
    context = rclpy.Context()
    rclpy.init(context=context)
    recorder = RecorderNode('recorder', context=context, parameter_overrides=[
        Parameter('scenario', value=str(SWING_UP)), Parameter('output', value=str(out)),
        Parameter('reporters', value=['muscles'])])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    try:
        recorder._on_permit(SimpleNamespace(epoch=0, step=0, command=StepPermit.DONE))
        # The muscles' final report and then their DONE, 1.5 s after the recorder's DONE.
        spin(executor, 1.5, lambda: recorder.finished)
        report = DiagnosticArray(status=[DiagnosticStatus(
            name='muscles: stimulation guard', values=[KeyValue(key='rejected', value='55')])])
        recorder._on_message('/diagnostics', TOPIC_DIAGNOSTICS, Rule.REPORT,
                             serialize_message(report))
        recorder._on_ack(SimpleNamespace(kind=StepAck.DONE, frame_id='muscles',
                                         message=done_report({'/diagnostics': 1})))
        spin(executor, 5.0, lambda: recorder.finished)
        assert recorder.finished
    finally:
        executor.shutdown()
        recorder.destroy_node()
        rclpy.try_shutdown(context=context)
    with Recording.open(out) as rec:
        assert rec.topics['/diagnostics'].count == 1
        check = read_count_check(rec)
    assert check['status'] == 'ok', check


def test_muscle_states_that_do_not_decode_are_recorded_but_are_no_input(tmp_path):
    context = rclpy.Context()
    rclpy.init(context=context)
    recorder = RecorderNode('recorder', context=context, parameter_overrides=[
        Parameter('scenario', value=str(SWING_UP)),
        Parameter('output', value=str(tmp_path / 'run.mcap'))])
    try:
        # A header stamped t = 0 from 'muscles', then no MuscleStates body.
        data = encode_stamped(STEP_ACK_FIELDS, 'muscles', 0, 0, (0, 0, 1, ''))
        with pytest.raises(ValueError):
            MuscleStatesReader().read(data)
        recorder._on_message('/fes/muscle_states', TOPIC_MUSCLE_STATES, Rule.STAMPED, data)
        assert recorder._writer.counts.get('/fes/muscle_states') == 1
        assert 'muscle states stamped t = 0 s' in recorder.core.missing_inputs()
    finally:
        recorder.destroy_node()
        rclpy.try_shutdown(context=context)
