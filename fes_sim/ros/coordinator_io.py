"""The coordinator's services, its run-state output, and how long it waits at the end.

The services ``fes/pause``, ``fes/resume``, ``fes/step`` and ``fes/reset``
(std_srvs/Trigger) are answered by
:class:`fes_sim.sim.lockstep.run_control.RunControl`: :class:`RunServices`
turns each answer into the Trigger response and into what the coordinator
does next (:class:`~fes_sim.sim.lockstep.run_control.After`).
:class:`RunStateOutput` publishes the run's state on ``fes/run_state``.
"""

from typing import Callable

from fes_sim_msgs.msg import RunState
from rclpy.duration import Duration
from rclpy.node import Node
from std_srvs.srv import Trigger

from fes_sim.ros.participant import CountingPublisher, DONE_REPORT_WAIT_S
from fes_sim.ros.process import wall_time
from fes_sim.ros.qos import RUN_STATE_QOS
from fes_sim.ros.topics import TOPIC_RUN_STATE
from fes_sim.sim.lockstep.run_control import After, Reply, RunControl

# How long to wait for participants to acknowledge the end (s, wall): the recorder
# acknowledges last, once it holds every participant's counts (DONE_REPORT_WAIT_S at
# most) and the messages they count (its count_wait, default 1 s).
DONE_WAIT_S = DONE_REPORT_WAIT_S + 1.5
FAILED_DONE_WAIT_S = 0.5
# A run stopped before its end (SIGTERM): the longest wait for the subscribers of
# fes/run_state to acknowledge its final state (s, wall).
RUN_STATE_FLUSH_S = 0.5

Handler = Callable[[Trigger.Request, Trigger.Response], Trigger.Response]


class RunServices:
    """The Trigger services of ``node``, answered by ``control``.

    After an answer, ``restart()`` announces a run gone back to t_0 and
    ``update()`` grants what a change allows; the answers worth it are logged.
    """

    def __init__(self, node: Node, control: RunControl, *, restart: Callable[[], None],
                 update: Callable[[], None]) -> None:
        self._node, self._restart, self._update = node, restart, update
        for name, action in (('pause', control.pause), ('resume', control.resume),
                             ('step', control.step), ('reset', control.reset)):
            node.create_service(Trigger, f'fes/{name}', self.handler(action))

    def handler(self, action: Callable[[float], Reply]) -> Handler:
        """Return the service callback that ``action`` (a RunControl service) answers."""
        def handle(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            reply = action(wall_time())
            response.success, response.message = reply.success, reply.message
            if reply.after == After.RESTART:
                self._restart()
            if reply.log:
                self._node.get_logger().info(reply.message)
            if reply.after == After.UPDATE:
                self._update()
            return response
        return handle


class RunStateOutput:
    """``node``'s fes_sim_msgs/RunState on ``fes/run_state``, counted (``publisher.count``)."""

    def __init__(self, node: Node) -> None:
        self.publisher = node.create_publisher(RunState, TOPIC_RUN_STATE, RUN_STATE_QOS,
                                               publisher_class=CountingPublisher)
        self._msg = RunState()
        self._msg.header.frame_id = node.get_name()

    def publish(self, state: str, message: str, sec: int, nanosec: int) -> None:
        """Publish ``state`` (a RunState constant) with ``message``, stamped (sec, nanosec)."""
        msg = self._msg
        msg.state, msg.message = state, message
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        self.publisher.publish(msg)

    def flush(self) -> None:
        """Wait, at most RUN_STATE_FLUSH_S, for every subscriber to acknowledge the last state.

        Destroyed at once, the writer would often take its last message with
        it; its subscribers acknowledge within some 0.1-0.3 s.
        """
        self.publisher.wait_for_all_acked(Duration(seconds=RUN_STATE_FLUSH_S))
