"""The nodes' fast path (fes_sim.ros.fast_io.FastIO): verified once, or the node does not start."""

from fes_sim_msgs.msg import MuscleStates, Stimulation
from geometry_msgs.msg import TransformStamped
import pytest
from rclpy.serialization import deserialize_message
from tf2_msgs.msg import TFMessage

from fes_sim.ros.fast_io import FastIO, fixed_layout, LayoutMismatch
from fes_sim.ros.topics import MUSCLE_FIELDS, STIMULATION_FIELDS


def test_a_layout_the_serializer_does_not_confirm_stops_the_node_naming_the_type():
    with pytest.raises(LayoutMismatch, match=r'^fes_sim_msgs/msg/MuscleStates: '):
        FastIO(MuscleStates, 'muscles', ['a', 'b'], tuple(reversed(MUSCLE_FIELDS)))


def test_the_layouts_of_other_names_are_the_verified_ones():
    io = FastIO(Stimulation, 'stimulator', ['a', 'bb', 'ccc', 'dddd'], STIMULATION_FIELDS,
                'channel')
    for channels in [(), ('bb',), ('ccc', 'a'), ('a', 'bb', 'ccc', 'dddd')]:
        expected = fixed_layout(Stimulation, 'stimulator', channels,
                                [(f, len(channels)) for f in STIMULATION_FIELDS], 'channel')
        layout = io.layout(channels)
        assert io.layout(channels) is layout
        assert bytes(layout.template) == bytes(expected.template)
        msg = deserialize_message(layout.stamped(3, 4), Stimulation)
        assert tuple(msg.channel) == channels and msg.header.frame_id == 'stimulator'


def test_transforms_are_verified_with_the_probe_poses():
    msg = TFMessage(transforms=[TransformStamped(), TransformStamped()])
    for t, (parent, child) in zip(msg.transforms, [('world', 'pelvis'), ('pelvis', 'femur')]):
        t.header.frame_id, t.child_frame_id = parent, child
    probe = [[float(7 * i + j) + 0.5 for j in range(7)] for i in range(2)]
    layout = FastIO.transforms(msg, probe)
    got = deserialize_message(layout.pack(12, 345678, probe), TFMessage)
    assert got == msg
    with pytest.raises(LayoutMismatch, match=r'^tf2_msgs/msg/TFMessage: '):
        FastIO.transforms(msg, probe[:1])


def test_the_clock_bytes_are_the_serializer_s():
    FastIO.verify_clock()


def test_the_cycling_bytes_are_verified_and_deserialize():
    from fes_sim_msgs.msg import Cycling
    from fes_sim.wire.fields import CYCLING_MUSCLE_SIGNAL
    layout = FastIO.cycling('body', ['right_vasti', 'left_vasti', 'left_hamstrings'])
    layout.view(CYCLING_MUSCLE_SIGNAL)[:] = (2.0, -1.0, 0.5)
    msg = deserialize_message(layout.pack((7, 8, 1.0, 50.0, 3.5, -5.0, 18.0, 4.25)), Cycling)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == \
        (7, 8, 'body')
    assert (msg.crank_angle, msg.cadence, msg.muscle_torque, msg.load_torque, msg.power,
            msg.distance) == (1.0, 50.0, 3.5, -5.0, 18.0, 4.25)
    assert list(msg.name) == ['right_vasti', 'left_vasti', 'left_hamstrings']
    assert list(msg.crank_torque) == [2.0, -1.0, 0.5]


def test_the_imu_bytes_are_verified_and_deserialize():
    from sensor_msgs.msg import Imu
    layout = FastIO.imu('right_pedal')
    values = (0.0, 0.5, 0.0, 0.75, 0.0, 5.25, 0.0, -3.0, 0.0, 9.5)
    msg = deserialize_message(layout.pack((7, 8, *values)), Imu)
    assert msg.header.frame_id == 'right_pedal' and msg.header.stamp.nanosec == 8
    assert (msg.orientation.y, msg.orientation.w, msg.angular_velocity.y,
            msg.linear_acceleration.x, msg.linear_acceleration.z) == (0.5, 0.75, 5.25, -3.0, 9.5)
    assert list(msg.linear_acceleration_covariance) == [0.0] * 9
