"""Recorder node: every topic of the run into one MCAP file, as rosbag2 would write it.

Subscribes as raw CDR (no deserialization) to ``joint_states``,
``fes/muscle_states``, ``fes/stimulation``, ``/clock``, ``diagnostics`` and
``robot_description`` and writes each message with
:class:`fes_sim.recording.McapWriter`; log time = publish time = the
message's header stamp (simulated time; for ``/clock`` its value, for
messages without a sim-time stamp the recorder's current simulated time).

It is a lockstep participant: it reports progress to the coordinator only
once it holds every output stamped up to that step, so the run can never
outpace the recording, and nothing is lost. The file is finalised when the
coordinator ends the run (or on Ctrl-C); a killed recorder leaves a file
readable up to its last flushed chunk.
"""

from pathlib import Path
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from fes_sim_msgs.msg import MuscleStates, Stimulation
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from fes_sim.lockstep import header_of_cdr, NS_PER_S, RecorderCore, StepTime
from fes_sim.nodes._common import (declare, declare_scenario, declare_strings, LATCHED_QOS,
                                   LOCKSTEP_QOS, MuscleStatesReader, Participant,
                                   spin_until_finished, TOPIC_CLOCK, TOPIC_DIAGNOSTICS,
                                   TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES,
                                   TOPIC_ROBOT_DESCRIPTION, TOPIC_STIMULATION)
from fes_sim.recording import McapWriter, QosProfile
from fes_sim.recording.schema import CLOCK_QOS as CLOCK_RECORDED_QOS

_LOCKSTEP_RECORDED_QOS = QosProfile(reliability='reliable', durability='volatile',
                                    history='keep_last', depth=LOCKSTEP_QOS.depth)
_LATCHED_RECORDED_QOS = QosProfile(reliability='reliable', durability='transient_local',
                                   history='keep_last', depth=1)


class RecorderNode(Participant):
    """Writes the run to ``output`` (module docstring)."""

    def __init__(self, node_name: str = 'recorder', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = declare_scenario(self)
        spec = self.get_parameter('scenario').value
        output = declare(self, 'output', 'run.mcap', 'MCAP file to write (overwritten).')
        sources = declare_strings(
            self, 'stimulation_sources', scenario.external.lockstep_sources,
            'Lockstep stimulation sources whose messages must be in before a step counts '
            'as recorded (default from the scenario).')
        self._body_node = declare(self, 'body_node', 'body', 'Node name of the body.')
        self.step_time = StepTime(scenario.step_s)
        self.core = RecorderCore(scenario, sources)
        self._muscle_reader = MuscleStatesReader()
        path = Path(output)
        if path.parent and not path.parent.is_dir():
            raise ValueError(f'recorder: directory of {output!r} does not exist')
        self._writer = McapWriter(path)
        text = spec if '\n' in spec else Path(spec).read_text(encoding='utf-8')
        self._writer.add_scenario(scenario.name, text, scenario.description)
        topics = (
            (TOPIC_JOINT_STATES, JointState, _LOCKSTEP_RECORDED_QOS, LOCKSTEP_QOS,
             self._on_joint_state),
            (TOPIC_MUSCLE_STATES, MuscleStates, _LOCKSTEP_RECORDED_QOS, LOCKSTEP_QOS,
             self._on_muscle_states),
            (TOPIC_STIMULATION, Stimulation, _LOCKSTEP_RECORDED_QOS, LOCKSTEP_QOS,
             self._on_stimulation),
            (TOPIC_CLOCK, Clock, CLOCK_RECORDED_QOS, LOCKSTEP_QOS, self._on_clock),
            (TOPIC_DIAGNOSTICS, DiagnosticArray, QosProfile(), 10, self._on_unstamped),
            (TOPIC_ROBOT_DESCRIPTION, String, _LATCHED_RECORDED_QOS, LATCHED_QOS,
             self._on_unstamped),
        )
        self._names: dict[str, str] = {}
        self._last_stamp: dict[tuple[str, str], int] = {}
        for topic, kind, recorded_qos, qos, handler in topics:
            name = self.resolve_topic_name(topic)
            self._names[topic] = name
            type_name = kind.__module__.split('.')[0] + '/msg/' + kind.__name__
            self._writer.add_topic(name, type_name, recorded_qos)
            self.create_subscription(kind, topic, self._bind(name, handler), qos, raw=True)
        self.get_logger().info(f'recording to {path}')
        self.start()

    def _bind(self, name: str, handler: Any) -> Any:
        return lambda data: handler(name, data)

    def publish_output(self) -> None:
        """The recorder's output is its progress (acknowledgements), nothing else."""

    def _write(self, topic: str, data: bytes, stamp_ns: int) -> None:
        if not self._writer.closed:
            self._writer.write(topic, data, max(0, stamp_ns))

    def _stamped(self, topic: str, data: bytes) -> 'tuple[int, str] | None':
        try:
            sec, nanosec, frame_id = header_of_cdr(data)
        except ValueError:
            return None
        stamp_ns = sec * NS_PER_S + nanosec
        # Participants repeat their t_0 output until the run starts: keep the first.
        key = (topic, frame_id)
        if not (stamp_ns == 0 and self._last_stamp.get(key) == 0):
            self._write(topic, data, stamp_ns)
        self._last_stamp[key] = stamp_ns
        k = self.step_time.step_of(sec, nanosec)
        return (k, frame_id) if k is not None else None

    def _on_joint_state(self, topic: str, data: bytes) -> None:
        got = self._stamped(topic, data)
        if got is not None and got[1] == self._body_node:
            self.core.put_joint_state(got[0])
            self.inputs_changed()

    def _on_muscle_states(self, topic: str, data: bytes) -> None:
        got = self._stamped(topic, data)
        if got is None:
            return
        try:
            _, _, _, names, _ = self._muscle_reader.read(data)
        except ValueError as err:
            self.get_logger().warning(str(err), throttle_duration_sec=5.0)
            return
        self.core.put_muscle_states(got[1], got[0], len(names))
        self.inputs_changed()

    def _on_stimulation(self, topic: str, data: bytes) -> None:
        got = self._stamped(topic, data)
        if got is not None:
            self.core.put_stimulation(got[1], got[0])
            self.inputs_changed()

    def _on_clock(self, topic: str, data: bytes) -> None:
        if len(data) >= 12:
            sec, nanosec = int.from_bytes(data[4:8], 'little', signed=True), \
                int.from_bytes(data[8:12], 'little')
            self._write(topic, data, sec * NS_PER_S + nanosec)

    def _on_unstamped(self, topic: str, data: bytes) -> None:
        self._write(topic, data, self.step_time.stamp_ns(self.core.k))

    def on_done(self) -> None:
        self._close()

    def _close(self) -> None:
        if not self._writer.closed:
            self._writer.close()
            self.get_logger().info(f'wrote {self._writer.message_count} messages to '
                                   f'{self._writer.path}')

    def destroy_node(self) -> None:
        self._close()
        super().destroy_node()


def main(args: 'list[str] | None' = None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        node = RecorderNode()
        executor = EventsExecutor()
        executor.add_node(node)
        spin_until_finished(executor, [node])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError) as err:
        print(f'recorder: error: {err}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return node.exit_code if node is not None else 1


if __name__ == '__main__':
    sys.exit(main())
