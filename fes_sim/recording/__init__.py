"""Recordings of fes_sim runs: MCAP as rosbag2 (Jazzy) writes it, what ran, how to replay it.

Pure Python and numpy: nothing here imports rclpy. The writer takes messages
already serialized (CDR bytes); the reader decodes the fixed-layout messages
fes_sim publishes into numpy arrays.

- :mod:`~fes_sim.recording.schema`: ros2msg schema text, type hash, QoS YAML;
- :mod:`~fes_sim.recording.writer`: :class:`McapWriter`;
- :mod:`~fes_sim.recording.reader`: :class:`Recording` (also cut files), the facade over
  :mod:`~fes_sim.recording.scan` (the MCAP record scanner),
  :mod:`~fes_sim.recording.decode` (bulk decoding of a topic) and
  :mod:`~fes_sim.recording.tables` (the result types);
- :mod:`~fes_sim.recording.run_nodes`: the nodes of a run as plain data;
- :mod:`~fes_sim.recording.provenance`: what ran (nodes, parameters, message counts);
- :mod:`~fes_sim.recording.run_file`: the recorder's file (opened with its run, the count
  check stored, closed);
- :mod:`~fes_sim.recording.run_check`: after a run, whether its file holds every message;
- :mod:`~fes_sim.recording.replay_plan`: what ``fes-sim play`` publishes, when, with which QoS.

The CDR codec is :mod:`fes_sim.wire` (message specs: :mod:`fes_sim.wire.messages`); the
commands ``info``, ``plot`` and ``export`` are :mod:`fes_sim.cli.info`,
:mod:`fes_sim.cli.plot` and :mod:`fes_sim.cli.export`.
"""

from fes_sim.recording.reader import (
    Attachment, Clock, Cycling, JointStates, MuscleStates, RawMessage, RawMessages, Recording,
    Stimulation, TopicInfo)
from fes_sim.recording.schema import (
    CLOCK_QOS, offered_qos_profiles_yaml, QosProfile, ros2msg_schema, type_hash)
from fes_sim.recording.writer import McapWriter

__all__ = [
    'Attachment', 'CLOCK_QOS', 'Clock', 'Cycling', 'JointStates', 'McapWriter', 'MuscleStates',
    'QosProfile', 'RawMessage', 'RawMessages', 'Recording', 'Stimulation', 'TopicInfo',
    'offered_qos_profiles_yaml', 'ros2msg_schema', 'type_hash',
]
