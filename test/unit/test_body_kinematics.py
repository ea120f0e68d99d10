"""The /tf joint transforms (fes_sim.body.kinematics) against Pinocchio's forward kinematics."""

import math

import numpy as np
import pinocchio as pin
import pytest

from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.kinematics import JointTransforms, tf_period_steps
from fes_sim.body.urdf import human36_urdf, JOINT_NAMES


def rotation_matrix(quaternion: np.ndarray) -> np.ndarray:
    """3x3 rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = quaternion
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def compose_world_poses(frames: JointTransforms, quaternions: np.ndarray,
                        root: tuple) -> dict:
    """Link -> (R, p) in the world, composing the parent -> child transforms as tf does."""
    poses = {'pelvis': root}
    for parent, child, p, q in zip(frames.parent_links, frames.child_links,
                                   frames.translations_m, quaternions):
        rotation, position = poses[parent]     # parents come first (URDF order)
        poses[child] = (rotation @ rotation_matrix(q), position + rotation @ p)
    return poses


@pytest.mark.parametrize('subject', [(1.741, 73.0), (1.60, 52.0)])
@pytest.mark.parametrize('seed', [0, 1, 2])
def test_composed_transforms_equal_pinocchio_frames(subject, seed):
    """World pose of every link from the tf chain = Pinocchio's oMf, free-flyer pelvis."""
    anthro = Anthropometry.from_subject(*subject)
    frames = JointTransforms(anthro)
    assert frames.joint_names == JOINT_NAMES
    model = pin.buildModelFromXML(human36_urdf(anthro), pin.JointModelFreeFlyer())
    data = model.createData()
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-math.pi, math.pi, len(JOINT_NAMES))
    q = pin.neutral(model)
    q[:3] = rng.normal(size=3)
    base = rng.normal(size=4)
    q[3:7] = base / np.linalg.norm(base)       # x, y, z, w: the /tf world -> pelvis rotation
    for name, angle in zip(JOINT_NAMES, angles):
        q[model.joints[model.getJointId(name)].idx_q] = angle
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    poses = compose_world_poses(frames, frames.rotations(angles),
                                (rotation_matrix(q[3:7]), q[:3].copy()))
    assert len(poses) == 37
    for link, (rotation, position) in poses.items():
        expected = data.oMf[model.getFrameId(link, pin.FrameType.BODY)]
        np.testing.assert_allclose(rotation, expected.rotation, rtol=0, atol=1e-9, err_msg=link)
        np.testing.assert_allclose(position, expected.translation, rtol=0, atol=1e-9,
                                   err_msg=link)
    # Spot check with a hand-computable case: the right knee alone, flexed, fixed base.
    knee = JOINT_NAMES.index('right_knee')
    (x, y, z, w), = frames.rotations(np.array([0.8]), [knee])
    assert (x, y, z) == (0.0, math.sin(0.4), 0.0) and w == math.cos(0.4)   # axis +y


def test_rotations_of_a_subset_and_bad_angles():
    frames = JointTransforms(Anthropometry.from_subject())
    angles = np.linspace(-1.0, 1.0, len(JOINT_NAMES))
    index = [3, 10, 35]
    np.testing.assert_array_equal(frames.rotations(angles[index], index),
                                  frames.rotations(angles)[index])
    out = np.empty((3, 4))
    assert frames.rotations(angles[index], index, out=out) is out
    with pytest.raises(ValueError, match='3 joints'):
        frames.rotations(angles[:2], index)
    with pytest.raises(ValueError, match='not finite'):
        frames.rotations(np.array([0.0, math.nan, 0.0]), index)
    # The transforms of some joints alone: the same rotations, without an index, into
    # a strided view (how the body node writes its /tf poses).
    sub = frames.subset(index)
    assert sub.child_links == tuple(frames.child_links[i] for i in index)
    np.testing.assert_array_equal(sub.translations_m, frames.translations_m[index])
    poses = np.zeros((3, 7))
    sub.rotations(angles[index], out=poses[:, 3:])
    np.testing.assert_array_equal(poses[:, 3:], frames.rotations(angles)[index])
    assert not poses[:, :3].any()


@pytest.mark.parametrize('rate, step, period', [
    (50.0, 1e-3, 20), (50, 1e-3, 20), (0.0, 1e-3, 0), (300.0, 1e-3, 3), (1000.0, 1e-3, 1),
    (5000.0, 1e-3, 1), (30.0, 1e-2, 3), (1e-3, 1e-3, 1000000)])
def test_tf_period_is_a_whole_number_of_steps(rate, step, period):
    assert tf_period_steps(rate, step) == period


@pytest.mark.parametrize('rate', [-1.0, math.nan, math.inf, True, '50'])
def test_tf_period_rejects_bad_rates_naming_the_parameter(rate):
    with pytest.raises(ValueError, match='tf_rate'):
        tf_period_steps(rate, 1e-3)
