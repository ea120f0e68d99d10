"""The lockstep participant of a ROS node (docs/cosimulation.md), and its control messages."""

import json
from typing import Any, Callable, Optional, TYPE_CHECKING

from fes_sim_msgs.msg import StepAck, StepPermit
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher

from fes_sim.ros.process import RunNode, wall_time
from fes_sim.ros.qos import CONTROL_QOS
from fes_sim.ros.topics import TOPIC_ACK, TOPIC_PERMIT
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.messages import (decode_stamped, encode_stamped, NamedArraysLayout, Stamped,
                                   stamped_layout, STEP_ACK_FIELDS, STEP_PERMIT_FIELDS)

if TYPE_CHECKING:   # the cores load the engine: not for the coordinator's process
    from fes_sim.sim.lockstep.cores import ParticipantCore

# At the end of a run a participant waits at most this long (s, wall, in all) for
# its subscribers to acknowledge its messages before it reports DONE and exits, so
# that messages still in flight are delivered. Readers acknowledge on the writer's
# heartbeat: every 3 s in Fast DDS by default, so for most writers the wait runs its
# course (a grace, not a proof of delivery); the shipped profile
# (config/fastdds_localhost.xml) gives the writers no step waits for (diagnostics,
# fes/run_state, /tf) a 50 ms heartbeat, so that their last messages are
# acknowledged, or sent again, within the wait.
FLUSH_WAIT_S = 0.3
# At the end of a run a participant whose final report would otherwise be its only
# message on a topic (the muscles' diagnostics) first waits at most this long (s,
# wall) for that writer to match every subscriber the graph shows.
FINAL_MATCH_WAIT_S = 1.0
# The longest a participant may take from the coordinator's DONE to its own DONE
# (s, wall): the match wait, the flush wait, and time to be scheduled on a loaded
# machine. The recorder waits this long for every participant's counts.
DONE_REPORT_WAIT_S = FINAL_MATCH_WAIT_S + FLUSH_WAIT_S + 1.2

# While waiting for the first permit of a run, participants re-send their
# initial output and readiness this often (s, wall): a subscription matched
# after the first sending still gets them.
START_RESEND_S = 0.1
# Participants report their progress to the coordinator every this many steps,
# and whenever they have used up their permit.
PROGRESS_EVERY = 32
# A participant that is running but has sent no acknowledgement for this long
# (s, wall) repeats its latest one: waiting nodes stay heard, so that the
# coordinator can tell a hung node from the nodes that wait for it.
HEARTBEAT_S = 0.25


class CountingPublisher(Publisher):
    """A publisher that counts what it sends (``count``).

    The recorder checks its file against these counts. ``tap``: a recorder in
    this process that takes every message as published, ``tap(msg, k)``
    (``k``: the step its publisher stamped it with, None if not said),
    without a DDS delivery (``fes-sim run --single-process``,
    :func:`fes_sim.ros.single_process.connect_taps`).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.count = 0
        self.tap: Optional[Callable[[Any, Optional[int]], None]] = None

    def publish(self, msg: Any, k: Optional[int] = None) -> None:
        """Publish ``msg``; ``k``: the step it is stamped with (for the tap), if known."""
        super().publish(msg)
        self.count += 1
        if self.tap is not None:
            self.tap(msg, k)


def done_report(published: 'dict[str, int]') -> str:
    """Return the ``message`` of a DONE acknowledgement: messages published per topic (JSON)."""
    return json.dumps({'published': published}, sort_keys=True)


def done_ack(frame_id: str, epoch: int, step: int, sec: int, nanosec: int,
             published: 'dict[str, int]') -> StepAck:
    """Return a typed DONE acknowledgement stamped (sec, nanosec), with ``published`` counts.

    For the nodes that end a run without being participants (the coordinator,
    the example controller).
    """
    ack = StepAck(epoch=epoch, step=step, kind=StepAck.DONE, message=done_report(published))
    ack.header.frame_id = frame_id
    ack.header.stamp.sec, ack.header.stamp.nanosec = sec, nanosec
    return ack


def parse_done_report(message: str) -> Optional[dict[str, int]]:
    """Topic -> messages published, from a DONE acknowledgement (None if it has none)."""
    try:
        data = json.loads(message)
        return {str(k): int(v) for k, v in data['published'].items()}
    except (ValueError, TypeError, KeyError, AttributeError):
        return None


class Participant(RunNode):
    """A node that takes part in the lockstep protocol (docs/cosimulation.md).

    Subclasses set ``self.core`` (a :class:`fes_sim.sim.lockstep.cores.ParticipantCore`),
    implement :meth:`publish_output` (the output stamped t_k) and call
    :meth:`inputs_changed` after buffering an input.

    Their outputs go out on :meth:`create_counted_publisher`'s publishers; the
    DONE acknowledgement carries their counts (:func:`done_report`), without the
    repeats of the initial output sent while waiting for the first permit.
    """

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.core: 'ParticipantCore' = None
        self.step_time: Optional[StepTime] = None
        self._epoch = 0
        self._permit = 0
        self._acked = 0
        self._last_ack_wall = 0.0
        self._failed = False
        self._done_requested = False
        self._counting: list[CountingPublisher] = []
        self._repeats: dict[str, int] = {}
        self._ack_pub = self.create_publisher(StepAck, TOPIC_ACK, CONTROL_QOS)
        self._ack_bytes = stamped_layout(STEP_ACK_FIELDS, self.get_name())   # message ''
        self._permit_sub = control_subscription(self, StepPermit, TOPIC_PERMIT, self._on_permit)
        self._resend_timer = self.create_timer(START_RESEND_S, self._on_resend_timer)

    # -- to implement
    def publish_output(self) -> None:
        raise NotImplementedError

    def create_counted_publisher(self, msg_type: Any, topic: str, qos: Any) -> 'CountingPublisher':
        """Create a publisher whose messages count in :attr:`published_counts` (DONE)."""
        publisher = self.create_publisher(msg_type, topic, qos, publisher_class=CountingPublisher)
        self._counting.append(publisher)
        return publisher

    @property
    def counting_publishers(self) -> 'tuple[CountingPublisher, ...]':
        """The publishers made by :meth:`create_counted_publisher`."""
        return tuple(self._counting)

    @property
    def published_counts(self) -> dict[str, int]:
        """Topic (resolved name) -> messages published, repeats of the t_0 output excluded."""
        counts: dict[str, int] = {}
        for publisher in self._counting:
            name = publisher.topic_name
            counts[name] = counts.get(name, 0) + publisher.count
        return {name: n - self._repeats.get(name, 0) for name, n in counts.items()}

    # -- protocol
    def start(self) -> None:
        """Publish the initial output (call at the end of the subclass __init__)."""
        self.publish_output()
        self._send_ready()

    def publish_stamped(self, publisher: CountingPublisher, layout: NamedArraysLayout) -> None:
        """Publish the output stamped t_k: the bytes of its ``layout``, already filled in.

        ``layout`` comes from :class:`fes_sim.ros.fast_io.FastIO`; ``publisher``
        from :meth:`create_counted_publisher` (it tells a tap the step).
        """
        k = self.core.k
        publisher.publish(layout.stamped(*self.step_time.stamp(k)), k)

    def send_ack(self, kind: int, k: int, message: str = '') -> None:
        sec, nanosec = self.step_time.stamp(k)
        self._ack_pub.publish(
            self._ack_bytes.pack((sec, nanosec, self._epoch, k, kind)) if not message else
            encode_stamped(STEP_ACK_FIELDS, self.get_name(), sec, nanosec,
                           (self._epoch, k, kind, message)))
        self._last_ack_wall = wall_time()

    def _send_ready(self, report_waiting: bool = False) -> None:
        if self.core.k != 0 or self._permit != 0 or self._failed:
            return
        try:
            ready = self.core.ready_to_start()
        except ValueError as err:
            self.fail(f'inputs at t = 0: {err}')
            return
        if ready and self.subscriptions_matched():
            self.send_ack(StepAck.READY, 0)
        elif report_waiting:
            # Up but not ready: the coordinator names what the run waits for.
            self.send_ack(StepAck.WAITING, 0, '; '.join(self.waiting_for(ready)))

    def waiting_for(self, inputs_ready: bool) -> list[str]:
        """List what this participant waits for at t_0, in words.

        For example ``publisher 'my_controller' on /fes/stimulation``;
        inputs_ready: its inputs stamped t_0 are in.
        """
        missing = [] if inputs_ready else (
            self.core.missing_inputs() or ['its inputs stamped t = 0'])
        if not self.subscriptions_matched():
            missing.append('its subscriptions to match every publisher of the run')
        return missing

    def subscriptions_matched(self) -> bool:
        """Whether the subscriptions that must not miss a message are matched (READY waits).

        Participants whose inputs all gate their steps need nothing here; the
        recorder also takes topics that do not (:class:`fes_sim.ros.nodes.recorder.RecorderNode`).
        """
        return True

    def _on_resend_timer(self) -> None:
        if self.core.k == 0 and self._permit == 0 and not self.finished and not self._failed:
            before = [p.count for p in self._counting]
            self.publish_output()
            for publisher, count in zip(self._counting, before):
                if publisher.count > count:
                    self._repeats[publisher.topic_name] = \
                        self._repeats.get(publisher.topic_name, 0) + publisher.count - count
            self._send_ready(report_waiting=True)
        elif self._permit > 0 and not self.finished and not self._failed and \
                wall_time() - self._last_ack_wall >= HEARTBEAT_S:
            self.send_ack(StepAck.PROGRESS, self._acked)

    def _reset(self, epoch: int) -> None:
        self._epoch = epoch
        self._permit = 0
        self._acked = 0
        self._failed = False
        self.core.reset()
        self.get_logger().info(f'reset to t = 0 (run {epoch})')
        self.start()

    def _on_permit(self, msg: Stamped) -> None:
        if msg.epoch < self._epoch:
            return
        if msg.command == StepPermit.DONE:
            if not self.finished and not self._done_requested:
                self._done_requested = True
                if not self.on_done():
                    self.finish_done()
            return
        if msg.epoch > self._epoch or msg.command == StepPermit.RESET:
            if msg.epoch > self._epoch:
                self._reset(msg.epoch)
            if msg.command == StepPermit.RESET:
                return
        if msg.step > self._permit:
            self._permit = msg.step
            self._advance()

    def inputs_changed(self) -> None:
        """Call after buffering an input: sends readiness at t_0, steps when it can."""
        if self._permit == 0:
            self._send_ready()
        else:
            self._advance()

    def _advance(self) -> None:
        core = self.core
        try:
            while core.k < self._permit and not self._failed and core.ready():
                self.advance_core()
                self.after_step()
                if self.output_due():
                    self.publish_output()
        except ValueError as err:
            self.fail(f'step from t = {core.k * self.step_time.dt:.6g} s: {err}')
            return
        k = core.k
        if k > self._acked and (k - self._acked >= PROGRESS_EVERY or k >= self._permit):
            self._acked = k
            self.send_ack(StepAck.PROGRESS, k)

    def advance_core(self) -> None:
        """One core step (a hook: the stimulator skips the steps that publish nothing)."""
        self.core.advance()

    def after_step(self) -> None:
        """Act after each core step, before its output is published (a hook)."""

    def on_done(self) -> bool:
        """Act when the coordinator ends the run, before this node acknowledges it (a hook).

        Return True to acknowledge later, by calling :meth:`finish_done`.
        """
        return False

    def finish_done(self) -> None:
        """Acknowledge the end of the run (with the published counts) and finish."""
        if self.finished:
            return
        # Messages no step waited for (/tf, diagnostics) may still be in flight:
        # an exit now would lose them from the recording (it counts them).
        deadline = wall_time() + FLUSH_WAIT_S
        for publisher in self._counting:
            publisher.wait_for_all_acked(Duration(seconds=max(0.0, deadline - wall_time())))
        self.send_ack(StepAck.DONE, self.core.k, done_report(self.published_counts))
        self._ack_pub.wait_for_all_acked(Duration(seconds=1.0))
        self.finished = True

    def output_due(self) -> bool:
        """Whether the output of the step just made is published (default: always)."""
        return True

    @property
    def permit(self) -> int:
        """Step up to which the coordinator lets this participant advance."""
        return self._permit

    def fail(self, message: str) -> None:
        """Report a failure to the coordinator once, and hold."""
        if self._failed:
            return
        self._failed = True
        self.get_logger().error(message)
        self.send_ack(StepAck.ERROR, self.core.k, message)


# The control messages go out and come in as CDR bytes (fes_sim.wire.messages.stamped_layout,
# decode_stamped): the decoded message has frame_id, sec, nanosec and its fields.
_CONTROL_FIELDS = {StepAck: STEP_ACK_FIELDS, StepPermit: STEP_PERMIT_FIELDS}


def control_subscription(node: Node, kind: Any, topic: str, callback: Any) -> Any:
    """Subscribe ``callback(Stamped)`` to StepAck or StepPermit ``kind`` on ``topic``."""
    fields = _CONTROL_FIELDS[kind]

    def on_data(data: bytes) -> None:
        try:
            msg = decode_stamped(fields, data)
        except ValueError as err:
            node.get_logger().warning(f'{topic}: message dropped: {err}',
                                      throttle_duration_sec=5.0)
            return
        callback(msg)
    return node.create_subscription(kind, topic, on_data, CONTROL_QOS, raw=True)
