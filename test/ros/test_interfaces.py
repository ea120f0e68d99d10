"""fes_sim_msgs between two nodes in one process, over the loopback-only DDS set-up."""
import json
import os
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

from ament_index_python.packages import get_package_share_directory
from builtin_interfaces.msg import Time
from fes_sim_msgs.msg import MuscleStates, Stimulation
import numpy as np
import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from ros_helpers import wait_for

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
FASTDDS_NAMESPACE = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
TIMEOUT_S = 10.0


def make_stimulation() -> Stimulation:
    return Stimulation(
        header=Header(stamp=Time(sec=1, nanosec=250_000_000), frame_id=''),
        channel=['right_quadriceps', 'right_hamstrings'],
        pulse_width=[3e-4, 0.0],
        intensity=[0.05, 0.0],
        frequency=[25.0, 0.0],
    )


def make_muscle_states() -> MuscleStates:
    return MuscleStates(
        header=Header(stamp=Time(sec=2, nanosec=5_000_000), frame_id=''),
        name=['right_quadriceps', 'right_hamstrings'],
        u=[100.0, -10.0],
        alpha=[0.75, 0.0],
        k_c=[7.5e3, 0.0],
        f_c=[375.0, 1.5],
        eps_c=[-0.02, 0.01],
        eps=[-0.005, 0.004],
        length=[0.4895, 0.4940],
        force=[375.0, 1.5],
        fatigue=[0.9, 1.0],
        activation=[0.25, 0.0],
    )


def assert_fields_equal(received, sent) -> None:
    for field in sent.get_fields_and_field_types():
        assert getattr(received, field) == getattr(sent, field), field


def exchange(context, executor, message_type, message):
    """Publish `message` from one node to another; return what the other received."""
    sender = rclpy.create_node('sender', context=context)
    receiver = rclpy.create_node('receiver', context=context)
    received = []
    try:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        publisher = sender.create_publisher(message_type, 'topic', qos)
        receiver.create_subscription(message_type, 'topic', received.append, qos)
        executor.add_node(sender)
        executor.add_node(receiver)
        assert wait_for(lambda: publisher.get_subscription_count() > 0, TIMEOUT_S, executor), \
            'the subscription was never matched'
        publisher.publish(message)
        assert wait_for(lambda: len(received) > 0, TIMEOUT_S, executor), 'nothing received'
    finally:
        sender.destroy_node()
        receiver.destroy_node()
    assert len(received) == 1
    return received[0]


def test_stimulation_passes_between_nodes(context, executor):
    sent = make_stimulation()
    assert_fields_equal(exchange(context, executor, Stimulation, sent), sent)


def test_muscle_states_pass_between_nodes(context, executor):
    sent = make_muscle_states()
    assert_fields_equal(exchange(context, executor, MuscleStates, sent), sent)


@pytest.mark.parametrize('message', [make_stimulation(), make_muscle_states()],
                         ids=['Stimulation', 'MuscleStates'])
def test_serialization_round_trip(message):
    data = serialize_message(message)
    assert isinstance(data, bytes) and len(data) > 0
    assert_fields_equal(deserialize_message(data, type(message)), message)


@pytest.mark.parametrize('type_name', ['Stimulation', 'MuscleStates'])
def test_type_hash_files_are_installed(type_name):
    path = pathlib.Path(get_package_share_directory('fes_sim_msgs')) / 'msg' / f'{type_name}.json'
    hashes = json.loads(path.read_text())['type_hashes']
    own = [h for h in hashes if h['type_name'] == f'fes_sim_msgs/msg/{type_name}']
    assert len(own) == 1 and own[0]['hash_string'].startswith('RIHS01_')


def test_environment_is_loopback_only():
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert os.environ['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
    assert 'ROS_STATIC_PEERS' not in os.environ
    assert 100 <= int(os.environ['ROS_DOMAIN_ID']) <= 200
    profile = pathlib.Path(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'])
    assert profile == REPO_ROOT / 'config' / 'fastdds_localhost.xml'
    assert profile.is_file()

    root = ElementTree.parse(profile).getroot()
    transports = {
        descriptor.findtext('dds:transport_id', namespaces=FASTDDS_NAMESPACE): descriptor
        for descriptor in root.iterfind('.//dds:transport_descriptor', FASTDDS_NAMESPACE)
    }
    defaults = [participant
                for participant in root.iterfind('.//dds:participant', FASTDDS_NAMESPACE)
                if participant.get('is_default_profile') == 'true']
    assert len(defaults) == 1
    rtps = defaults[0].find('dds:rtps', FASTDDS_NAMESPACE)
    assert rtps.findtext('dds:useBuiltinTransports', namespaces=FASTDDS_NAMESPACE) == 'false'
    used = [element.text
            for element in rtps.iterfind('dds:userTransports/dds:transport_id', FASTDDS_NAMESPACE)]
    kinds = sorted(transports[name].findtext('dds:type', namespaces=FASTDDS_NAMESPACE)
                   for name in used)
    assert kinds == ['SHM', 'UDPv4']
    for name in used:
        descriptor = transports[name]
        if descriptor.findtext('dds:type', namespaces=FASTDDS_NAMESPACE) == 'UDPv4':
            whitelist = [element.text for element in descriptor.iterfind(
                'dds:interfaceWhiteList/*', FASTDDS_NAMESPACE)]
            assert whitelist == ['127.0.0.1']


def test_profile_loads_without_errors():
    """A node in a fresh process (which reads the profile) prints no Fast DDS error."""
    script = (
        'import rclpy\n'
        'rclpy.init()\n'
        'node = rclpy.create_node("profile_check")\n'
        'node.destroy_node()\n'
        'rclpy.shutdown()\n'
    )
    result = subprocess.run([sys.executable, '-c', script], env=os.environ.copy(),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'XMLPARSER' not in result.stderr and 'Error' not in result.stderr, result.stderr


@pytest.mark.parametrize('frame_id', ['', 'a', 'ab', 'abc', 'muscles', 'coordinator', 'ns/body'])
@pytest.mark.parametrize('text', ['', 'x', 'counts {"/tf": 76}'])
def test_control_messages_packed_by_hand_match_the_serializer(frame_id, text):
    """Control messages StepAck / StepPermit go out and come in as bytes (fes_sim.wire.messages).

    The same bytes as rclpy's serializer wherever a reader looks (not the padding), read back
    exactly.
    """
    from fes_sim.wire.messages import (decode_stamped, encode_stamped, STEP_ACK_FIELDS,
                                       STEP_PERMIT_FIELDS)
    from fes_sim_msgs.msg import StepAck, StepPermit

    ack = StepAck(epoch=7, step=2 ** 40 + 3, kind=StepAck.ERROR, message=text)
    ack.header.frame_id = frame_id
    ack.header.stamp.sec, ack.header.stamp.nanosec = 12, 345_678_000
    ours = encode_stamped(STEP_ACK_FIELDS, frame_id, 12, 345_678_000,
                          (7, 2 ** 40 + 3, StepAck.ERROR, text))
    permit = StepPermit(epoch=2, step=64, step_size=1e-3, command=StepPermit.DONE)
    permit.header.frame_id = frame_id
    ours_permit = encode_stamped(STEP_PERMIT_FIELDS, frame_id, 0, 0,
                                 (2, 64, 1e-3, StepPermit.DONE))
    for msg, packed, fields in ((ack, ours, STEP_ACK_FIELDS),
                                (permit, ours_permit, STEP_PERMIT_FIELDS)):
        theirs = serialize_message(msg)
        assert len(packed) == len(theirs)
        assert deserialize_message(packed, type(msg)) == msg
        for data in (packed, theirs):
            got = decode_stamped(fields, data)
            assert (got.frame_id, got.sec, got.nanosec) == (
                frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec)
            assert all(getattr(got, name) == getattr(msg, name) for name, _ in fields)


@pytest.mark.parametrize('frame_id', ['', 'abc', 'coordinator'])
def test_control_message_templates_pack_what_the_encoder_does(frame_id):
    """The preallocated acks and permits (fes_sim.wire.messages.stamped_layout) of the nodes."""
    from fes_sim.wire.messages import (encode_stamped, stamped_layout, STEP_ACK_FIELDS,
                                       STEP_PERMIT_FIELDS)
    from fes_sim_msgs.msg import StepPermit

    ack = stamped_layout(STEP_ACK_FIELDS, frame_id)
    permit = stamped_layout(STEP_PERMIT_FIELDS, frame_id)
    for sec, nanosec, epoch, step, code in ((0, 0, 0, 0, 0), (3, 999_999_999, 2, 2 ** 40, 3),
                                            (-1, 5, 2 ** 32 - 1, 17, 1)):
        assert ack.pack((sec, nanosec, epoch, step, code)) == encode_stamped(
            STEP_ACK_FIELDS, frame_id, sec, nanosec, (epoch, step, code, ''))
        packed = permit.pack((sec, nanosec, epoch, step, 1e-3, code % 3))
        assert packed == encode_stamped(STEP_PERMIT_FIELDS, frame_id, sec, nanosec,
                                        (epoch, step, 1e-3, code % 3))
        msg = deserialize_message(packed, StepPermit)
        assert (msg.header.stamp.sec, msg.epoch, msg.step, msg.command) == (
            sec, epoch, step, code % 3)


@pytest.mark.parametrize('data', [b'', b'\x00\x01\x00\x00' + b'\x00' * 8,
                                  b'\x00\x01\x00\x00' + b'\x00' * 8 + b'\xff\xff\x00\x00abc',
                                  b'garbage garbage garbage'])
def test_malformed_control_messages_are_refused(data):
    from fes_sim.wire.messages import decode_stamped, STEP_ACK_FIELDS
    with pytest.raises(ValueError):
        decode_stamped(STEP_ACK_FIELDS, data)


@pytest.mark.parametrize('frames', [
    [('right_thigh', 'right_shank')],
    [('world', 'pelvis'), ('pelvis', 'abdomen'), ('ab', 'c')],
    [('', 'x'), ('abc', 'abcd')]])
def test_tf_layout_packs_what_the_serializer_does(frames):
    """/tf goes out as bytes (wire.messages.TransformsLayout): rclpy reads them back exactly."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
    from fes_sim.wire.messages import transform_header_of_cdr, TransformsLayout

    layout = TransformsLayout(frames)
    poses = [[0.25 * i - 1.5 + j for j in range(7)] for i in range(len(frames))]
    msg = TFMessage()
    for (parent, child), pose in zip(frames, poses):
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.header.stamp.sec, t.header.stamp.nanosec = 3, 999_000_001
        (t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
         t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
         t.transform.rotation.w) = pose
        msg.transforms.append(t)
    assert layout.verify(serialize_message(msg), 3, 999_000_001, poses)
    assert transform_header_of_cdr(serialize_message(msg)) == (3, 999_000_001, frames[0][0])
    assert deserialize_message(layout.pack(3, 999_000_001, poses), TFMessage) == msg
    # Another stamp and pose into the same buffer: the new values, not the old.
    moved = [[p + 10.0 for p in pose] for pose in poses]
    got = deserialize_message(layout.pack(-2, 5, moved), TFMessage)
    assert [t.transform.rotation.w for t in got.transforms] == [p[6] for p in moved]
    assert all((t.header.stamp.sec, t.header.stamp.nanosec) == (-2, 5) for t in got.transforms)
    assert not layout.verify(serialize_message(got), 3, 999_000_001, poses)


@pytest.mark.parametrize('sec, nanosec', [(0, 0), (12, 345678), (2**31 - 1, 999_999_999)])
def test_clock_bytes_are_the_serializers(sec, nanosec):
    """/clock goes out as the serializer's bytes (messages.clock_layout), read back exactly."""
    from rosgraph_msgs.msg import Clock
    from fes_sim.wire.messages import clock_layout, clock_of_cdr

    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec, nanosec
    ours = clock_layout().pack((sec, nanosec))
    assert ours == serialize_message(msg)
    assert deserialize_message(ours, Clock) == msg
    assert clock_of_cdr(serialize_message(msg)) == (sec, nanosec)


def test_message_blocks_span_the_arrays_the_serializer_writes():
    """One (fields, n) view fills all the float64[] arrays of a MuscleStates / JointState."""
    import numpy as np
    from sensor_msgs.msg import JointState
    from fes_sim.ros.fast_io import fixed_layout, muscle_states_layout
    from fes_sim.ros.topics import JOINT_FIELDS, MUSCLE_FIELDS
    from fes_sim.wire.messages import NamedArraysLayout

    names = ['a', 'bb', 'ccc']
    labels = [('a', 'phi', '1'), ('bb', 'c_n', '1'), ('bb', 'a', 'N/s')]
    layout = muscle_states_layout('muscles', names, labels)
    values = np.arange(3.0 * len(MUSCLE_FIELDS)).reshape(len(MUSCLE_FIELDS), 3) - 7.5
    layout.block(MUSCLE_FIELDS)[:] = values
    layout.view('state_value')[:] = [0.5, 0.25, 3000.0]
    layout.set_stamp(4, 5)
    msg = deserialize_message(bytes(layout.template), MuscleStates)
    for row, field in zip(values, MUSCLE_FIELDS):
        assert list(getattr(msg, field)) == list(row)
    assert list(msg.name) == names and msg.header.frame_id == 'muscles'
    assert list(msg.state_name) == ['a/phi', 'bb/c_n', 'bb/a']
    assert list(msg.state_unit) == ['1', '1', 'N/s'] and list(msg.state_value) == [
        0.5, 0.25, 3000.0]
    # Without the model-state fields the bytes are not the message's.
    assert fixed_layout(MuscleStates, 'muscles', names, [(f, 3) for f in MUSCLE_FIELDS]) is None
    joints = fixed_layout(JointState, 'body', names, [(f, 3) for f in JOINT_FIELDS])
    state = JointState(name=names, position=[1.0, 2.0, 3.0], velocity=[4.0, 5.0, 6.0],
                       effort=[7.0, 8.0, 9.0])
    state.header.frame_id = 'body'
    data = serialize_message(state)
    assert joints.matches(data)
    block = joints.read_block(data, JOINT_FIELDS[:2])
    assert block.tolist() == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    assert not block.flags.writeable
    uneven = NamedArraysLayout('x', names, [('u', 3), ('v', 2)])
    with pytest.raises(ValueError, match='not one regular block'):
        uneven.block(('u', 'v'))


@pytest.mark.parametrize('channels', [(), ('right_quadriceps',),
                                      ('right_quadriceps', 'left_hamstrings')])
def test_stimulation_bytes_are_what_a_typed_publish_sends(context, executor, channels):
    """The stimulator publishes the very CDR bytes a typed publish puts on the wire.

    It packs them with fes_sim.wire.messages.NamedArraysLayout; they match also for an empty
    message, where serialize_message leaves 8 more bytes (which rosbags' reader
    refuses).
    """
    from fes_sim.ros.fast_io import fixed_layout, LayoutReader
    from fes_sim.ros.topics import STIMULATION_FIELDS

    layout = fixed_layout(Stimulation, 'stimulator', channels,
                          [(f, len(channels)) for f in STIMULATION_FIELDS], 'channel')
    assert layout is not None
    values = [[1e-4 * (i + 1), 0.01 * (i + 2), 20.0 + i] for i in range(len(channels))]
    if channels:
        layout.block(STIMULATION_FIELDS)[:] = np.array(values).T
    msg = Stimulation(header=Header(stamp=Time(sec=3, nanosec=7), frame_id='stimulator'),
                      channel=list(channels), pulse_width=[v[0] for v in values],
                      intensity=[v[1] for v in values], frequency=[v[2] for v in values])
    node = rclpy.create_node('wire', context=context)
    executor.add_node(node)
    got = []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Stimulation, 'wire_stimulation', got.append, qos, raw=True)
    pub = node.create_publisher(Stimulation, 'wire_stimulation', qos)
    assert wait_for(lambda: pub.get_subscription_count() == 1, TIMEOUT_S, executor)
    pub.publish(msg)
    pub.publish(layout.stamped(3, 7))
    assert wait_for(lambda: len(got) == 2, TIMEOUT_S, executor)
    assert got[1] == got[0]
    assert deserialize_message(got[1], Stimulation) == msg
    # The muscles' reader: the first message deserialized, its layout learnt, the
    # second read in place; both give the same values.
    reader = LayoutReader(Stimulation, 'channel', STIMULATION_FIELDS, STIMULATION_FIELDS)
    first, second = reader.read(got[0]), reader.read(got[1])
    assert first[:4] == second[:4] == ('stimulator', 3, 7, channels)
    assert [list(a) for a in first[4]] == [list(a) for a in second[4]] == \
        [[v[j] for v in values] for j in range(3)]
    node.destroy_node()


def test_every_truncated_control_message_is_refused():
    """Cut anywhere, an acknowledgement is refused with ValueError (never struct.error)."""
    from fes_sim.wire.messages import (decode_stamped, encode_stamped, STEP_ACK_FIELDS,
                                       STEP_PERMIT_FIELDS)
    for fields, values in ((STEP_ACK_FIELDS, (1, 2, 3, 'a message')),
                           (STEP_PERMIT_FIELDS, (1, 2, 1e-3, 0))):
        data = encode_stamped(fields, 'muscles', 5, 6, values)
        assert tuple(getattr(decode_stamped(fields, data), n) for n, _ in fields) == values
        for cut in range(len(data)):
            with pytest.raises(ValueError):
                decode_stamped(fields, data[:cut])


def test_contact_wrench_bytes_are_the_serializers():
    """fes/contact/{side}_foot go out as bytes (FastIO.wrench): rclpy reads them back exactly."""
    from geometry_msgs.msg import WrenchStamped
    from fes_sim.ros.fast_io import FastIO
    from fes_sim.wire.messages import header_of_cdr

    layout = FastIO.wrench('left_foot')
    values = (-3.5, 0.125, 358.25, 1.0, -12.5, 0.0)
    got = deserialize_message(layout.pack((7, 123_000_000, *values)), WrenchStamped)
    assert (got.header.frame_id, got.header.stamp.sec, got.header.stamp.nanosec) == \
        ('left_foot', 7, 123_000_000)
    assert (got.wrench.force.x, got.wrench.force.y, got.wrench.force.z, got.wrench.torque.x,
            got.wrench.torque.y, got.wrench.torque.z) == values
    assert header_of_cdr(serialize_message(got)) == (7, 123_000_000, 'left_foot')


def test_a_vertical_pelvis_moves_the_world_to_pelvis_transform():
    """With pelvis_vertical, /tf carries world -> pelvis at (0, 0, height), unrotated."""
    from tf2_msgs.msg import TFMessage
    from fes_sim.body.dynamics import Body, BodyConfig
    from fes_sim.ros.tf_output import TfOutput

    sent = []

    class Publisher:
        def publish(self, msg):
            sent.append(msg)

    body = Body(BodyConfig(pelvis_vertical=True, free_joints=('right_knee',)))
    tf = TfOutput(body, lambda kind, topic, qos: Publisher())
    assert tf.moving
    q, _ = body.initial_state()
    q[0] = 0.8125
    tf.publish(1, 0, body.joint_positions(q), q)
    first = deserialize_message(sent[-1], TFMessage).transforms[0]
    assert (first.header.frame_id, first.child_frame_id) == ('world', 'pelvis')
    t, r = first.transform.translation, first.transform.rotation
    assert (t.x, t.y, t.z, r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.8125, 0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize('names, n', [(['right_quadriceps', 'left_quadriceps'], 3), ([], 0),
                                      (['m'], 1)])
def test_emg_bytes_decode_with_the_emg_spec(names, n):
    """fes_sim.wire.messages.EMG_FIELDS reads what rclpy serializes, and encodes it back."""
    from fes_sim_msgs.msg import Emg
    from fes_sim.wire.layout import decode_message, encode_message
    from fes_sim.wire.messages import EMG_FIELDS
    msg = Emg(header=Header(stamp=Time(sec=3, nanosec=20_000_000), frame_id='amplifier'),
              name=names, sampling_rate=2000.0, first_sample=2**40 + 7, samples_per_muscle=n,
              samples=[0.25 * i - 1.0 for i in range(n * len(names))])
    data = serialize_message(msg)
    values = decode_message(data, EMG_FIELDS)
    assert values['header.stamp.sec'] == 3 and values['header.stamp.nanosec'] == 20_000_000
    assert values['header.frame_id'] == 'amplifier' and list(values['name']) == names
    assert values['sampling_rate'] == 2000.0 and values['first_sample'] == 2**40 + 7
    assert values['samples_per_muscle'] == n and list(values['samples']) == list(msg.samples)
    # Encoded back (padding bytes are the encoder's own): the serializer reads the same.
    again = deserialize_message(bytes(encode_message(values, EMG_FIELDS)), Emg)
    assert again == msg
