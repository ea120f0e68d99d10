"""Small recordings for the recording tests, serialized without rclpy (fes_sim.wire).

``write_sample`` writes JointState (36 joints), MuscleStates (4 muscles),
Clock at 1 kHz and Stimulation every 10 ms with a changing set of channels,
interleaved irregularly (so both the strided and the gathered bulk paths
run), and returns every payload it wrote, per topic, in order.
"""

from pathlib import Path
from typing import Optional

import numpy as np

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.recording import McapWriter
from fes_sim.recording.schema import CLOCK_QOS, QosProfile
from fes_sim.wire.fields import MUSCLE_SIGNALS
from fes_sim.wire.layout import encode_message
from fes_sim.wire.messages import MESSAGE_FIELDS, model_state_constants

MUSCLES = ('right_quadriceps', 'right_hamstrings', 'left_quadriceps', 'left_hamstrings')
TOPICS = {'/joint_states': 'sensor_msgs/msg/JointState',
          '/muscle_states': 'fes_sim_msgs/msg/MuscleStates',
          '/stimulation': 'fes_sim_msgs/msg/Stimulation',
          '/clock': 'rosgraph_msgs/msg/Clock'}
# The muscles' own states in the sample: a DEMAR and a Ding 2003 muscle's, (muscle,
# state, unit) each, as MuscleStates carries them.
MODEL_STATES = (('right_quadriceps', 'k_c', 'N/m'), ('right_quadriceps', 'f_c', 'N'),
                ('right_quadriceps', 'eps_c', '1'), ('right_quadriceps', 'phi', '1'),
                ('right_hamstrings', 'c_n', '1'), ('right_hamstrings', 's', '1'),
                ('right_hamstrings', 'f', 'N'), ('right_hamstrings', 'a', 'N/s'),
                ('right_hamstrings', 'km', '1'), ('right_hamstrings', 'tau1', 's'))
SCENARIO_TEXT = 'name: sample_swing\ndescription: synthetic test data\nduration: 0.4\n'


def stamp(t_ns: int) -> dict:
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return {'header.stamp.sec': sec, 'header.stamp.nanosec': nanosec}


def joint_state(t_ns: int, rng: np.random.Generator, names=JOINT_NAMES,
                empty_velocity: bool = False, frame_id: str = '') -> bytes:
    n = len(names)
    return encode_message(
        {**stamp(t_ns), 'header.frame_id': frame_id, 'name': names,
         'position': rng.normal(size=n), 'velocity': [] if empty_velocity else rng.normal(size=n),
         'effort': rng.normal(size=n)}, MESSAGE_FIELDS[TOPICS['/joint_states']])


def muscle_states(t_ns: int, rng: np.random.Generator) -> bytes:
    values = {**stamp(t_ns), 'name': MUSCLES}
    values.update({s: rng.random(len(MUSCLES)) for s in MUSCLE_SIGNALS})
    values.update(model_state_constants(MODEL_STATES))
    values['state_value'] = rng.random(len(MODEL_STATES))
    return encode_message(values, MESSAGE_FIELDS[TOPICS['/muscle_states']])


def stimulation(t_ns: int, channels, rng: np.random.Generator) -> bytes:
    k = len(channels)
    return encode_message(
        {**stamp(t_ns), 'channel': channels, 'pulse_width': rng.uniform(0, 5e-4, k),
         'intensity': rng.uniform(0, 0.1, k), 'frequency': rng.choice([0.0, 50.0, 100.0], k)},
        MESSAGE_FIELDS[TOPICS['/stimulation']])


def clock(t_ns: int) -> bytes:
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return encode_message({'clock.sec': sec, 'clock.nanosec': nanosec},
                          MESSAGE_FIELDS[TOPICS['/clock']])


def write_sample(path: Path, n_steps: int = 400, compression: str = 'zstd',
                 chunk_size: int = 32 * 1024, flush_interval_ms: Optional[float] = 1000.0,
                 seed: int = 0, close: bool = True, empty_velocity_every: int = 0,
                 background: bool = False):
    """Write the sample; return (payloads per topic, log times per topic, writer)."""
    rng = np.random.default_rng(seed)
    payloads = {topic: [] for topic in TOPICS}
    log_times = {topic: [] for topic in TOPICS}
    writer = McapWriter(path, compression=compression, chunk_size=chunk_size,
                        flush_interval_ms=flush_interval_ms, background=background)
    writer.add_topic('/joint_states', TOPICS['/joint_states'])
    writer.add_topic('/muscle_states', TOPICS['/muscle_states'], QosProfile(depth=5))
    writer.add_topic('/stimulation', TOPICS['/stimulation'],
                     QosProfile(durability='transient_local', depth=1))
    writer.add_topic('/clock', TOPICS['/clock'], CLOCK_QOS)
    writer.add_scenario('sample_swing', SCENARIO_TEXT, 'synthetic test data')

    def put(topic: str, data: bytes, t_ns: int) -> None:
        writer.write(topic, data, t_ns, t_ns - 1000 if t_ns >= 1000 else t_ns)
        payloads[topic].append(data)
        log_times[topic].append(t_ns)

    for k in range(n_steps):
        t_ns = k * 1_000_000
        order = list(TOPICS) if rng.random() < 0.7 else list(reversed(TOPICS))
        for topic in order:
            if topic == '/joint_states':
                empty = bool(empty_velocity_every) and k % empty_velocity_every == 0
                put(topic, joint_state(t_ns, rng, empty_velocity=empty), t_ns)
            elif topic == '/muscle_states':
                put(topic, muscle_states(t_ns, rng), t_ns)
            elif topic == '/clock':
                put(topic, clock(t_ns), t_ns)
            elif k % 10 == 0:
                channels = MUSCLES[:1 + (k // 10) % len(MUSCLES)]
                put(topic, stimulation(t_ns, channels, rng), t_ns)
    if close:
        writer.close()
    return payloads, log_times, writer
