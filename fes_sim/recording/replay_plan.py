"""The plan of a replay, pure (no rclpy): what ``fes-sim play`` publishes, when, with which QoS.

QoS follows the recorded offers (channel metadata ``offered_qos_profiles``)
the way ``ros2 bag play`` adapts them: reliable if every offer was,
transient local if every offer was, the largest depth. ``robot_description``
is always reliable and transient local (latched), so RViz and Foxglove
receive it when they connect late. Deadline, lifespan and liveliness are not
copied: at another rate a recorded deadline would be missed, and a lifespan
would drop the latched messages. /clock is reliable, depth 1, which both
best-effort and reliable subscribers accept.

At rate 0 the player is flow controlled: it never overwrites a message a
reliable subscriber has not acknowledged, and the replay goes at the rate
the subscribers sustain. The reliable, volatile topics and /clock keep the
last FLOW_WINDOW messages (instead of the recorded depth), the latched ones
their recorded depth; once a publisher has published as many messages as
its depth (or IN_FLIGHT_BYTES of payload) since its subscribers last
acknowledged everything, the player waits for their acknowledgements before
it publishes there again, and it ends once everything is acknowledged. A
DDS writer whose history is full asks for acknowledgements with each
message it sends (Fast DDS's heartbeat piggyback), so the wait at the end
of a window takes one round trip, not the writer's periodic heartbeat (3 s
in Fast DDS). History is not part of QoS matching: the subscribers that
matched the recorded offers match these.

:func:`plan_replay` checks the input and chooses each topic's QoS;
:func:`schedule` turns the recorded messages into :class:`Event` s (a /clock
tick or a message) due a given wall time after the start of a pass;
:func:`play` publishes them at those times through an injected clock, so
what goes out when is tested without ROS. The ROS side is
:mod:`fes_sim.ros.player`.
"""

from dataclasses import dataclass, replace
from enum import Enum
import importlib
import itertools
import math
from pathlib import Path
import time
from typing import Any, Callable, Iterable, Iterator, Optional, Protocol, Sequence

from fes_sim.recording.reader import CLOCK, RawMessage, Recording
from fes_sim.recording.schema import DURATION_INFINITE, full_type_name, QosProfile, type_hash

CLOCK_TOPIC = '/clock'
ROBOT_DESCRIPTION = 'robot_description'
NODE_NAME = 'fes_sim_player'
# Subscriber nodes to wait for before the first message (default of --wait-subscribers),
# and the longest wait (s, wall; default of --wait-timeout).
DEFAULT_WAIT_SUBSCRIBERS = 1
DEFAULT_WAIT_TIMEOUT_S = 10.0
# The subscriptions seen must stay matched this long (s, wall) before the first
# message: discovery announces a node's subscriptions one after the other.
SETTLE_S = 0.2
# Wall time (s) between progress reports on stderr; shorter replays print none.
PROGRESS_EVERY_S = 5.0
# Wall time (s) to wait at the end for reliable subscribers to acknowledge (rate > 0;
# at rate 0 the player waits until they have).
FLUSH_TIMEOUT_S = 1.0
# At rate 0: payload bytes a publisher sends, at most, before it waits for every
# reliable subscriber to acknowledge them (module docstring); chosen by us, large
# enough that only messages of more than IN_FLIGHT_BYTES / FLOW_WINDOW reach it.
IN_FLIGHT_BYTES = 32 * 1024 * 1024
# ... and messages: the depth of the reliable, volatile topics and /clock at rate 0,
# the most a publisher sends before it waits for the acknowledgements. DDS
# acknowledges a message once it is in a subscriber's queue, not once taken, and
# tells a publisher neither how deep a remote queue is nor how far its subscriber
# has read: this window, one a heartbeat or so, is what paces the player for a
# keep-last subscriber. Calibrated by us so that a plain rclpy subscriber
# (reliable, depth 1000, SingleThreadedExecutor, another process, messages
# deserialized) of the 60 s bench_replay recording's /joint_states, /muscle_states
# and /clock keeps up: all 120 000 messages with 15 (6.1k events/s) and 20 (6.6k),
# 99.2 % with 25 (7.9k), and of 20 s of it 79 % with 50 (17.5k) (this 2-core
# machine, load about 2, 2026-12-23).
FLOW_WINDOW = 15
# ... and the heartbeat period (s) of those writers. A reader answers a heartbeat after
# its response delay (5 ms in Fast DDS): a wait for the acknowledgements of a window
# lasts about 15 ms at most; chosen by us.
FLOW_HEARTBEAT_S = 0.01
# Longest single wait (s, wall) for acknowledgements, between checks of a stop request.
ACK_POLL_S = 0.1
LATCHED_QOS = QosProfile(reliability='reliable', durability='transient_local', depth=1)
# Reliable (accepted by best-effort and reliable subscribers), depth 1.
PLAYER_CLOCK_QOS = QosProfile(reliability='reliable', depth=1)

# Bag formats before 9 (Humble) store the rmw enum values.
_LEGACY_POLICIES = {
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown'},
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown'},
}


class EventKind(Enum):
    """What an :class:`Event` publishes."""

    CLOCK = 'clock'
    MESSAGE = 'message'


@dataclass(frozen=True)
class Event:
    """One publication, due ``offset_s`` (wall s) after the start of its pass.

    CLOCK: /clock = log_time_ns (payload empty). MESSAGE: ``payload`` (CDR
    bytes) on ``topic``.
    """

    offset_s: float
    kind: EventKind
    log_time_ns: int
    topic: str
    payload: bytes = b''


@dataclass(frozen=True)
class TopicPlan:
    """A topic to republish: recorded name, type, adapted QoS, message class."""

    name: str
    type: str  # noqa: A003 (the message type name, public API)
    qos: QosProfile
    count: int
    message_class: Any = None


@dataclass(frozen=True)
class ReplayPlan:
    """What a replay publishes; see :func:`plan_replay`.

    topics: republished. tick_topics: read only for their log times (/clock
    ticks). start_ns / end_ns: log time (ns) of the first and last message
    read. rate: speed-up against the wall clock, 0 = as fast as possible.
    """

    path: Path
    topics: tuple
    tick_topics: tuple
    rate: float
    loop: bool
    start_ns: int
    end_ns: int
    complete: bool
    warnings: tuple

    @property
    def read_topics(self) -> list:
        """Every topic read from the file: the republished ones and the tick topics."""
        return [t.name for t in self.topics] + list(self.tick_topics)

    @property
    def message_count(self) -> int:
        """Messages republished per pass."""
        return sum(t.count for t in self.topics)

    @property
    def duration_s(self) -> float:
        """Recorded log time (s) from the first to the last message read."""
        return (self.end_ns - self.start_ns) * 1e-9

    @property
    def wall_duration_s(self) -> float:
        """Wall time (s) a pass takes when paced; 0 at rate 0."""
        return self.duration_s / self.rate if self.rate > 0 else 0.0

    @property
    def flow_controlled(self) -> bool:
        """Tell whether the player waits for acknowledgements (rate 0; module docstring)."""
        return self.rate == 0

    @property
    def flow_topics(self) -> list:
        """The topics whose publishers wait for acknowledgements: reliable ones and /clock.

        Empty unless :attr:`flow_controlled`.
        """
        if not self.flow_controlled:
            return []
        return [t.name for t in self.topics if t.qos.reliability == 'reliable'] + [CLOCK_TOPIC]

    @property
    def clock_qos(self) -> QosProfile:
        """The QoS of the player's /clock."""
        return flow_controlled_qos(PLAYER_CLOCK_QOS) if self.flow_controlled \
            else PLAYER_CLOCK_QOS


def check_rate(rate: float) -> float:
    """Return ``rate`` as a float; ValueError unless it is finite and >= 0."""
    rate = float(rate)
    if not math.isfinite(rate) or rate < 0:
        raise ValueError(f'--rate must be >= 0 (1 = real time, 0 = as fast as possible), '
                         f'got {rate:g}')
    return rate


def message_class(type_name: str) -> Any:
    """Return the Python class of message type ``pkg/msg/Type``; ValueError if not installed.

    Imports the generated message module only (no rclpy).
    """
    package, name = full_type_name(type_name).split('/msg/')
    try:
        module = importlib.import_module(f'{package}.msg')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise ValueError(f'message type {type_name} is not installed (no Python module '
                         f'{package}.msg with {name})') from None


def parse_offered_qos(text: str) -> list:
    """Parse an ``offered_qos_profiles`` YAML text into :class:`QosProfile` s ([] if empty).

    Bag format 9 (policy names, durations as ``{sec, nsec}``) and older
    formats (rmw enum numbers). ValueError if the text is not such a list.
    """
    if not text or not text.strip():
        return []
    import yaml
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f'offered_qos_profiles is not YAML ({err})') from None
    if not isinstance(data, list):
        raise ValueError(f'offered_qos_profiles: expected a list, got {type(data).__name__}')
    profiles = []
    for item in data:
        if not isinstance(item, dict):
            raise ValueError(f'offered_qos_profiles: expected mappings, got {item!r}')
        try:
            fields: dict = {}
            for key, legacy in _LEGACY_POLICIES.items():
                if key in item:
                    value = item[key]
                    fields[key] = legacy.get(value, 'unknown') if isinstance(value, int) \
                        else str(value)
            if 'depth' in item:
                fields['depth'] = int(item['depth'])
            for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
                if key in item:
                    value = item[key]
                    fields[key] = (int(value['sec']), int(value['nsec']))
            if 'avoid_ros_namespace_conventions' in item:
                fields['avoid_ros_namespace_conventions'] = bool(
                    item['avoid_ros_namespace_conventions'])
            profiles.append(QosProfile(**fields))
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f'offered_qos_profiles: bad profile {item!r} ({err})') from None
    return profiles


def is_robot_description(topic: str) -> bool:
    """Tell whether ``topic`` is ``robot_description`` (in any namespace)."""
    return topic.rstrip('/').split('/')[-1] == ROBOT_DESCRIPTION


def adapt_qos(profiles: Sequence[QosProfile], topic: str) -> QosProfile:
    """Choose the QoS to republish ``topic`` with from its recorded offers (module docstring).

    No offers: the default profile (reliable, volatile, keep last 10).
    """
    if is_robot_description(topic):
        depth = max([p.depth for p in profiles if p.history == 'keep_last'] + [1])
        return replace(LATCHED_QOS, depth=depth)
    if not profiles:
        return QosProfile()
    # An offer of system_default is reliable and volatile in every rmw Jazzy ships.
    reliable = all(p.reliability in ('reliable', 'system_default') for p in profiles)
    latched = all(p.durability == 'transient_local' for p in profiles)
    keep_all = any(p.history == 'keep_all' for p in profiles)
    depth = max([p.depth for p in profiles] + [1])
    return QosProfile(reliability='reliable' if reliable else 'best_effort',
                      durability='transient_local' if latched else 'volatile',
                      history='keep_all' if keep_all else 'keep_last', depth=depth,
                      deadline=DURATION_INFINITE, lifespan=DURATION_INFINITE)


def flow_controlled_qos(qos: QosProfile) -> QosProfile:
    """Return ``qos`` as the flow-controlled player offers it (module docstring).

    Reliable and volatile: keep the last FLOW_WINDOW; otherwise unchanged.
    """
    if qos.reliability == 'reliable' and qos.durability == 'volatile':
        return replace(qos, history='keep_last', depth=FLOW_WINDOW)
    return qos


def plan_replay(recording: Recording, topics: Optional[Sequence[str]] = None,
                rate: float = 1.0, loop: bool = False) -> ReplayPlan:
    """Check the input and decide what to publish.

    topics: recorded topic names (with or without the leading ``/``); None
    for every topic. ValueError for an unknown topic, a rate < 0, a named
    topic that cannot be republished (not CDR, type not installed), or
    nothing to play. Topics skipped from the default selection, a changed
    message definition and a cut file are reported in ``warnings``.
    """
    rate = check_rate(rate)
    warnings = []
    explicit = topics is not None
    if explicit:
        selected = list(dict.fromkeys(recording.topic(name).name for name in topics))
    else:
        selected = list(recording.topics)
    infos = recording.topics
    planned, ticks = [], []

    def skip(name: str, why: str) -> None:
        if explicit:
            raise ValueError(f'{recording.path}: cannot replay {name}: {why}')
        warnings.append(f'{name} not replayed: {why}')

    for name in selected:
        info = infos[name]
        if name == CLOCK_TOPIC:
            if info.type == CLOCK:
                continue  # Read as ticks below, whether selected or not.
            skip(name, f'it is {info.type}, and the player publishes {CLOCK} on {CLOCK_TOPIC}')
            continue
        if info.message_encoding != 'cdr':
            skip(name, f'message encoding {info.message_encoding!r}, not cdr')
            continue
        if not info.type:
            skip(name, 'the recording has no schema for it')
            continue
        try:
            cls = message_class(info.type)
        except ValueError as err:
            skip(name, str(err))
            continue
        try:
            qos = adapt_qos(parse_offered_qos(info.offered_qos_profiles), name)
        except ValueError as err:
            qos = adapt_qos([], name)
            warnings.append(f'{name}: {err}; publishing with {qos}')
        if rate == 0:
            qos = flow_controlled_qos(qos)
        if info.type_hash:
            try:
                installed = type_hash(info.type)
            except ValueError:
                installed = ''
            if installed and installed != info.type_hash:
                warnings.append(f'{name}: recorded with another definition of {info.type} '
                                f'({info.type_hash}, installed {installed}); subscribers may '
                                f'misread it')
        if info.count:
            planned.append(TopicPlan(name, info.type, qos, info.count, cls))
    clock_info = infos.get(CLOCK_TOPIC)
    if clock_info is not None and clock_info.type == CLOCK and clock_info.count:
        ticks.append(CLOCK_TOPIC)
    read = [infos[t.name] for t in planned] + [infos[t] for t in ticks]
    if not read:
        cut = ('' if recording.complete else ' (the file is cut off before it was finalised, '
               'and holds no complete chunk)')
        raise ValueError(f'{recording.path}: no messages to play'
                         + (f' on {selected}' if explicit else '') + cut)
    if not recording.complete:
        warnings.append(f'{recording.path} is not finalised (its recorder was stopped before '
                        f'closing it): playing the messages of its complete chunks')
    return ReplayPlan(
        path=Path(recording.path), topics=tuple(planned), tick_topics=tuple(ticks), rate=rate,
        loop=bool(loop), start_ns=min(i.start_ns for i in read),
        end_ns=max(i.end_ns for i in read), complete=recording.complete,
        warnings=tuple(warnings))


def schedule(messages: Iterable[RawMessage], rate: float, start_ns: Optional[int] = None,
             tick_topics: Iterable[str] = ()) -> Iterator[Event]:
    """Events of one pass over ``messages`` (in log-time order).

    A CLOCK event precedes the first message of each log time; messages of
    ``tick_topics`` give ticks only. offset_s = (log time - start_ns) / rate
    (s; start_ns defaults to the first log time); 0 for every event at rate 0.
    """
    rate = check_rate(rate)
    ticks_only = frozenset(tick_topics)
    last_tick = None
    for message in messages:
        log_time = message.log_time_ns
        if start_ns is None:
            start_ns = log_time
        offset = (log_time - start_ns) * 1e-9 / rate if rate > 0 else 0.0
        if log_time != last_tick:
            last_tick = log_time
            yield Event(offset, EventKind.CLOCK, log_time, CLOCK_TOPIC)
        if message.topic not in ticks_only:
            yield Event(offset, EventKind.MESSAGE, log_time, message.topic, message.payload)


class StopFlag(Protocol):
    """What :func:`play` needs of a stop request (``threading.Event`` has it)."""

    def is_set(self) -> bool: ...

    def wait(self, timeout: Optional[float] = None) -> bool: ...


@dataclass
class ReplayStats:
    """How a replay went. lag_s / max_lag_s: how late (wall s) events went out."""

    passes: int = 0
    messages: int = 0
    ticks: int = 0
    last_log_time_ns: Optional[int] = None
    lag_s: float = 0.0
    max_lag_s: float = 0.0
    wall_s: float = 0.0
    stopped: bool = False


def play(passes: Callable[[], Iterable[Event]], publish: Callable[[Event], None],
         stop: StopFlag, now: Callable[[], float] = time.monotonic, loop: bool = False,
         progress: Optional[Callable[[ReplayStats], None]] = None,
         progress_every_s: float = PROGRESS_EVERY_S) -> ReplayStats:
    """Publish the events of ``passes()`` when due; again and again with ``loop``.

    Each pass is anchored at the wall time (``now()``, s) its first event is
    ready; an event is published once ``now() >= anchor + offset_s``. Events
    that are late go out at once (the replay catches up rather than dropping
    them). Waits go through ``stop.wait``, so a stop request ends the replay
    within one wait; ``progress(stats)`` is called every ``progress_every_s``
    of wall time.
    """
    stats = ReplayStats()
    started = now()
    next_report = started + progress_every_s

    def one_pass() -> tuple[bool, int]:
        """Publish one pass; return (ran to its end, events published)."""
        nonlocal next_report
        pending = iter(passes())
        # Anchor once the first event is at hand: opening the file's first
        # chunk must not make the whole pass late.
        first = next(pending, None)
        if first is None:
            return True, 0
        anchor = now()
        events = 0
        for event in itertools.chain((first,), pending):
            t = now()
            due = anchor + event.offset_s
            if t < due:
                if stop.wait(due - t):
                    return False, events
                t = now()
            elif stop.is_set():
                return False, events
            publish(event)
            events += 1
            if event.kind is EventKind.CLOCK:
                stats.ticks += 1
            else:
                stats.messages += 1
            stats.last_log_time_ns = event.log_time_ns
            stats.lag_s = t - due
            stats.max_lag_s = max(stats.max_lag_s, stats.lag_s)
            if progress is not None and t >= next_report:
                stats.wall_s = t - started
                progress(stats)
                next_report = t + progress_every_s
        return True, events

    while not stop.is_set():
        finished, events = one_pass()
        if not finished:
            break
        stats.passes += 1
        # A pass without events would loop without ever waiting.
        if not loop or not events:
            break
    stats.stopped = stop.is_set()
    stats.wall_s = now() - started
    return stats


def progress_line(stats: ReplayStats, plan: ReplayPlan) -> str:
    """One progress report: position in the recording, pass, messages, lateness."""
    t = 0.0 if stats.last_log_time_ns is None else (stats.last_log_time_ns - plan.start_ns) * 1e-9
    share = 100.0 * t / plan.duration_s if plan.duration_s > 0 else 100.0
    text = f't = {t:.2f} s of {plan.duration_s:.2f} s ({share:.0f} %), {stats.messages} messages'
    if plan.loop:
        text += f', pass {stats.passes + 1}'
    if plan.rate > 0:
        text += f', {stats.lag_s * 1e3:.1f} ms late'
    return text
