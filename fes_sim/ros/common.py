"""What every fes_sim node shares: topic names, QoS, parameters, the participant protocol.

Topic names are relative (a namespace moves the whole simulation), except
``/clock``, which ``use_sim_time`` nodes read under that absolute name.
"""

import json
import os
from pathlib import Path
import signal
import sys
import time
from typing import Any, Optional, Sequence

from fes_sim_msgs.msg import MuscleStates, StepAck, StepPermit
import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from fes_sim.ros.dds import apply_localhost_defaults
from fes_sim.ros.run_plan import load_scenario
from fes_sim.scenario import Scenario
from fes_sim.sim.lockstep.step_time import DEFAULT_WINDOW, StepTime
from fes_sim.wire.cdr import (decode_stamped, encode_stamped, header_of_cdr, Layout, Stamped,
                              StampedTemplate, STEP_ACK_FIELDS, STEP_PERMIT_FIELDS)
from fes_sim.wire.fields import JOINT_SIGNALS, MUSCLE_SIGNALS, STIMULATION_SIGNALS

TOPIC_JOINT_STATES = 'joint_states'
TOPIC_MUSCLE_STATES = 'fes/muscle_states'
TOPIC_STIMULATION = 'fes/stimulation'
TOPIC_PERMIT = 'fes/permit'
TOPIC_ACK = 'fes/ack'
TOPIC_CLOCK = '/clock'
TOPIC_DIAGNOSTICS = 'diagnostics'
TOPIC_RUN_STATE = 'fes/run_state'
TOPIC_ROBOT_DESCRIPTION = 'robot_description'
# tf's topics are absolute by convention (tf2_ros): viewers look for them there.
TOPIC_TF = '/tf'
TOPIC_TF_STATIC = '/tf_static'

# The float64[] fields of fes_sim_msgs/MuscleStates, in message order.
MUSCLE_FIELDS = MUSCLE_SIGNALS
# The float64[] fields of sensor_msgs/JointState, in message order.
JOINT_FIELDS = JOINT_SIGNALS
# The float64[] fields of fes_sim_msgs/Stimulation (after string[] channel), in message order.
STIMULATION_FIELDS = STIMULATION_SIGNALS

# Lockstep data: reliable, and deep enough to hold every message in flight
# (at most the coordinator's window plus a few steps; window <= MAX_WINDOW).
MAX_WINDOW = DEFAULT_WINDOW
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2 * MAX_WINDOW,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The run's state: a node that joins late gets the latest states (transient local);
# deeper than one, so that a quick succession (starting, running) reaches every
# matched subscriber whole.
RUN_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /tf gates no step, so nothing holds the run until a subscriber has matched it:
# transient local lets a subscription the body's writer matched late (discovery
# is not symmetric) still get the last LOCKSTEP_QOS.depth transforms. tf2 and
# viewers subscribe volatile, which a transient-local publisher serves too.
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_QOS.depth,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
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


def declare(node: Node, name: str, default: Any, description: str, *,
            read_only: bool = True, minimum: Optional[float] = None,
            maximum: Optional[float] = None) -> Any:
    """Declare a parameter with a descriptor (range for numbers) and return its value.

    A float parameter also takes an integer (``--set body.tf_rate=10``), read
    as a float. ValueError names the parameter if the value has the wrong type
    or is out of range.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if isinstance(default, bool):
        pass
    elif isinstance(default, int) and (minimum is not None or maximum is not None):
        descriptor.integer_range = [IntegerRange(
            from_value=int(minimum if minimum is not None else -2**63),
            to_value=int(maximum if maximum is not None else 2**63 - 1), step=0)]
    elif isinstance(default, float):
        descriptor.dynamic_typing = True
        if minimum is not None or maximum is not None:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(minimum if minimum is not None else -1e308),
                to_value=float(maximum if maximum is not None else 1e308), step=0.0)]
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterTypeException, InvalidParameterValueException) as err:
        raise ValueError(f'parameter {name}: {err}') from None
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'parameter {name}: expected a number, got {value!r}')
        value = float(value)
        if minimum is not None and value < minimum:
            raise ValueError(f'parameter {name}: {value!r} is below the minimum {minimum!r}')
        if maximum is not None and value > maximum:
            raise ValueError(f'parameter {name}: {value!r} is above the maximum {maximum!r}')
    return value


def declare_strings(node: Node, name: str, default: Sequence[str], description: str) -> list[str]:
    """Declare a string-array parameter; an empty list (typed BYTE_ARRAY by rcl) reads as []."""
    descriptor = ParameterDescriptor(description=description, read_only=True,
                                     dynamic_typing=True)
    value = node.declare_parameter(name, list(default) or [''], descriptor).value
    if value is None or isinstance(value, (bytes, bytearray)):
        return []
    if isinstance(value, str):
        value = [value]
    values = [str(v) for v in value]
    if not all(values) and len(values) > 1:
        raise ValueError(f'parameter {name}: empty name in {values}')
    return [v for v in values if v]


def declare_scenario(node: Node) -> Scenario:
    """The ``scenario`` parameter every node takes, loaded and validated."""
    spec = declare(node, 'scenario', '', 'Scenario: path to a scenario YAML file, or the YAML '
                   'text itself (read at start).')
    return load_scenario(spec)


def fixed_layout(msg_type: Any, frame_id: str, names: Sequence[str],
                 fields: Sequence[tuple[str, int]], names_field: str = 'name'
                 ) -> Optional[Layout]:
    """A verified :class:`fes_sim.wire.cdr.Layout` for messages of ``msg_type``, or None.

    msg_type has ``header``, the string[] ``names_field`` and the float64[]
    ``fields``; the layout is checked against rclpy's own serializer with
    distinct values.
    """
    layout = Layout(frame_id, names, fields)
    msg = msg_type()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345678
    setattr(msg, names_field, list(names))
    values = {}
    for i, (field, n) in enumerate(fields):
        values[field] = [float(i * 1000 + j) + 0.5 for j in range(n)]
        setattr(msg, field, values[field])
    if layout.verify(serialize_message(msg), values, (12, 345678)) is not None:
        return None
    return layout


_FORCE = ('force',)


class LayoutReader:
    """Serialized messages ``Header header, string[] <names>, float64[] <fields>...``, read
    in place once the layout of their sender and names is known.

    The first message of each (sender, names) is deserialized; if all its arrays
    have one entry per name, its layout is learnt (:func:`fixed_layout`, at most
    MAX_LAYOUTS of them) and later messages that match it byte for byte are read
    without conversion. Returns arrays as they are: checking them is the caller's.
    """

    MAX_LAYOUTS = 16

    def __init__(self, msg_type: Any, names_field: str, fields: Sequence[str],
                 read_fields: Sequence[str]) -> None:
        self._type = msg_type
        self._names_field = names_field
        self._fields = tuple(fields)
        self._read_fields = tuple(read_fields)
        self._layouts: dict[tuple[str, tuple[str, ...]], Optional[Layout]] = {}

    def read(self, data: bytes) -> tuple[str, int, int, tuple[str, ...], Sequence[np.ndarray]]:
        """(frame_id, sec, nanosec, names, the arrays of ``read_fields``) of one message.

        ValueError if the bytes are not such a message.
        """
        # A known layout's bytes include the frame_id and the names: a match names both.
        for layout in self._layouts.values():
            read = layout.read_stamped(data, self._read_fields) if layout is not None else None
            if read is not None:
                return layout.frame_id, read[0], read[1], layout.names, read[2]
        sec, nanosec, source = header_of_cdr(data)
        try:
            msg = deserialize_message(data, self._type)
        except Exception as err:  # noqa: B902 (malformed bytes: whatever the deserializer raises)
            raise ValueError(f'cannot deserialize: {err}') from None
        names = tuple(getattr(msg, self._names_field))
        key = (source, names)
        if key not in self._layouts and len(self._layouts) < self.MAX_LAYOUTS and \
                all(len(getattr(msg, f)) == len(names) for f in self._fields):
            self._layouts[key] = fixed_layout(self._type, source, names,
                                              [(f, len(names)) for f in self._fields],
                                              self._names_field)
        return source, sec, nanosec, names, [np.frombuffer(getattr(msg, f), dtype=np.float64)
                                             for f in self._read_fields]


class MuscleStatesReader:
    """Names and forces of serialized MuscleStates.

    Read in place once a sender's layout is known.
    """

    def __init__(self) -> None:
        self._reader = LayoutReader(MuscleStates, 'name', MUSCLE_FIELDS, _FORCE)

    def read(self, data: bytes) -> tuple[str, int, int, Sequence[str], np.ndarray]:
        """(frame_id, sec, nanosec, names, force N) of one message; ValueError if malformed."""
        try:
            source, sec, nanosec, names, (force,) = self._reader.read(data)
        except ValueError as err:
            raise ValueError(f'muscle states from {_sender(data)!r}: {err}') from None
        if len(force) != len(names):
            raise ValueError(f'muscle states from {source!r}: {len(names)} names but '
                             f'{len(force)} forces')
        return source, sec, nanosec, names, force


def _sender(data: bytes) -> str:
    """The frame_id of a serialized stamped message, '?' if unreadable."""
    try:
        return header_of_cdr(data)[2]
    except ValueError:
        return '?'


# How often a node's spin loop checks whether its run is over or a SIGTERM came (s, wall).
FINISH_CHECK_S = 0.025


def spin_until_finished(executor: Executor, nodes: Sequence[Any]) -> None:
    """Spin until one of ``nodes`` sets ``finished`` (the coordinator) or every one has.

    The callbacks run in the executor's own loop (spin_until_future_complete),
    not one spin_once per message from Python; a wall timer on the first node
    ends the loop once the run is over or a SIGTERM came (within
    FINISH_CHECK_S), and the loop also returns every 0.1 s (the EventsExecutor's
    spin() does not return on SIGINT or SIGTERM in this rclpy). SIGTERM (how
    ``fes-sim run`` stops its nodes) raises ExternalShutdownException here,
    between callbacks, with the context still valid: rclpy's own handler would
    shut the context down under a running callback, whose next publish then
    fails ("publisher's context is invalid"). The handler only takes note
    (:func:`_request_stop`): an exception raised in a signal handler while
    rclpy's C++ code runs Python aborts the process.
    """
    context = executor.context
    previous = signal.signal(signal.SIGTERM, _request_stop)
    try:
        try:
            spin_until(executor, nodes[0], lambda: bool(_stop_requested) or all(
                getattr(n, 'finished', False) for n in nodes))
        except RuntimeError:
            if context.ok():
                raise
            raise ExternalShutdownException() from None
    finally:
        if previous is not _request_stop:
            signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
    if _stop_requested:
        raise ExternalShutdownException()


def spin_until(executor: Executor, node: Node, done: Any) -> None:
    """Run ``executor``'s callbacks in its own loop until ``done()`` is true.

    A wall timer on ``node`` checks ``done()`` every FINISH_CHECK_S and ends
    spin_until_future_complete; the loop also returns to Python every 0.1 s
    (signals are taken there) and ends when the context does.
    """
    from rclpy.task import Future
    context = executor.context
    over = Future()

    def check() -> None:
        if done() and not over.done():
            over.set_result(True)
    timer = node.create_timer(FINISH_CHECK_S, check)
    try:
        while context.ok() and not done():
            executor.spin_until_future_complete(over, timeout_sec=0.1)
    finally:
        if context.ok():
            node.destroy_timer(timer)


# SIGTERMs received by this process (see spin_until_finished and init_ros).
_stop_requested: list[int] = []


def _request_stop(signum: int, frame: Any) -> None:
    _stop_requested.append(signum)


def exit_process(code: int) -> None:
    """End a node process with ``code`` once its main() has cleaned up (``python -m``).

    Skips the interpreter's teardown of numba, Pinocchio and scipy, which takes
    up to a second on these machines, so that a run that stops ends in time.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


class CountingPublisher(Publisher):
    """A publisher that counts what it sends (``count``): the recorder checks its file
    against these counts."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.count = 0

    def publish(self, msg: Any) -> None:
        super().publish(msg)
        self.count += 1


def done_report(published: 'dict[str, int]') -> str:
    """The ``message`` of a DONE acknowledgement: messages published per topic (JSON)."""
    return json.dumps({'published': published}, sort_keys=True)


def parse_done_report(message: str) -> Optional[dict[str, int]]:
    """Topic -> messages published, from a DONE acknowledgement (None if it has none)."""
    try:
        data = json.loads(message)
        return {str(k): int(v) for k, v in data['published'].items()}
    except (ValueError, TypeError, KeyError, AttributeError):
        return None


class Participant(Node):
    """A node that takes part in the lockstep protocol (docs/cosimulation.md).

    Subclasses set ``self.core`` (with ``k``, ``ready()``, ``advance()``,
    ``reset()``), implement :meth:`publish_output` (the output stamped t_k)
    and call :meth:`inputs_changed` after buffering an input.

    Every publisher a participant creates counts its messages; the DONE
    acknowledgement carries the counts (:func:`done_report`), without the
    repeats of the initial output sent while waiting for the first permit.
    """

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.finished = False
        self.exit_code = 0
        self.core: Any = None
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
        self._ack_bytes = StampedTemplate(STEP_ACK_FIELDS, self.get_name())   # message ''
        self._permit_sub = control_subscription(self, StepPermit, TOPIC_PERMIT, self._on_permit)
        self._resend_timer = self.create_timer(START_RESEND_S, self._on_resend_timer)

    # -- to implement
    def publish_output(self) -> None:
        raise NotImplementedError

    def create_publisher(self, *args: Any, **kwargs: Any) -> Publisher:
        # Node.__init__'s own publishers (parameter events) come before the counting.
        counting = self.__dict__.get('_counting')
        if counting is None:
            return super().create_publisher(*args, **kwargs)
        kwargs.setdefault('publisher_class', CountingPublisher)
        publisher = super().create_publisher(*args, **kwargs)
        if isinstance(publisher, CountingPublisher):
            counting.append(publisher)
        return publisher

    @property
    def published_counts(self) -> dict[str, int]:
        """Topic (resolved name) -> messages published, repeats of the t_0 output excluded."""
        counts: dict[str, int] = {}
        for publisher in self._counting:
            if publisher is not self._ack_pub:
                name = publisher.topic_name
                counts[name] = counts.get(name, 0) + publisher.count
        return {name: n - self._repeats.get(name, 0) for name, n in counts.items()}

    # -- protocol
    def start(self) -> None:
        """Publish the initial output (call at the end of the subclass __init__)."""
        self.publish_output()
        self._send_ready()

    def stamp(self, header: Any, k: int) -> None:
        header.stamp.sec, header.stamp.nanosec = self.step_time.stamp(k)

    def publish_stamped(self, publisher: Publisher, layout: Optional[Layout], msg: Any) -> None:
        """Publish the output stamped t_k: the bytes of its verified fixed ``layout``
        (:func:`fixed_layout`, already filled in), else the message object ``msg``."""
        if layout is not None:
            publisher.publish(layout.stamped(*self.step_time.stamp(self.core.k)))
        else:
            self.stamp(msg.header, self.core.k)
            publisher.publish(msg)

    def send_ack(self, kind: int, k: int, message: str = '') -> None:
        sec, nanosec = self.step_time.stamp(k)
        self._ack_pub.publish(
            self._ack_bytes.pack(sec, nanosec, (self._epoch, k, kind)) if not message else
            encode_stamped(STEP_ACK_FIELDS, self.get_name(), sec, nanosec,
                           (self._epoch, k, kind, message)))
        self._last_ack_wall = wall_time()

    def _send_ready(self, report_waiting: bool = False) -> None:
        if self.core.k != 0 or self._permit != 0 or self._failed:
            return
        try:
            ready = getattr(self.core, 'ready_to_start', self.core.ready)()
        except ValueError as err:
            self.fail(f'inputs at t = 0: {err}')
            return
        if ready and self.subscriptions_matched():
            self.send_ack(StepAck.READY, 0)
        elif report_waiting:
            # Up but not ready: the coordinator names what the run waits for.
            self.send_ack(StepAck.WAITING, 0, '; '.join(self.waiting_for(ready)))

    def waiting_for(self, inputs_ready: bool) -> list[str]:
        """What this participant waits for at t_0, in words (``publisher 'my_controller'
        on /fes/stimulation``); inputs_ready: its inputs stamped t_0 are in."""
        missing = [] if inputs_ready else (
            getattr(self.core, 'missing_inputs', list)() or ['its inputs stamped t = 0'])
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
        """Hook after each core step, before its output is published."""

    def on_done(self) -> bool:
        """Hook when the coordinator ends the run, before this node acknowledges it.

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
            if publisher is not self._ack_pub:
                publisher.wait_for_all_acked(
                    Duration(seconds=max(0.0, deadline - wall_time())))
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


# The control messages go out and come in as CDR bytes (fes_sim.wire.cdr.encode_stamped,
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


def wait_until_matched(publisher: Publisher, node: Node, timeout_s: float) -> bool:
    """Wait (sleeping, at most ``timeout_s`` wall) until ``publisher`` has matched every
    subscription of its topic that ``node``'s graph shows; whether it has."""
    deadline = wall_time() + timeout_s
    while publisher.get_subscription_count() < node.count_subscribers(publisher.topic_name):
        if wall_time() >= deadline:
            return False
        time.sleep(0.005)
    return True


def wall_time() -> float:
    """Wall clock for pacing and timeouts (s, monotonic)."""
    return time.monotonic()


def init_ros(args: 'list[str] | None', name: str) -> None:
    """rclpy.init(args) with fes_sim's loopback-only DDS defaults first (fes_sim.ros.dds)."""
    import rclpy
    try:
        apply_localhost_defaults()
    except ValueError as err:
        print(f'{name}: error: {err}', file=sys.stderr)
        raise SystemExit(2) from None
    rclpy.init(args=args)
    # A SIGTERM while the node is being built is taken when it spins
    # (spin_until_finished): rclpy's own handler would shut the context down
    # under the node's __init__, whose next rcl call then fails with a traceback.
    signal.signal(signal.SIGTERM, _request_stop)


def describe_unexpected(err: BaseException) -> str:
    """One line for an exception nothing expected: its type, its message and where it
    was raised (the innermost frame outside the installed packages: fes_sim's own code)."""
    installed = tuple({os.path.join(p, '') for p in (sys.prefix, sys.base_prefix)})
    where = None
    tb = err.__traceback__
    while tb is not None:
        code = tb.tb_frame.f_code
        if where is None or not code.co_filename.startswith(installed):
            parts = Path(code.co_filename).parts
            package = [i for i, part in enumerate(parts) if part == 'fes_sim']
            shown = os.sep.join(parts[package[-1]:]) if package else code.co_filename
            where = f'{shown}:{tb.tb_lineno} in {code.co_name}'
        tb = tb.tb_next
    message = ' '.join(str(err).split())
    return (f'unexpected {type(err).__name__}' + (f': {message}' if message else '')
            + (f' ({where})' if where else ''))


def run_node(factory: Any, name: str, args: 'list[str] | None', *,
             errors: tuple = (ValueError,), interrupted_code: Optional[int] = None) -> int:
    """A node's main(): ROS up (fes_sim's DDS defaults), spin until finished, clean up.

    factory() builds the node; ``errors`` it raises for bad parameters end the
    process with exit code 2 and one line naming the node. Any other exception,
    while building or spinning, is a bug: one line naming the node, the
    exception and where it was raised (:func:`describe_unexpected`), exit code
    1, never a traceback. Ctrl-C or SIGTERM ends it quietly with
    ``interrupted_code`` (default: the node's own exit code). Returns the exit
    code.
    """
    from rclpy.experimental import EventsExecutor
    init_ros(args, name)
    node = None
    executor = None
    try:
        try:
            node = factory()
        except errors as err:
            print(f'{name}: error: {err}', file=sys.stderr)
            return 2
        executor = EventsExecutor()
        executor.add_node(node)
        spin_until_finished(executor, [node])
    except (KeyboardInterrupt, ExternalShutdownException):
        if interrupted_code is not None:
            return interrupted_code
    except Exception as err:  # noqa: B902 (a bug in the node: reported in one line)
        print(f'{name}: error: {describe_unexpected(err)}', file=sys.stderr)
        return 1
    finally:
        clean_up(executor, [node] if node is not None else [])
    return node.exit_code if node is not None else 1


# The end of a process's ROS (clean_up) that takes longer than this (s, wall) is cut
# short: Fast DDS can busy-wait in destroy_participant for good (holding the GIL,
# so that no Python code, signal handler or SIGTERM can end it).
CLEANUP_TIMEOUT_S = 5.0


def clean_up(executor: Optional[Executor], nodes: Sequence[Node],
             context: Any = None) -> None:
    """Shut ``executor`` down (its callbacks detached first), destroy ``nodes``, shut the
    context down. Should that hang, a native watchdog (faulthandler) prints every
    thread's stack and ends the process with exit code 1 after CLEANUP_TIMEOUT_S."""
    import faulthandler
    import rclpy
    faulthandler.dump_traceback_later(CLEANUP_TIMEOUT_S, exit=True)
    try:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    finally:
        faulthandler.cancel_dump_traceback_later()
