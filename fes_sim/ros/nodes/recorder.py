"""Recorder node: every topic of the run into one MCAP file, as rosbag2 would write it.

Subscribes to the topics of :func:`fes_sim.ros.recorded_topics.recorded_topics`
as raw CDR and writes every message as received, at the simulated time it
stands for (:class:`fes_sim.sim.lockstep.recorder_rules.LogTimes`). A lockstep
participant: it reports a step only once it holds every output stamped up to
it, so the run never outpaces the recording. At the end it checks its file
against the counts the publishers report on ``fes/ack`` and finalises it.
Log times, the count check, stopping and crash safety: docs/recording.md.

With ``live_host`` set (``fes-sim run --live``) it also hands every message
it writes, with its log time, to a Foxglove WebSocket server
(:class:`fes_sim.recording.live_server.LiveServer`), once the step it
belongs to is acknowledged; handing over never waits for a client
(docs/live.md).
"""

import time
from typing import Any, Callable, Optional

from fes_sim_msgs.msg import StepAck
from rclpy.serialization import serialize_message
from rclpy.timer import Timer

from fes_sim.recording.live_server import DRAIN_S, LiveServer
from fes_sim.recording.run_file import close_recording, open_recording, store_count_check
from fes_sim.ros.fast_io import MuscleStatesReader
from fes_sim.ros.node_parameters import RECORDER_PARAMETERS
from fes_sim.ros.params import declare_all
from fes_sim.ros.participant import (control_subscription, DONE_REPORT_WAIT_S, parse_done_report,
                                     Participant)
from fes_sim.ros.process import exit_process, publisher_waits, run_node, wall_time
from fes_sim.ros.qos import MAX_WINDOW
from fes_sim.ros.recorded_topics import (add_recorded_topics, recorded_topics,
                                         RecordedSubscriptions)
from fes_sim.ros.run_plan import COORDINATOR, layout
from fes_sim.ros.topics import TOPIC_ACK, TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES
from fes_sim.sim.lockstep.cores import RecorderCore
from fes_sim.sim.lockstep.recorder_rules import CountWait, LogTimes, Rule
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.messages import Stamped

# How often the end-of-run count check looks again (s, wall).
COUNT_POLL_S = 0.01
# How often a file process gets what is queued for it, however little (s, wall)
# [chosen: what a killed run in one process loses beside the open chunk, when it writes
# too seldom to fill a batch (a paused run), at most this long].
HAND_OVER_S = 0.1


class RecorderNode(Participant):
    """Writes the run to ``output`` (module docstring)."""

    def __init__(self, node_name: str = 'recorder', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = self.scenario
        reporters = list(layout(scenario)[0].parameters['participants']) + [COORDINATOR]
        p = declare_all(self, RECORDER_PARAMETERS, reporters=reporters,
                        stimulation_sources=scenario.external.lockstep_sources)
        self._bag_metadata = p.bag_metadata
        reporters = [r for r in p.reporters if r != self.get_name()]
        self.step_time = StepTime(scenario.step_s)
        in_process = set(p.in_process_topics)
        self.core = RecorderCore(
            scenario, p.stimulation_sources,
            states_in_process={TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES} <= in_process)
        self._times = LogTimes(self.step_time, 2 * MAX_WINDOW, lambda: self.core.k,
                               self.core.sources, p.body_node)
        self._counts = CountWait(reporters, DONE_REPORT_WAIT_S, p.count_wait)
        self._muscle_reader = MuscleStatesReader()
        self._writer = open_recording(p.output, p.compression, p.chunk_size, p.flush_interval,
                                      self.get_parameter('scenario').value, scenario.name,
                                      scenario.description, p.run_nodes, p.file_process)
        if p.file_process:
            self.create_timer(HAND_OVER_S, self._writer.hand_over)
        self._count_timer: Optional[Timer] = None
        self.check: Optional[dict] = None
        control_subscription(self, StepAck, TOPIC_ACK, self._on_ack)
        topics = recorded_topics(scenario.body.contact is not None, scenario.emg_topics,
                                 scenario.m_wave is not None, scenario.cycling is not None)
        self._recorded = RecordedSubscriptions(self, self._writer, self._on_message, topics,
                                               p.in_process_topics)
        self._live: Optional[LiveServer] = None
        if p.live_host:
            self._live = LiveServer(p.live_host, p.live_port)
            add_recorded_topics(self._live, self._recorded.names, topics)
            self.get_logger().info(f'Foxglove WebSocket server on {self._live.url}: '
                                   f'{len(self._live.topics)} topics')
        # The coordinator publishes /clock in every run (its name: the reporters').
        self._match = self._recorded.publisher_match(
            set(reporters) | {p.body_node}, COORDINATOR if COORDINATOR in reporters else None,
            p.wait_for_publishers)
        self.get_logger().info(f'recording to {self._writer.path}')
        self.start()

    def tap_for(self, name: str, sender: str) -> 'Optional[Callable[[Any, Optional[int]], None]]':
        """Return ``tap(msg, k)`` for node ``sender``'s publisher on topic ``name`` (resolved).

        None if the recorder does not take ``name`` in process (the topics of
        its ``in_process_topics`` parameter, to which it does not subscribe
        over DDS). The publisher's ``tap``
        (:class:`fes_sim.ros.participant.CountingPublisher`) is set to it.
        A lockstep output its publisher stamped t_k (k > 0) is written at t_k
        without its bytes being read, and not counted: it is held as it is
        published (:class:`RecorderCore` ``states_in_process``). Any other
        message, and every message of a run served live, goes the way of a
        received one.
        """
        entry = self._recorded.taps.get(name)
        if entry is None:
            return None
        topic, rule = entry

        def received(msg: Any, k: Optional[int] = None) -> None:
            self._on_message(name, topic, rule,
                             msg if isinstance(msg, bytes) else serialize_message(msg))
        if (self._live is not None or not self.core.states_in_process
                or rule not in (Rule.JOINT_STATE, Rule.STAMPED)):
            return received
        append = self._writer.appender(name)
        log_ns: Optional[Callable[[int], int]] = None   # once the sender's t_0 went through

        def tap(msg: Any, k: Optional[int]) -> None:
            nonlocal log_ns
            if not k or type(msg) is not bytes:
                received(msg, k)
                log_ns = None
                return
            if log_ns is None:
                log_ns = self._times.stamped_by(rule, name, sender)
            append(msg, log_ns(k))
        return tap

    def subscriptions_matched(self) -> bool:
        return self._match.matched(self._recorded.graph(), self._times.senders)

    def waiting_for(self, inputs_ready: bool) -> list[str]:
        """List its ``wait_for_publishers`` not matched yet, else what any participant does."""
        stimulation = self._recorded.subscription(self._match.stimulation)
        return publisher_waits(self, stimulation, self._match.wait_for) or \
            super().waiting_for(inputs_ready)

    def publish_output(self) -> None:
        """Publish nothing: the recorder's output is its progress (acknowledgements)."""

    def _on_message(self, name: str, topic: str, rule: Rule, data: bytes) -> None:
        log_ns, got = self._times.log_time(rule, name, data)
        if log_ns is not None and not self._writer.closed:
            self._writer.write(name, data, log_ns)
        if got is not None:
            self._take(topic, data, got)
        # After the step's acknowledgement (in _take), never before.
        if self._live is not None and log_ns is not None:
            self._live.log(name, data, log_ns)

    def _take(self, topic: str, data: bytes, got: tuple[int, str]) -> None:
        """Count a lockstep input (step, sender) for the steps the recording holds."""
        k, sender = got
        if topic == TOPIC_JOINT_STATES:
            if sender != self._times.body_node:
                return
            self.core.put_joint_state(k)
        elif topic == TOPIC_MUSCLE_STATES:
            try:
                names = self._muscle_reader.read(data)[3]
            except ValueError as err:
                self.get_logger().warning(str(err), throttle_duration_sec=5.0)
                return
            self.core.put_muscle_states(sender, k, len(names))
        else:
            self.core.put_stimulation(sender, k)
        self.inputs_changed()

    def _on_ack(self, msg: Stamped) -> None:
        if msg.kind == StepAck.DONE:
            counts = parse_done_report(msg.message)
            if counts is not None:
                self._counts.reports[msg.frame_id] = counts
                self._check_counts()

    def on_done(self) -> bool:
        """Wait for the publishers' counts (and messages still in flight), then finish."""
        self._counts.done_since = wall_time()
        self._count_timer = self.create_timer(COUNT_POLL_S, self._check_counts)
        self._check_counts()
        return True

    def _check_counts(self) -> None:
        """Finish once every count is reported and that many messages are recorded."""
        if self.finished or not self._counts.due(wall_time(), self._writer.counts):
            return
        self.destroy_timer(self._count_timer)
        self.check, problems = store_count_check(self._writer, self._counts.reports,
                                                 self._counts.reporters, self._times.senders)
        # The recorder still exits 0 (as every participant that got DONE): fes-sim run
        # reads the check from the file and fails the run on a mismatch.
        for line in problems:
            self.get_logger().warning(f'message counts: {line}')
        self._close()
        self.finish_done()

    def _close(self) -> None:
        line = close_recording(self._writer, self._bag_metadata, self.check)
        if line:
            self.get_logger().info(line)

    def destroy_node(self) -> None:
        self._close()
        if self._live is not None:
            time.sleep(DRAIN_S)     # the clients' queues drain before the server closes
            self._live.stop()
        super().destroy_node()


# The node this module runs, for a run in one process (fes_sim.ros.single_process).
NODE_CLASS = RecorderNode


def main(args: 'list[str] | None' = None) -> int:
    return run_node(RecorderNode, 'recorder', args, errors=(ValueError, OSError))


if __name__ == '__main__':
    exit_process(main())
