"""Muscle node: DEMAR muscles driven by ``fes/stimulation``, stretched by ``joint_states``.

Owns the muscles of its ``muscles`` parameter (default all of the
scenario's); several instances, each with its own list and node name, can
share a scenario. Step k needs the joint state stamped t_k (from
``body_node``) and one Stimulation stamped t_k from each of
``stimulation_sources``; Stimulation from any other node is free-running:
its stamp is not used, it holds from the next step boundary after it
arrives, and a channel whose latest command was applied more than
``free_running_timeout`` simulated seconds ago is switched off. Every message
passes the stimulation guard (:mod:`fes_sim.stimulation.guard`) first; its counts go
to ``diagnostics``. Publishes ``fes_sim_msgs/MuscleStates`` stamped t_k+1
on ``fes/muscle_states``.
"""

import math
from typing import Any, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fes_sim_msgs.msg import MuscleStates, Stimulation
import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.ros.common import (declare, declare_scenario, declare_strings, exit_process,
                                FINAL_MATCH_WAIT_S, fixed_layout, JOINT_FIELDS, LayoutReader,
                                LOCKSTEP_QOS, MAX_WINDOW, MUSCLE_FIELDS, Participant, run_node,
                                STIMULATION_FIELDS, TOPIC_DIAGNOSTICS, TOPIC_JOINT_STATES,
                                TOPIC_MUSCLE_STATES, TOPIC_STIMULATION, wait_until_matched,
                                wall_time)
from fes_sim.sim.lockstep.cores import MuscleCore
from fes_sim.sim.lockstep.step_time import StepTime


# Guard problems of one kind are logged at most once per this long (s, wall).
GUARD_LOG_S = 1.0
# Guard problems go out on diagnostics at most this often (s, wall), the latest
# counts (they are totals) at the next step after a pause, and at the end: a
# flood of bad messages does not flood diagnostics (and the recorder's queue).
DIAGNOSTICS_MIN_S = 0.1
_POSITION_VELOCITY = JOINT_FIELDS[:2]


class MuscleNode(Participant):
    """A set of muscles in the lockstep co-simulation."""

    def __init__(self, node_name: str = 'muscles', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = declare_scenario(self)
        names = declare_strings(self, 'muscles', scenario.muscle_names,
                                'Muscles this node owns (default: all of the scenario).')
        sources = declare_strings(
            self, 'stimulation_sources', scenario.external.lockstep_sources,
            'Nodes whose Stimulation is awaited at every step (default from the scenario: '
            'the stimulator if enabled, the external controller in lockstep mode).')
        timeout = declare(self, 'free_running_timeout', scenario.external.timeout_s,
                          'A channel whose latest free-running command is older than this is '
                          'switched off (s, simulated; 0: never).', minimum=0.0)
        self._body_node = declare(self, 'body_node', 'body',
                                  'Node name of the body, whose joint states drive the step.')
        self._wait_for = declare_strings(
            self, 'wait_for_publishers', [], 'Free-running stimulation sources (node names) '
            'that must be connected before the run starts (default: none; fes-sim run '
            '--controller sets its controller).')
        self.step_time = StepTime(scenario.step_s)
        self.core = MuscleCore(scenario, names, sources, timeout, max_ahead_steps=MAX_WINDOW)
        n = len(self.core.names)
        # Muscle states go out as preallocated CDR bytes, joint states come in as
        # bytes read in place (fes_sim.wire.cdr); typed messages are the fallback.
        self._msg: Optional[MuscleStates] = None    # only without a fixed layout
        self._layout = fixed_layout(MuscleStates, self.get_name(), self.core.names,
                                    [(f, n) for f in MUSCLE_FIELDS])
        # The eight signals, one row each, written by each step's compiled call: a
        # view spanning the arrays of the CDR bytes, or the core's own array, copied
        # into the typed message.
        if self._layout is not None:
            self.core.bind_signals(self._layout.block(MUSCLE_FIELDS))
        else:
            self._msg = MuscleStates()
            self._msg.header.frame_id = self.get_name()
            self._msg.name = list(self.core.names)
        joints = len(JOINT_NAMES)
        self._joint_layout = fixed_layout(JointState, self._body_node, JOINT_NAMES,
                                          [(field, joints) for field in JOINT_FIELDS])
        # The step's compiled code for views of message bytes loads now, not in the run.
        if self._layout is not None and self._joint_layout is not None:
            self.core.warm_up(self._joint_layout.read_block(bytes(self._joint_layout.template),
                                                            _POSITION_VELOCITY),
                              self._layout.scratch_block(MUSCLE_FIELDS))
        self._lockstep_sources = frozenset(self.core.sources)
        self._diagnostics = DiagnosticArray()
        self._guard_status = DiagnosticStatus(name=f'{self.get_name()}: stimulation guard',
                                              hardware_id=self.get_name())
        self._diagnostics.status = [self._guard_status]
        self._stale = 0
        self._guard_logged: dict[str, float] = {}    # kind of problem -> wall time logged
        self._guard_unlogged: dict[str, int] = {}
        self._diagnostics_sent = -math.inf     # wall time
        self._diagnostics_pending = False
        self._last_stale = ''
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10)
        self._pub = self.create_publisher(MuscleStates, TOPIC_MUSCLE_STATES, LOCKSTEP_QOS)
        self.create_subscription(JointState, TOPIC_JOINT_STATES, self._on_joint_state,
                                 LOCKSTEP_QOS, raw=True)
        # Stimulation comes in as bytes, read in place for the layouts seen before.
        self._stimulation_reader = LayoutReader(Stimulation, 'channel', STIMULATION_FIELDS,
                                                STIMULATION_FIELDS)
        self._stimulation_sub = self.create_subscription(Stimulation, TOPIC_STIMULATION,
                                                         self._on_stimulation, LOCKSTEP_QOS,
                                                         raw=True)
        self.get_logger().info(
            f'muscles {list(self.core.names)}; waiting every step for stimulation from '
            f'{list(self.core.sources) or "nobody"}; free-running timeout {timeout:g} s'
            + (f'; starts once {self._wait_for} publish stimulation' if self._wait_for else ''))
        self.start()

    def subscriptions_matched(self) -> bool:
        """READY waits until every ``wait_for_publishers`` node publishes stimulation here."""
        if not self._wait_for:
            return True
        topic = self._stimulation_sub.topic_name
        nodes = {info.node_name for info in self.get_publishers_info_by_topic(topic)}
        return all(n in nodes for n in self._wait_for) and \
            self._stimulation_sub.get_publisher_count() >= len(nodes)

    def waiting_for(self, inputs_ready: bool) -> list[str]:
        """List the inputs stamped t_0 not in yet, the ``wait_for_publishers`` not publishing."""
        missing = [] if inputs_ready else self.core.missing_inputs()
        topic = self._stimulation_sub.topic_name
        publishers = {info.node_name for info in self.get_publishers_info_by_topic(topic)}
        missing += [f'publisher {n!r} on {topic}' for n in self._wait_for if n not in publishers]
        return missing or super().waiting_for(inputs_ready)

    def publish_output(self) -> None:
        if self._msg is not None:
            for field, row in zip(MUSCLE_FIELDS, self.core.signals):
                setattr(self._msg, field, row.tolist())
        self.publish_stamped(self._pub, self._layout, self._msg)

    def after_step(self) -> None:
        if self._diagnostics_pending and \
                wall_time() - self._diagnostics_sent >= DIAGNOSTICS_MIN_S:
            self._publish_diagnostics()
        if self.core.switched_off:
            t = (self.core.k - 1) * self.step_time.dt
            self._stale += len(self.core.switched_off)
            self._last_stale = f'{", ".join(self.core.switched_off)} at t = {t:.6g} s'
            self.get_logger().warning(
                f'free-running command older than {self.core.timeout_s:g} s: switched off '
                f'{self._last_stale}')
            self._publish_diagnostics()

    def on_done(self) -> None:
        # The final report is the only one of most runs: a subscriber the graph shows
        # but this writer has not matched yet (discovery lags under load) would miss it.
        wait_until_matched(self._diagnostics_pub, self, FINAL_MATCH_WAIT_S)
        self._publish_diagnostics()

    def _on_joint_state(self, data: bytes) -> None:
        layout = self._joint_layout
        read = layout.read_stamped(data, _POSITION_VELOCITY) if layout is not None else None
        if read is not None:
            sec, nanosec, joints = read
        else:
            try:
                msg = deserialize_message(data, JointState)
            except Exception as err:  # noqa: B902 (malformed: whatever deserializing raises)
                self.get_logger().warning(f'joint state dropped: cannot deserialize: {err}',
                                          throttle_duration_sec=5.0)
                return
            if msg.header.frame_id != self._body_node:
                return
            sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
            order = self._order_of(msg)
            if order is None:
                return
            joints = np.stack([np.frombuffer(msg.position, dtype=np.float64)[order],
                               np.frombuffer(msg.velocity, dtype=np.float64)[order]])
        k = self.step_time.step_of(sec, nanosec)
        if k is None:
            self.fail(f'joint state stamp {sec}.{nanosec:09d} s is not on a step boundary')
            return
        self.core.put_joint_state(k, joints)
        self.inputs_changed()

    def _order_of(self, msg: JointState) -> 'np.ndarray | None':
        index = {n: i for i, n in enumerate(msg.name)}
        missing = [n for n in JOINT_NAMES if n not in index]
        if missing or len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
            self.fail(f'joint state from {msg.header.frame_id!r}: needs position and velocity '
                      f'of every joint; missing {missing[:3]}')
            return None
        return np.array([index[n] for n in JOINT_NAMES], dtype=np.int64)

    def _on_stimulation(self, data: bytes) -> None:
        try:
            source, sec, nanosec, channels, (pulse_width, intensity, frequency) = \
                self._stimulation_reader.read(data)
        except ValueError as err:
            self.get_logger().warning(f'stimulation dropped: {err}', throttle_duration_sec=5.0)
            return
        k = self.step_time.step_of(sec, nanosec)
        verdict = self.core.put_stimulation(source, k, channels, pulse_width, intensity,
                                            frequency)
        if not verdict.accepted or verdict.clamped:
            self._report_guard(source, verdict)
        if source in self._lockstep_sources:
            self.inputs_changed()

    def _report_guard(self, source: str, verdict: Any) -> None:
        # One line per kind of problem and GUARD_LOG_S at most (a controller
        # sending NaN at 1 kHz must not flood the log); diagnostics count every one.
        kind = verdict.rejection.value if verdict.rejection is not None else 'clamped'
        now = wall_time()
        if now - self._guard_logged.get(kind, -math.inf) >= GUARD_LOG_S:
            self._guard_logged[kind] = now
            unlogged = self._guard_unlogged.pop(kind, 0)
            also = f' ({unlogged} more like it since the last line)' if unlogged else ''
            logger = self.get_logger()
            if verdict.accepted:
                for line in verdict.clamped:
                    logger.warning(f'stimulation from {source!r}: {line}{also}')
            else:
                logger.error(f'stimulation from {source!r} rejected: {verdict.reason}{also}')
        else:
            self._guard_unlogged[kind] = self._guard_unlogged.get(kind, 0) + 1
        if now - self._diagnostics_sent >= DIAGNOSTICS_MIN_S:
            self._publish_diagnostics()
        else:
            self._diagnostics_pending = True

    def _publish_diagnostics(self) -> None:
        self._diagnostics_sent = wall_time()
        self._diagnostics_pending = False
        counts = self.core.counts
        status = self._guard_status
        if counts.total_rejected:
            status.level = DiagnosticStatus.ERROR
        elif counts.clamped_values or self._stale:
            status.level = DiagnosticStatus.WARN
        else:
            status.level = DiagnosticStatus.OK
        status.message = counts.last_problem or self._last_stale or 'no problem'
        status.values = [KeyValue(key=k, value=v) for k, v in counts.key_values()] + [
            KeyValue(key='stale_switched_off', value=str(self._stale)),
            KeyValue(key='last_stale', value=self._last_stale)]
        self._diagnostics.header.stamp.sec, self._diagnostics.header.stamp.nanosec = \
            self.step_time.stamp(self.core.k)
        self._diagnostics_pub.publish(self._diagnostics)


def main(args: 'list[str] | None' = None) -> int:
    return run_node(MuscleNode, 'muscles', args)


if __name__ == '__main__':
    exit_process(main())
