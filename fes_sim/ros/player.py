"""Replay a recording over ROS 2: what ``fes-sim play`` (:mod:`fes_sim.cli.play`) runs.

The recorded topics are published again as the CDR bytes they were recorded
with (rclpy publishers of the recorded type, ``publish(bytes)``), so
subscribers receive exactly what the run sent, paced at R times the recorded
log time against the wall clock (1 real time, 0 as fast as possible).
``/clock`` (``rosgraph_msgs/msg/Clock``) carries the recorded log times (the
simulated time when the recorder ran on sim time): one tick before the first
message of each log time, so a ``use_sim_time`` node sees the time of a
message before the message itself. A recorded ``/clock`` topic is not
republished as such; its log times become ticks (also with ``--topics``).
With ``--loop`` each pass starts again at the first message, and /clock jumps
back to it.

Each topic is offered with the QoS its recording offered, adapted as
``ros2 bag play`` does (:mod:`fes_sim.recording.replay_plan` says how). At
rate 0 the player is flow controlled: a publisher that has sent as many
messages as its depth (or IN_FLIGHT_BYTES) waits until its reliable
subscribers acknowledge them, and the replay ends once they have
acknowledged everything, so it never overwrites what a subscriber has not
received.

The plan (topics, QoS, the schedule, the pacing loop) is pure and lives in
:mod:`fes_sim.recording.replay_plan`; here is :class:`Player` (its own rclpy
node, publishers only, no executor), :func:`ros_replay` (a Player in an rclpy
context of its own) and :func:`stop_on_signals`.

Before the first message the player waits (at most ``--wait-timeout``) until
``--wait-subscribers`` nodes (default 1) subscribe to what it plays and
every subscription the graph shows is matched by its publishers (any node:
a subscription counts when its QoS is one these publishers can serve), so that a
subscriber running before ``play`` starts receives every message: DDS
discovery takes a moment (on a loaded 2-core machine more than a second),
and a volatile subscription matched late never gets what went out before.

"""

import signal
import sys
import threading
import time
from typing import Any, Callable, Iterator, Optional

from fes_sim.recording.live_server import LiveServer
from fes_sim.recording.reader import Recording
from fes_sim.recording.replay_plan import (ACK_POLL_S, CLOCK_TOPIC, Event, EventKind,
                                           FLOW_HEARTBEAT_S, FLUSH_TIMEOUT_S, IN_FLIGHT_BYTES,
                                           NODE_NAME, play, PLAYER_CLOCK_QOS, progress_line,
                                           ReplayPlan, ReplayStats, schedule, SETTLE_S,
                                           StopFlag)
from fes_sim.recording.schema import QosProfile
from fes_sim.ros.dds import writer_heartbeats
from fes_sim.wire.messages import clock_layout


# -- node ------------------------------------------------------------------


def rclpy_qos(profile: QosProfile) -> Any:
    """Convert a :class:`QosProfile` to rclpy's (reliability, durability, history, depth)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if profile.history == 'keep_all'
        else HistoryPolicy.KEEP_LAST,
        depth=max(profile.depth, 1),
        reliability=ReliabilityPolicy.RELIABLE if profile.reliability == 'reliable'
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if profile.durability == 'transient_local'
        else DurabilityPolicy.VOLATILE)


def offered_qos(publisher: Any) -> Any:
    """Return ``publisher``'s QoS as ``qos_check_compatible`` needs it.

    Deadline, lifespan and liveliness lease infinite and liveliness automatic,
    given explicitly (what the rmw's defaults mean on the wire): for a default
    (unspecified) deadline ``qos_check_compatible`` reports every subscription
    as incompatible. Only for the check: the publishers keep the rmw defaults.
    """
    from rclpy.duration import Infinite
    from rclpy.qos import LivelinessPolicy, QoSProfile
    qos = publisher.qos_profile
    return QoSProfile(history=qos.history, depth=qos.depth, reliability=qos.reliability,
                      durability=qos.durability, deadline=Infinite, lifespan=Infinite,
                      liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=Infinite)


class Player:
    """The ROS side of a replay: one publisher per topic of ``plan``, and /clock.

    Publishers only: the node is never spun. context: an rclpy Context
    already initialised (default: the global one). live: a server that gets
    every message and tick too (``fes-sim play --live``), its topics added.
    """

    def __init__(self, plan: ReplayPlan, context: Any = None,
                 node_name: str = NODE_NAME, live: Optional[LiveServer] = None) -> None:
        import rclpy
        from rosgraph_msgs.msg import Clock
        self.plan = plan
        self._live = live
        self._clock_bytes = clock_layout()
        self._node = rclpy.create_node(node_name, context=context,
                                       start_parameter_services=False)
        self._topic_pubs = {}
        try:
            for topic in plan.topics:
                self._topic_pubs[topic.name] = self._node.create_publisher(
                    topic.message_class, topic.name, rclpy_qos(topic.qos))
            self._clock_pub = self._node.create_publisher(Clock, CLOCK_TOPIC,
                                                          rclpy_qos(plan.clock_qos))
        except BaseException:
            self._node.destroy_node()
            raise
        self._clock = Clock()

    @property
    def node(self) -> Any:
        return self._node

    @property
    def publishers(self) -> dict:
        """Topic name -> rclpy Publisher, /clock included."""
        return {**self._topic_pubs, CLOCK_TOPIC: self._clock_pub}

    def publish(self, event: Event) -> None:
        """Publish one :class:`Event`: a /clock tick or the recorded bytes."""
        if event.kind is EventKind.CLOCK:
            sec, nanosec = divmod(event.log_time_ns, 1_000_000_000)
            self._clock.clock.sec, self._clock.clock.nanosec = sec, nanosec
            self._clock_pub.publish(self._clock)
            if self._live is not None:
                self._live.log(CLOCK_TOPIC, self._clock_bytes.pack((sec, nanosec)),
                               event.log_time_ns)
        else:
            self._topic_pubs[event.topic].publish(event.payload)
            if self._live is not None:
                self._live.log(event.topic, event.payload, event.log_time_ns)

    def matched_subscribers(self) -> Optional[int]:
        """Return the subscriber nodes of the played topics once all their subscriptions match.

        That is every subscription of theirs the graph shows, of any node,
        with a QoS these publishers can serve; None while one is not matched.
        """
        from rclpy.qos import qos_check_compatible, QoSCompatibility
        nodes = set()
        for topic, publisher in self.publishers.items():
            infos = [info for info in self._node.get_subscriptions_info_by_topic(topic)
                     if qos_check_compatible(offered_qos(publisher), info.qos_profile)[0]
                     != QoSCompatibility.ERROR]
            if publisher.get_subscription_count() < len(infos):
                return None
            nodes.update((info.node_namespace, info.node_name) for info in infos)
        return len(nodes)

    def wait_for_subscriber_nodes(self, count: int, timeout_s: float, stop: StopFlag) -> int:
        """Wait until ``count`` subscriber nodes are matched; return how many are.

        Matched on every topic they subscribe to (:meth:`matched_subscribers`,
        steady for SETTLE_S); at most ``timeout_s`` (wall s) or until ``stop``.
        """
        deadline = time.monotonic() + timeout_s
        steady_since = None
        while True:
            now = time.monotonic()
            matched = self.matched_subscribers()
            if matched is not None and matched >= count:
                steady_since = now if steady_since is None else steady_since
                if now - steady_since >= SETTLE_S:
                    return matched
            else:
                steady_since = None
            if now > deadline or stop.wait(0.01):
                return matched or 0

    def wait_for_subscribers(self, timeout_s: float, stop: Optional[StopFlag] = None) -> bool:
        """Wait until every publisher has a subscriber (or ``timeout_s`` wall s); return that."""
        deadline = time.monotonic() + timeout_s
        stop = stop or threading.Event()
        while not all(p.get_subscription_count() for p in self.publishers.values()):
            if time.monotonic() > deadline or stop.wait(0.01):
                return False
        return True

    def run(self, recording: Recording, stop: StopFlag, delay_s: float = 0.0,
            progress: Optional[Callable[[ReplayStats], None]] = None) -> ReplayStats:
        """Replay ``recording`` as planned; stops early when ``stop`` is set.

        Flow controlled (rate 0): returns once every reliable subscriber has
        acknowledged every message, or on ``stop``.
        """
        if delay_s > 0 and stop.wait(delay_s):
            return ReplayStats(stopped=True)
        plan = self.plan
        read = plan.read_topics

        def passes() -> Iterator[Event]:
            return schedule(recording.iter_raw_messages(read), plan.rate, plan.start_ns,
                            plan.tick_topics)
        stats = play(passes, self.sender(stop), stop, loop=plan.loop, progress=progress)
        if not stop.is_set():
            self.flush(None if plan.flow_controlled else FLUSH_TIMEOUT_S, stop)
        return stats

    def sender(self, stop: StopFlag) -> Callable[[Event], None]:
        """Return the function that publishes the events of a replay.

        Flow controlled: :meth:`publish`, after a wait for the acknowledgements
        of the subscribers when the publisher has sent as many messages as its
        depth, or IN_FLIGHT_BYTES of payload, since they last acknowledged
        everything (the module docstring of :mod:`fes_sim.recording.replay_plan`).
        Otherwise :meth:`publish` itself.
        """
        if not self.plan.flow_controlled:
            return self.publish
        from rclpy.qos import ReliabilityPolicy
        windows = {}        # publisher -> [messages, bytes] since all was acknowledged
        for name, publisher in self.publishers.items():
            if publisher.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                windows[name] = [0, 0]

        def send(event: Event) -> None:
            topic = CLOCK_TOPIC if event.kind is EventKind.CLOCK else event.topic
            window = windows.get(topic)
            if window is not None:
                publisher = self.publishers[topic]
                if window[0] >= publisher.qos_profile.depth or window[1] >= IN_FLIGHT_BYTES:
                    # One more would overwrite what may not be acknowledged yet.
                    self._wait_acked(publisher, None, stop)
                    window[:] = [0, 0]
                window[0] += 1
                window[1] += len(event.payload)
            self.publish(event)
        return send

    def flush(self, timeout_s: Optional[float], stop: Optional[StopFlag] = None) -> bool:
        """Wait until reliable subscribers acknowledge all; return whether they did.

        timeout_s: longest wait (wall s) in all, None for no limit. Gives up
        when ``stop`` is set; a publisher whose subscribers are gone is passed
        over (nobody is left to acknowledge), the others are still waited for.
        """
        from rclpy.qos import ReliabilityPolicy
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        acked = True
        for publisher in self.publishers.values():
            if publisher.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                acked = self._wait_acked(publisher, deadline, stop) and acked
            if stop is not None and stop.is_set():
                return False
        return acked

    @staticmethod
    def _wait_acked(publisher: Any, deadline: Optional[float],
                    stop: Optional[StopFlag]) -> bool:
        """Wait until ``publisher``'s subscribers acknowledge all; return whether they did.

        deadline: monotonic time (s) to give up, None for none. Also gives up
        on ``stop``, or when the publisher has no subscriber left.
        """
        from rclpy.duration import Duration
        while True:
            left = ACK_POLL_S if deadline is None \
                else min(deadline - time.monotonic(), ACK_POLL_S)
            if publisher.wait_for_all_acked(Duration(seconds=max(left, 0.0))):
                return True
            if (deadline is not None and time.monotonic() >= deadline
                    or stop is not None and stop.is_set()
                    or not publisher.get_subscription_count()):
                return False

    def destroy(self) -> None:
        self._node.destroy_node()


# -- a replay in a context of its own ------------------------------------


def ros_replay(recording: Recording, plan: ReplayPlan, prog: str, delay_s: float,
               quiet: bool, stop: threading.Event, wait_subscribers: int = 0,
               wait_timeout_s: float = 0.0, live: Optional[LiveServer] = None) -> ReplayStats:
    """Run a :class:`Player` in a context of its own until done or ``stop`` is set.

    Flow controlled, its writers get short heartbeats (:func:`writer_heartbeats`).

    It first waits for ``wait_subscribers`` subscriber nodes (at most
    ``wait_timeout_s``, wall s; a warning under ``prog`` if fewer came), and
    with ``live`` for a Foxglove client to subscribe (as long at most), then
    ``delay_s``; progress reports go to stderr unless ``quiet``.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    context = rclpy.Context()
    player = None
    stats = ReplayStats(stopped=True)
    try:
        with writer_heartbeats(plan.flow_topics, FLOW_HEARTBEAT_S):
            rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
            player = Player(plan, context=context, live=live)
        if live is not None and not wait_for_client(live, wait_timeout_s, stop):
            print(f'{prog}: warning: no Foxglove client on {live.url} after '
                  f'{wait_timeout_s:g} s (--wait-timeout); playing anyway',
                  file=sys.stderr, flush=True)
        if wait_subscribers > 0:
            matched = player.wait_for_subscriber_nodes(wait_subscribers, wait_timeout_s, stop)
            if matched < wait_subscribers and not stop.is_set():
                print(f'{prog}: warning: {matched} of {wait_subscribers} subscriber nodes '
                      f'after {wait_timeout_s:g} s (--wait-timeout); playing anyway',
                      file=sys.stderr, flush=True)

        def report(current: ReplayStats) -> None:
            print(f'{prog}: {progress_line(current, plan)}', file=sys.stderr, flush=True)
        stats = player.run(recording, stop, delay_s, None if quiet else report)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if player is not None:
            player.destroy()
        rclpy.try_shutdown(context=context)
    return stats


def wait_for_client(live: LiveServer, timeout_s: float, stop: StopFlag) -> bool:
    """Wait until a client has subscribed to ``live``, and SETTLE_S more.

    A Foxglove client subscribes panel by panel, moments apart. Returns
    False if none has within ``timeout_s`` (wall s); True once one has, or
    when ``stop`` is set.
    """
    deadline = time.monotonic() + timeout_s
    while not live.subscribed.is_set():
        if time.monotonic() > deadline or stop.wait(0.01):
            return stop.is_set()
    stop.wait(SETTLE_S)
    return True


def serve(recording: Recording, plan: ReplayPlan, address: tuple[str, int]) -> LiveServer:
    """Start a :class:`LiveServer` on ``address`` with the topics of ``plan`` and /clock."""
    live = LiveServer(*address)
    try:
        for topic in plan.topics:
            live.add_recorded_topic(recording.topics[topic.name], topic.qos)
        clock = recording.topics.get(CLOCK_TOPIC)
        if clock is not None:
            live.add_recorded_topic(clock, PLAYER_CLOCK_QOS)
        else:
            live.add_topic(CLOCK_TOPIC, 'rosgraph_msgs/msg/Clock', PLAYER_CLOCK_QOS)
    except BaseException:
        live.stop()
        raise
    return live


def stop_on_signals() -> tuple[threading.Event, dict, list]:
    """Return an Event that SIGINT and SIGTERM set, the handlers they replace, the signals.

    The last is the list of the signals received.
    """
    stop = threading.Event()
    received: list[int] = []

    def on_signal(signum: int, frame: Any) -> None:
        received.append(signum)
        # Not stop.set() here: the handler runs in the main thread, which may be
        # inside stop.wait() holding the Event's (non-reentrant) lock: a deadlock.
        threading.Thread(target=stop.set, daemon=True).start()
    return stop, {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}, \
        received


__all__ = ['Player', 'rclpy_qos', 'ros_replay', 'serve', 'stop_on_signals',
           'wait_for_client']
