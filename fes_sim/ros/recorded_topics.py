"""The topics the recorder records, and its raw-CDR subscriptions to them.

:data:`RECORDED_TOPICS` gives each topic its message type, the QoS it is
subscribed with, the QoS the file stores for it (rosbag2's
``offered_qos_profiles``, what playback offers) and the rule that gives its
messages their log time (:class:`fes_sim.sim.lockstep.recorder_rules.Rule`);
a run whose body stands on a floor records the feet's contact wrenches too,
and one whose muscles take EMG from topics those topics
(:func:`recorded_topics`). :class:`RecordedSubscriptions` subscribes a node
to every one of them and reads from the ROS graph what
:class:`~fes_sim.sim.lockstep.recorder_rules.PublisherMatch` decides on.
"""

from functools import partial
from typing import Any, Callable, Iterable, Iterator, NamedTuple, Optional, Protocol, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from fes_sim_msgs.msg import Cycling, Emg, MuscleStates, RunState, Stimulation
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from fes_sim.recording import McapWriter, QosProfile
from fes_sim.recording.schema import CLOCK_QOS as CLOCK_RECORDED_QOS
from fes_sim.ros.fast_io import type_name
from fes_sim.ros.process import matchable_publishers
from fes_sim.ros.qos import EMG_QOS, LATCHED_QOS, LOCKSTEP_QOS, RUN_STATE_QOS, TF_QOS
from fes_sim.ros.topics import (TOPIC_CLOCK, TOPIC_CONTACT_FEET, TOPIC_CYCLING,
                                TOPIC_DIAGNOSTICS, TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES,
                                TOPIC_MWAVE, TOPIC_MWAVE_P2P, TOPIC_PEDAL_IMU,
                                TOPIC_ROBOT_DESCRIPTION, TOPIC_RUN_STATE,
                                TOPIC_STIMULATION, TOPIC_TF, TOPIC_TF_STATIC)
from fes_sim.sim.lockstep.recorder_rules import PublisherMatch, Rule


class RecordedTopic(NamedTuple):
    """A topic the recorder records."""

    topic: str                  # as subscribed: relative names resolve in the node's namespace
    kind: Any                   # its message class
    qos: Any                    # subscribed with (an rclpy QoSProfile or a depth)
    recorded_qos: QosProfile    # stored in the file
    rule: Rule                  # how its messages get their log time


def offered(qos: QoSProfile) -> QosProfile:
    """Return a reliable keep-last profile of :mod:`fes_sim.ros.qos` as the file stores it."""
    latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    return QosProfile(reliability='reliable', durability='transient_local' if latched
                      else 'volatile', history='keep_last', depth=qos.depth)


RECORDED_TOPICS = (
    RecordedTopic(TOPIC_JOINT_STATES, JointState, LOCKSTEP_QOS, offered(LOCKSTEP_QOS),
                  Rule.JOINT_STATE),
    RecordedTopic(TOPIC_MUSCLE_STATES, MuscleStates, LOCKSTEP_QOS, offered(LOCKSTEP_QOS),
                  Rule.STAMPED),
    RecordedTopic(TOPIC_STIMULATION, Stimulation, LOCKSTEP_QOS, offered(LOCKSTEP_QOS),
                  Rule.LOCKSTEP),
    # Subscribed deep enough to miss no tick; stored as use_sim_time nodes subscribe.
    RecordedTopic(TOPIC_CLOCK, Clock, LOCKSTEP_QOS, CLOCK_RECORDED_QOS, Rule.CLOCK),
    RecordedTopic(TOPIC_DIAGNOSTICS, DiagnosticArray, 10, QosProfile(), Rule.REPORT),
    RecordedTopic(TOPIC_ROBOT_DESCRIPTION, String, LATCHED_QOS, offered(LATCHED_QOS),
                  Rule.LATCHED),
    RecordedTopic(TOPIC_TF, TFMessage, TF_QOS, offered(TF_QOS), Rule.TF),
    RecordedTopic(TOPIC_TF_STATIC, TFMessage, LATCHED_QOS, offered(LATCHED_QOS), Rule.LATCHED),
    RecordedTopic(TOPIC_RUN_STATE, RunState, RUN_STATE_QOS, offered(RUN_STATE_QOS), Rule.REPORT),
)
# The feet's contact wrenches, each step, stamped t_k: recorded for a body on a floor.
CONTACT_TOPICS = tuple(
    RecordedTopic(topic, WrenchStamped, LOCKSTEP_QOS, offered(LOCKSTEP_QOS), Rule.SENSOR)
    for topic in TOPIC_CONTACT_FEET.values())


def emg_topic(topic: str) -> RecordedTopic:
    """Return the recorded topic of an EMG amplifier (fes_sim_msgs/Emg): every message kept.

    Logged at its arrival (the simulated time the run had reached), whatever its
    stamp, so that the recording holds the blocks in the order they came, the
    order the muscles took them in; rejected blocks too.
    """
    return RecordedTopic(topic, Emg, EMG_QOS, offered(EMG_QOS), Rule.ARRIVAL)


# The muscle nodes' M-wave (a scenario's m_wave): stamped with the time of each block's
# first sample, every message kept.
MWAVE_TOPICS = tuple(RecordedTopic(topic, Emg, LOCKSTEP_QOS, offered(LOCKSTEP_QOS), Rule.REPORT)
                     for topic in (TOPIC_MWAVE, TOPIC_MWAVE_P2P))

# A ride's state and its pedal IMU, each step, stamped t_k (docs/cycling.md).
RIDE_TOPICS = tuple(
    RecordedTopic(topic, kind, LOCKSTEP_QOS, offered(LOCKSTEP_QOS), Rule.SENSOR)
    for topic, kind in ((TOPIC_CYCLING, Cycling), (TOPIC_PEDAL_IMU, Imu)))


def recorded_topics(has_floor: bool, emg_topics: Sequence[str] = (), m_wave: bool = False,
                    ride: bool = False) -> tuple[RecordedTopic, ...]:
    """Return the topics a run records: :data:`RECORDED_TOPICS`, on a floor the feet's too.

    emg_topics: the topics of the scenario's voluntary drives (:func:`emg_topic` each);
    m_wave: whether the muscles publish the M-wave (:data:`MWAVE_TOPICS`); ride: a
    ride's topics too (:data:`RIDE_TOPICS`).
    """
    return RECORDED_TOPICS + (CONTACT_TOPICS if has_floor else ()) + tuple(
        emg_topic(t) for t in dict.fromkeys(emg_topics)) + (MWAVE_TOPICS if m_wave else ()) + \
        (RIDE_TOPICS if ride else ())


class TopicSink(Protocol):
    """Where the recorded topics go: a McapWriter, or the LiveServer of ``run --live``."""

    def add_topic(self, name: str, type_name: str, qos: Optional[QosProfile] = None) -> int:
        """Register topic ``name`` (resolved) of ``type_name`` offered with ``qos``."""


def add_recorded_topics(sink: 'McapWriter | TopicSink', names: dict[str, str],
                        topics: Sequence[RecordedTopic] = RECORDED_TOPICS) -> None:
    """Add every recorded topic to ``sink``; ``names``: table name -> resolved name.

    topics: those of the run (:func:`recorded_topics`).
    """
    for t in topics:
        sink.add_topic(names[t.topic], type_name(t.kind), t.recorded_qos)


class RecordedSubscriptions:
    """``node``'s raw-CDR subscriptions to every recorded topic, each a topic of ``writer``.

    ``on_message(name, topic, rule, data)`` gets every message as received:
    ``name`` is the resolved topic name (the file's), ``topic`` the table's.
    """

    def __init__(self, node: Node, writer: 'McapWriter | TopicSink',
                 on_message: Callable[[str, str, Rule, bytes], None],
                 topics: Sequence[RecordedTopic] = RECORDED_TOPICS,
                 in_process: Iterable[str] = ()) -> None:
        self._node = node
        self.names = {t.topic: node.resolve_topic_name(t.topic) for t in topics}
        self._subscriptions: list[tuple[str, Any]] = []
        # Resolved name -> (table name, rule) of a topic its publishers hand over in
        # this process (``in_process``: table or resolved names), not subscribed to.
        self.taps: dict[str, tuple[str, Rule]] = {}
        add_recorded_topics(writer, self.names, topics)
        in_process = set(in_process)
        for t in topics:
            name = self.names[t.topic]
            if t.topic in in_process or name in in_process:
                self.taps[name] = (t.topic, t.rule)
                continue
            self._subscriptions.append((name, node.create_subscription(
                t.kind, t.topic, partial(on_message, name, t.topic, t.rule), t.qos, raw=True)))

    def publisher_match(self, run_publishers: Iterable[str], coordinator: Optional[str],
                        wait_for: Sequence[str]) -> PublisherMatch:
        """Return the :class:`PublisherMatch` of these subscriptions (its topics resolved)."""
        names = self.names
        return PublisherMatch(
            run_publishers, coordinator, wait_for, clock=names[TOPIC_CLOCK],
            run_state=names[TOPIC_RUN_STATE], diagnostics=names[TOPIC_DIAGNOSTICS],
            muscle_states=names[TOPIC_MUSCLE_STATES], stimulation=names[TOPIC_STIMULATION])

    def subscription(self, name: str) -> Any:
        """Return the subscription to ``name`` (resolved)."""
        return next(s for n, s in self._subscriptions if n == name)

    def graph(self) -> Iterator[tuple[str, int, list[str]]]:
        """Yield (topic, publishers matched, publishers) of every subscription.

        publishers: the node name of each publisher the graph shows there whose
        QoS the subscription can match.
        """
        for name, subscription in self._subscriptions:
            yield name, subscription.get_publisher_count(), [
                n for n, problem in matchable_publishers(self._node, subscription) if not problem]
