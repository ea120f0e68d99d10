"""The recorder's rules without ROS: log times, matched publishers, when to check the counts.

The recorder node (:mod:`fes_sim.ros.nodes.recorder`) passes each message it
receives, as CDR bytes, to :class:`LogTimes` and writes it at the log time
returned; it asks :class:`PublisherMatch` whether its subscriptions have
matched the run's publishers (from the ROS graph it reads) and
:class:`CountWait` when the end-of-run count check is due. Its file (opening,
the count check stored, closing) is :mod:`fes_sim.recording.run_file`.
All times ``now`` are wall seconds (time.monotonic()); log times are ns.
"""

import enum
from typing import Callable, Iterable, Optional, Sequence

from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.messages import clock_of_cdr, header_of_cdr, transform_header_of_cdr


class Rule(enum.Enum):
    """How a topic's messages get their log time."""

    JOINT_STATE = 'joint_state'   # its header stamp; the body's set how far the run got
    STAMPED = 'stamped'           # its header stamp (the muscle states)
    LOCKSTEP = 'lockstep'         # the stamp of a lockstep source (stimulation)
    CLOCK = 'clock'               # its value
    REPORT = 'report'             # its header stamp, never a repeat (diagnostics, run state)
    LATCHED = 'latched'           # t = 0 (robot_description, /tf_static)
    TF = 'tf'                     # the stamp of its first transform
    SENSOR = 'sensor'             # its header stamp; its frame_id names a frame, not a node
    ARRIVAL = 'arrival'           # its arrival, every message (an EMG amplifier's blocks)


class LogTimes:
    """The log time of every message the recorder writes.

    Log time = publish time = the simulated time the message stands for: its
    header stamp (for ``/clock`` its value; for ``/tf`` the stamp of its first
    transform) when that is simulated time of this run, that is on the step
    grid and no further ahead than a permit can reach; for
    ``robot_description`` and ``/tf_static``, published once before the run
    starts, t = 0; a sensor's (the feet's contact wrenches, whose frame_id is
    the foot's frame, not the sender) its header stamp alike. Any other
    message (a free-running controller's command, whose stamp the muscles do
    not use either; a stamp of the wall clock, off
    the grid; no header) is logged at its arrival: the simulated time the run
    had reached when the recorder received it (that of the newest joint state
    from the body). So a recording spans the run's simulated time, whatever a
    sender stamped. Participants re-send their t_0 output until the run
    starts: of those identical copies the first is kept (they do not count
    the others).

    reach_steps: how far ahead of the recording (steps) a stamp can be and
    still be simulated time of this run (no participant gets further ahead
    than the permits reach). recorded_k(): steps the recording holds.
    lockstep_sources: the stimulation sources whose stamps name a step.
    body_node: the sender of the joint states that say how far the run got.
    """

    def __init__(self, step_time: StepTime, reach_steps: int, recorded_k: Callable[[], int],
                 lockstep_sources: Iterable[str], body_node: str) -> None:
        self.step_time, self.reach_steps, self.recorded_k = step_time, reach_steps, recorded_k
        self.lockstep_sources = frozenset(lockstep_sources)
        self.body_node = body_node
        self.sim_k = 0      # step of the newest joint state from the body
        self.senders: dict[str, set[str]] = {}    # topic -> frame_ids of its stamped messages
        # (topic, sender) -> its latest message if stamped t_0 (start-up repeats).
        self._last_t0: dict[tuple[str, str], Optional[bytes]] = {}

    def arrival_ns(self) -> int:
        """Return the log time of a message without a simulated-time stamp.

        That is the simulated time the run had reached when it arrived (the
        newest joint state from the body).
        """
        return self.step_time.stamp_ns(self.sim_k)

    def step_of(self, sec: int, nanosec: int) -> Optional[int]:
        """Return the step of a stamp that is simulated time of this run, else None.

        That is a stamp on the step grid no further ahead than any permit can
        reach: no participant gets more than a window ahead of the recorder.
        """
        k = self.step_time.step_of(sec, nanosec)
        if k is None or k > max(self.recorded_k(), self.sim_k) + self.reach_steps:
            return None
        return k

    def _at(self, k: Optional[int]) -> int:
        return self.step_time.stamp_ns(k) if k is not None else self.arrival_ns()

    def log_time(self, rule: Rule, topic: str, data: bytes
                 ) -> 'tuple[Optional[int], Optional[tuple[int, str]]]':
        """Return (log time, input) of a message on ``topic``, as CDR bytes.

        Log time: ns, None if the message is not written (a start-up repeat of
        a t_0 output: the first is kept; participants do not count the
        others). Input: (step, sender) of a message stamped with this run's
        simulated time under :attr:`Rule.JOINT_STATE`, :attr:`Rule.STAMPED`
        and :attr:`Rule.LOCKSTEP` (from a lockstep source), else None.
        """
        if rule == Rule.LATCHED:
            return 0, None
        if rule == Rule.ARRIVAL:
            # Free-running data taken as they come (EMG blocks, ahead of the run or late):
            # logged in the order they arrived, which is the order the muscles took them.
            return self.arrival_ns(), None
        if rule == Rule.CLOCK:
            try:
                return self._at(self.step_of(*clock_of_cdr(data))), None
            except ValueError:
                return self.arrival_ns(), None
        if rule == Rule.REPORT:
            # Every message written, none a repeat: the muscle nodes stamp their reports,
            # the coordinator each change of state (starting and running both at t = 0),
            # with their simulated time; other nodes' reports may carry any stamp.
            try:
                return self._at(self.step_of(*header_of_cdr(data)[:2])), None
            except ValueError:
                return self.arrival_ns(), None
        if rule == Rule.TF:
            try:
                header = transform_header_of_cdr(data)
            except ValueError:
                header = None
            k = self.step_of(*header[:2]) if header is not None else None
            if k is None:
                return self.arrival_ns(), None
            # The body repeats its t_0 output until the run starts: keep the first.
            return (None if self._start_up_repeat((topic, header[2]), k, data)
                    else self.step_time.stamp_ns(k)), None
        try:
            sec, nanosec, sender = header_of_cdr(data)
        except ValueError:
            return self.arrival_ns(), None
        if rule == Rule.SENSOR:
            k = self.step_of(sec, nanosec)
            if k is None:
                return self.arrival_ns(), None
            # The body repeats its t_0 output until the run starts: keep the first.
            return (None if self._start_up_repeat((topic, sender), k, data)
                    else self.step_time.stamp_ns(k)), None
        self.senders.setdefault(topic, set()).add(sender)
        # Only a lockstep source's stamp names a step; a free-running command holds from
        # the muscles' next step boundary whatever its stamp, so it is logged on arrival.
        k = self.step_of(sec, nanosec) \
            if rule != Rule.LOCKSTEP or sender in self.lockstep_sources else None
        if k is None:
            return self.arrival_ns(), None
        log_ns = None if self._start_up_repeat((topic, sender), k, data) \
            else self.step_time.stamp_ns(k)
        if rule == Rule.JOINT_STATE and sender == self.body_node:
            self.sim_k = k if k == 0 else max(self.sim_k, k)
        return log_ns, (k, sender)

    def stamped_by(self, rule: Rule, topic: str, sender: str) -> Callable[[int], int]:
        """Return ``log_ns(k)`` for messages ``sender`` stamps t_k (k > 0), read from nowhere.

        For a publisher in the recorder's process that says which step it
        stamped (a lockstep output under :attr:`Rule.JOINT_STATE` or
        :attr:`Rule.STAMPED`, frame_id ``sender``): the log time and the
        bookkeeping :meth:`log_time` would do with its bytes. Call it once the
        sender's t_0 output went through :meth:`log_time` (its start-up
        repeats are told apart there), and again after any message stamped t_0.
        """
        self.senders.setdefault(topic, set()).add(sender)
        self._last_t0[(topic, sender)] = None
        stamp_ns = self.step_time.stamp_ns
        if rule != Rule.JOINT_STATE or sender != self.body_node:
            return stamp_ns

        def log_ns(k: int) -> int:
            if k > self.sim_k:
                self.sim_k = k
            return stamp_ns(k)
        return log_ns

    def _start_up_repeat(self, key: tuple[str, str], k: int, data: bytes) -> bool:
        """Whether ``data`` (stamped t_k) repeats the t_0 output last sent under ``key``.

        Participants re-send their t_0 output, the very same bytes, until the
        run starts, and do not count the repeats.
        """
        repeat = k == 0 and self._last_t0.get(key) == data
        self._last_t0[key] = data if k == 0 else None
        return repeat


class PublisherMatch:
    """Whether the recorder's subscriptions have matched every publisher of the run.

    Before READY, every subscription has matched each publisher of the run's
    own nodes (``run_publishers``) and of the free-running controllers
    ``wait_for`` that the graph shows: topics no step waits for (/tf, a
    free-running controller's stimulation, diagnostics) would otherwise miss
    the start. The graph may show a publisher a second or more before the
    subscription matches it, on a loaded machine: what it sends until then
    is lost. Publishers every run has count as not matched until the graph
    shows them: ``coordinator`` (None: none) publishes ``clock`` and
    ``run_state``; every muscle node (the senders of ``muscle_states``)
    publishes ``diagnostics``, its last report at the very end; the
    ``wait_for`` controllers publish ``stimulation``. The topic names are the
    resolved ones.
    """

    def __init__(self, run_publishers: Iterable[str], coordinator: Optional[str],
                 wait_for: Sequence[str], *, clock: str, run_state: str, diagnostics: str,
                 muscle_states: str, stimulation: str) -> None:
        self.run_publishers = frozenset(run_publishers)
        self.coordinator = coordinator
        self.wait_for = tuple(wait_for)
        self._counted = self.run_publishers | frozenset(self.wait_for)
        self._clock_like = (clock, run_state)
        self._diagnostics = diagnostics
        self._muscle_states = muscle_states
        self.stimulation = stimulation     # the resolved name of the stimulation topic

    def matched(self, graph: Iterable[tuple[str, int, Sequence[str]]],
                senders: 'dict[str, set[str]]') -> bool:
        """Whether every subscription matched; graph: (topic, publishers matched, nodes shown).

        ``nodes shown``: the node names of the topic's publishers in the graph
        (one a publisher); senders: topic -> senders seen (:attr:`LogTimes.senders`).
        """
        for topic, matched, publishers in graph:
            if matched < sum(1 for n in publishers if n in self._counted):
                return False
            if topic in self._clock_like:
                required = {self.coordinator} if self.coordinator is not None else set()
            elif topic == self._diagnostics:
                required = senders.get(self._muscle_states, set())
            elif topic == self.stimulation:
                # A free-running controller publishes once it hears the run (its node).
                required = set(self.wait_for)
            else:
                continue
            if not required.issubset(publishers):
                return False
        return True


class CountWait:
    """When the end-of-run count check is due.

    A participant reports its counts in its DONE, after its final messages:
    the recorder waits up to ``report_wait_s`` from the DONE permit for every
    report of ``reporters`` (a participant may take that long to get there),
    then up to ``count_wait_s`` for the messages they count still in flight.
    """

    def __init__(self, reporters: Sequence[str], report_wait_s: float,
                 count_wait_s: float) -> None:
        self.reporters = tuple(reporters)
        self.report_wait_s = report_wait_s
        self.count_wait_s = count_wait_s
        self.reports: dict[str, dict[str, int]] = {}     # reporter -> topic -> count
        self.done_since: Optional[float] = None          # wall time of the DONE permit
        self._reported_since: Optional[float] = None     # ... of the last counts reported

    def due(self, now: float, recorded: 'dict[str, int]') -> bool:
        """Whether to check now: every count in and that many recorded, or waited enough.

        ``recorded``: topic -> messages in the file. Never before the DONE
        permit (:attr:`done_since`).
        """
        if self.done_since is None:
            return False
        reported = all(r in self.reports for r in self.reporters)
        if reported and self._reported_since is None:
            self._reported_since = now
        complete = reported and all(
            recorded.get(topic, 0) >= n for counts in self.reports.values()
            for topic, n in counts.items() if topic in recorded)
        return complete or (now - self._reported_since >= self.count_wait_s if reported
                            else now - self.done_since >= self.report_wait_s)
