"""Recordings of messages serialized by rclpy: the reader matches rclpy's own decoding.

rclpy's serialize_message leaves unspecified padding and trailing bytes in
its output; the bulk decoder must ignore them. No rclpy.init() needed.
"""
from builtin_interfaces.msg import Time
from fes_sim_msgs.msg import MuscleStates, Stimulation
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.recording import McapWriter, Recording
from fes_sim.wire.fields import MUSCLE_SIGNALS
from fes_sim.wire.layout import decode_message, encode_message
from fes_sim.wire.messages import MESSAGE_FIELDS

MUSCLES = ['right_quadriceps', 'right_hamstrings', 'left_quadriceps', 'left_hamstrings']
TYPES = {'/joint_states': JointState, '/muscle_states': MuscleStates,
         '/stimulation': Stimulation, '/clock': Clock}
TYPE_NAMES = {'/joint_states': 'sensor_msgs/msg/JointState',
              '/muscle_states': 'fes_sim_msgs/msg/MuscleStates',
              '/stimulation': 'fes_sim_msgs/msg/Stimulation',
              '/clock': 'rosgraph_msgs/msg/Clock'}


def stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)


def messages(n: int, rng: np.random.Generator):
    """(topic, t_ns, message) in publication order."""
    for k in range(n):
        t_ns = 999_500_000 + k * 1_000_000
        js = JointState()
        js.header.stamp = stamp(t_ns)
        js.header.frame_id = 'pelvis'
        js.name = list(JOINT_NAMES)
        js.position = rng.normal(size=36)
        js.velocity = [] if k % 5 == 0 else rng.normal(size=36)
        js.effort = rng.normal(size=36)
        yield '/joint_states', t_ns, js
        ms = MuscleStates()
        ms.header.stamp = stamp(t_ns)
        ms.name = MUSCLES
        for signal in MUSCLE_SIGNALS:
            setattr(ms, signal, rng.normal(size=4))
        yield '/muscle_states', t_ns, ms
        yield '/clock', t_ns, Clock(clock=stamp(t_ns))
        if k % 7 == 0:
            st = Stimulation()
            st.header.stamp = stamp(t_ns)
            st.channel = MUSCLES[:1 + k % 4]
            st.pulse_width = rng.uniform(0, 5e-4, len(st.channel))
            st.intensity = rng.uniform(0, 0.1, len(st.channel))
            st.frequency = rng.uniform(0, 100, len(st.channel))
            yield '/stimulation', t_ns, st


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp('rclpy') / 'run.mcap'
    written = {topic: [] for topic in TYPES}
    with McapWriter(path, chunk_size=48 * 1024) as writer:
        for topic, type_name in TYPE_NAMES.items():
            writer.add_topic(topic, type_name)
        for topic, t_ns, msg in messages(250, np.random.default_rng(7)):
            data = serialize_message(msg)
            writer.write(topic, data, t_ns + 20_000, t_ns)
            written[topic].append(data)
    return path, written


def test_payloads_and_rclpy_decoding_round_trip(recording):
    path, written = recording
    with Recording.open(path) as rec:
        for topic, payloads in written.items():
            assert rec.raw_messages(topic).payloads == payloads
        decoded = rec.decode()
    js, ms = decoded['/joint_states'], decoded['/muscle_states']
    st, ck = decoded['/stimulation'], decoded['/clock']
    for i, data in enumerate(written['/joint_states']):
        msg = deserialize_message(data, JointState)
        assert js.names == tuple(msg.name) and js.frame_id == msg.header.frame_id
        assert js.stamp_ns[i] == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert js.position[i].tolist() == list(msg.position)
        assert js.effort[i].tolist() == list(msg.effort)
        if len(msg.velocity):
            assert js.velocity[i].tolist() == list(msg.velocity)
        else:
            assert np.isnan(js.velocity[i]).all()
    for i, data in enumerate(written['/muscle_states']):
        msg = deserialize_message(data, MuscleStates)
        for signal in MUSCLE_SIGNALS:
            assert ms.signal(signal)[i].tolist() == list(getattr(msg, signal))
    for i, data in enumerate(written['/stimulation']):
        msg = deserialize_message(data, Stimulation)
        assert st.channels[i] == tuple(msg.channel)
        assert st.pulse_width[i].tolist() == list(msg.pulse_width)
    for i, data in enumerate(written['/clock']):
        msg = deserialize_message(data, Clock)
        assert ck.clock_ns[i] == msg.clock.sec * 10**9 + msg.clock.nanosec
    assert np.all(js.log_time_ns - js.stamp_ns == 20_000)
    assert np.array_equal(js.publish_time_ns, js.stamp_ns)


def test_mcap_ros2_decodes_every_message_like_rclpy(recording):
    path, written = recording
    counters = dict.fromkeys(TYPES, 0)
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            i = counters[channel.topic]
            counters[channel.topic] += 1
            ours = deserialize_message(written[channel.topic][i], TYPES[channel.topic])
            if channel.topic == '/clock':
                assert msg.clock.nanosec == ours.clock.nanosec
            elif channel.topic == '/joint_states':
                assert list(msg.position) == list(ours.position)
            else:
                assert msg.header.stamp.nanosec == ours.header.stamp.nanosec
    assert counters == {t: len(p) for t, p in written.items()}


@pytest.mark.parametrize('topic', list(TYPES))
def test_encode_message_is_what_rclpy_reads(topic):
    (_, _, msg), = [m for m in messages(1, np.random.default_rng(1)) if m[0] == topic]
    fields = MESSAGE_FIELDS[TYPE_NAMES[topic]]
    values = decode_message(serialize_message(msg), fields)
    assert deserialize_message(encode_message(values, fields), TYPES[topic]) == msg
