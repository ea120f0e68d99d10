"""Live node: every recorded topic of the run, as received, to Foxglove over WebSocket.

Subscribes to the topics of :func:`fes_sim.ros.recorded_topics.recorded_topics`
as raw CDR, with the recorder's QoS (so it also gets ``robot_description``
and ``/tf_static``, transient local), and hands each message as received to
a :class:`fes_sim.recording.live_server.LiveServer` on ``host``:``port``, at
the log time the recording gives it
(:class:`fes_sim.sim.lockstep.recorder_rules.LogTimes`; the start-up repeats
the recording leaves out are left out here too). Not a lockstep participant:
the run never waits for it, and handing a message over never waits for a
client (the SDK queues per client and drops a slow client's oldest
messages). It finishes shortly after the run's state says finished or
failed. What is served and what a slow client loses: docs/live.md.
"""

from typing import Any, Optional

from rclpy.timer import Timer

from fes_sim.recording.live_server import DRAIN_S, LiveServer
from fes_sim.ros.node_parameters import LIVE_PARAMETERS
from fes_sim.ros.params import declare_all
from fes_sim.ros.process import exit_process, run_node, RunNode
from fes_sim.ros.qos import MAX_WINDOW
from fes_sim.ros.recorded_topics import recorded_topics, RecordedSubscriptions
from fes_sim.ros.run_plan import BODY
from fes_sim.ros.topics import TOPIC_RUN_STATE
from fes_sim.sim.lockstep.recorder_rules import LogTimes, Rule
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.messages import decode_stamped, RUN_STATE_FIELDS

_RUN_OVER = ('finished', 'failed')      # fes_sim_msgs/RunState.FINISHED, FAILED


class LiveNode(RunNode):
    """Serves the run to Foxglove clients (module docstring)."""

    def __init__(self, node_name: str = 'live', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = self.scenario
        p = declare_all(self, LIVE_PARAMETERS)
        # Log times as the recorder gives them (its body node is the run plan's).
        self._times = LogTimes(StepTime(scenario.step_s), 2 * MAX_WINDOW,
                               lambda: self._times.sim_k,
                               scenario.external.lockstep_sources, BODY)
        self._server = LiveServer(p.host, p.port)
        self._linger: Optional[Timer] = None
        topics = recorded_topics(scenario.body.contact is not None, scenario.emg_topics,
                                 scenario.m_wave is not None, scenario.cycling is not None)
        self._recorded = RecordedSubscriptions(self, self._server, self._on_message, topics)
        self.get_logger().info(f'Foxglove WebSocket server on {self._server.url}: '
                               f'{len(self._server.topics)} topics')

    def _on_message(self, name: str, topic: str, rule: Rule, data: bytes) -> None:
        log_ns = self._times.log_time(rule, name, data)[0]
        if log_ns is not None:
            self._server.log(name, data, log_ns)
        if topic == TOPIC_RUN_STATE and self._linger is None:
            try:
                state = decode_stamped(RUN_STATE_FIELDS, data).state
            except ValueError:
                return
            if state in _RUN_OVER:
                # The clients' queues drain before the server closes.
                self._linger = self.create_timer(DRAIN_S, self._finish)

    def _finish(self) -> None:
        self.destroy_timer(self._linger)
        self.finished = True

    def destroy_node(self) -> None:
        self._server.stop()
        super().destroy_node()


# The node this module runs, for a run in one process (fes_sim.ros.single_process).
NODE_CLASS = LiveNode


def main(args: 'list[str] | None' = None) -> int:
    return run_node(LiveNode, 'live', args, errors=(ValueError,))


if __name__ == '__main__':
    exit_process(main())
