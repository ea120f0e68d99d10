"""/tf and /tf_static of a recorded run: what a 3D viewer (Foxglove, RViz) poses the body with.

A short swing-up (right knee free, every other joint held) is recorded at the
default tf_rate (the session's recording with a process per node,
test/system/conftest.py), and in this process at 200 Hz and with tf off. The
recording must hold /tf at the configured rate, stamped on the simulated-time grid, with the free
joint's transform; /tf_static once, with every held joint's; the two together
name each URDF joint's child link once; and the world pose of every link
composed from them must equal Pinocchio's forward kinematics of the recorded
URDF (``/robot_description``) at the recorded joint angles.
"""

import numpy as np
import pinocchio as pin
import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.urdf import JOINT_NAMES, joint_placements
from fes_sim.recording import Recording
from fes_sim.recording.provenance import read_count_check
from process_helpers import in_process, SWING_UP, SWING_UP_S  # noqa: I100

DURATION_S = 0.2
STEP_S = 1e-3
FREE_CHILD = 'right_shank'      # swing_up.yaml: the right knee is the only free joint
CHILD_LINKS = [p.child_link for p in joint_placements(Anthropometry.from_subject())]


def quaternion_matrix(rotation) -> np.ndarray:
    x, y, z, w = rotation.x, rotation.y, rotation.z, rotation.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def world_poses(transforms: list) -> dict:
    """Link -> (R, p) from the pelvis, walking the tf tree as a tf buffer would."""
    edges = {t.child_frame_id: t for t in transforms}
    poses = {'pelvis': (np.eye(3), np.zeros(3))}

    def pose(link):
        if link not in poses:
            t = edges[link]
            rotation, position = pose(t.header.frame_id)
            offset = t.transform.translation
            poses[link] = (rotation @ quaternion_matrix(t.transform.rotation),
                           position + rotation @ np.array([offset.x, offset.y, offset.z]))
        return poses[link]

    for link in edges:
        pose(link)
    return poses


@pytest.mark.parametrize('rate_hz', [None, 200.0, 0.0], ids=['default-50Hz', '200Hz', 'off'])
def test_recorded_tf_poses_the_body_at_the_configured_rate(tmp_path, capfd, request, rate_hz):
    if rate_hz is None:         # the default tf_rate
        rate_hz, duration_s = 50.0, SWING_UP_S
        path = request.getfixturevalue('swing_up_processes')
    else:
        duration_s, path = DURATION_S, tmp_path / 'run.mcap'
        code, err = in_process(capfd, 'run', SWING_UP, '--duration', duration_s, '--output',
                               path, '-q', '--single-process', '--set',
                               f'body.tf_rate={rate_hz:g}')
        assert code == 0, err
    with Recording.open(path) as rec:
        check = read_count_check(rec)
        assert check is not None and check['status'] == 'ok', check
        tf = rec.raw_messages('/tf')
        static = rec.raw_messages('/tf_static')
        urdf = deserialize_message(rec.raw_messages('/robot_description').payloads[0],
                                   String).data
        joints = rec.joint_states()
    if rate_hz == 0.0:
        assert len(tf.payloads) == 0 and len(static.payloads) == 0
        return
    assert check['topics']['/tf']['published'] == check['topics']['/tf']['recorded']
    period = round(1.0 / (rate_hz * STEP_S))
    n = round(duration_s / STEP_S) // period + 1
    expected_ns = [k * period * 1_000_000 for k in range(n)]
    assert tf.log_time_ns.tolist() == expected_ns
    assert len(static.payloads) == 1 and static.log_time_ns.tolist() == [0]
    fixed = deserialize_message(static.payloads[0], TFMessage).transforms
    assert sorted(t.child_frame_id for t in fixed) == sorted(
        set(CHILD_LINKS) - {FREE_CHILD})

    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    rows = {round(t / STEP_S): i for i, t in enumerate(joints.t)}
    moved = 0.0
    for stamp_ns, payload in zip(expected_ns, tf.payloads):
        moving = deserialize_message(payload, TFMessage).transforms
        assert [t.child_frame_id for t in moving] == [FREE_CHILD]
        assert [t.header.frame_id for t in moving] == ['right_thigh']
        assert all(t.header.stamp.sec * 10**9 + t.header.stamp.nanosec == stamp_ns
                   for t in moving)
        # The viewer's pose of every link = Pinocchio's at the recorded joint angles.
        position = joints.position[rows[stamp_ns // 1_000_000]]
        q = pin.neutral(model)
        for name, angle in zip(joints.names, position):
            q[model.joints[model.getJointId(name)].idx_q] = angle
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        poses = world_poses(list(fixed) + list(moving))
        assert sorted(poses) == sorted(['pelvis'] + CHILD_LINKS)
        for link, (rotation, translation) in poses.items():
            expected = data.oMf[model.getFrameId(link, pin.FrameType.BODY)]
            np.testing.assert_allclose(rotation, expected.rotation, rtol=0, atol=1e-9)
            np.testing.assert_allclose(translation, expected.translation, rtol=0, atol=1e-9)
        moved = max(moved, abs(position[JOINT_NAMES.index('right_knee')]))
    assert moved > 1e-3      # the knee really moved: the test compares more than rest poses


@pytest.mark.parametrize('value', ['-1', 'fast'])
def test_bad_tf_rate_is_a_one_line_error_naming_the_parameter(tmp_path, capfd, value):
    code, err = in_process(capfd, 'run', SWING_UP, '--duration', '0.01', '--single-process',
                           '--output', tmp_path / 'run.mcap', '-q', '--set',
                           f'body.tf_rate={value}')
    assert code != 0
    # 'fast' is refused before start (the wrong type), -1 by the body node (its range).
    assert 'tf_rate' in err, err
    if value == 'fast':
        assert code == 2 and len(err.strip().splitlines()) == 1, err
