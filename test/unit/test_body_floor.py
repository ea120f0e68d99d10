"""The floor in the body step: a dropped body lands and stands; the contact signals."""

from dataclasses import replace
import math

import numpy as np
import pinocchio as pin
import pytest

from fes_sim import scenario
from fes_sim.body.contact import ContactConfig, foot_link, STANDING_PENETRATION_BAND_M
from fes_sim.body.dynamics import Body, BodyConfig
from fes_sim.files import config_dir
from fes_sim.sim import engine


def lowest_points_m(body, q):
    """Return the height (m) of the lowest contact point of each foot at q."""
    data = body.model.createData()
    pin.framesForwardKinematics(body.model, data, q)
    out = []
    for side in ('right', 'left'):
        placement = data.oMf[body.model.getFrameId(foot_link(side))]
        points = body.config.contact.foot_points_m(body.anthropometry, side)
        out.append(min(placement.act(p)[2] for p in points))
    return np.array(out)


def test_a_body_dropped_from_2_cm_comes_to_rest_with_its_weight_on_its_feet():
    sc = scenario.load(config_dir() / 'drop.yaml')
    r = engine.run(sc)
    body = engine.Engine(sc).body
    weight = body.anthropometry.mass_kg * body.config.gravity_m_s2
    assert lowest_points_m(body, body.initial_state()[0]) == pytest.approx([0.02, 0.02])
    vertical = r.contact['right'][:, 2] + r.contact['left'][:, 2]
    assert vertical[0] == 0.0 and vertical.max() > 2.0 * weight     # in the air, then lands
    last = r.t > r.t[-1] - 0.5
    assert np.all(np.abs(vertical[last] / weight - 1.0) < 0.01)
    # At rest: the pelvis height steady within 1 mm (it still rocks slowly on the soles).
    assert np.ptp(r.base_position[last, 2]) < 1e-3
    assert np.max(np.abs(r.velocity)) == 0.0            # every joint held
    # Both feet carry about half; the penetration is a few millimetres.
    assert r.contact['right'][-1, 2] == pytest.approx(0.5 * weight, rel=0.02)
    low, high = STANDING_PENETRATION_BAND_M
    depth = -lowest_points_m(body, r.base_position[-1])
    assert np.all((low < depth) & (depth < high)), depth
    # Upright: the pelvis pitched less than 3 deg from where it started.
    pitch = 2.0 * np.arcsin(r.base_position[:, 4])
    assert abs(pitch[-1] - pitch[0]) < math.radians(3.0)


def test_the_compiled_floor_contact_follows_the_python_reference():
    config = BodyConfig(free_flyer=True, free_joints=('right_knee', 'left_knee'),
                        contact=ContactConfig(), drop_height_m=0.005)
    compiled, reference = Body(config), Body(replace(config, compiled=False))
    q, v = compiled.initial_state()
    qr, vr = q.copy(), v.copy()
    for _ in range(150):                     # through the landing
        q, v = compiled.step(q, v, np.zeros(2))
        qr, vr = reference.step(qr, vr, np.zeros(2))
    assert compiled.contact_wrenches(q, v)[0, :, 2].min() > 100.0
    np.testing.assert_allclose(q, qr, atol=1e-10)
    np.testing.assert_allclose(v, vr, atol=1e-8)


def test_a_free_leg_on_the_floor_takes_the_substeps_of_the_contact_rule():
    held = Body(BodyConfig(free_flyer=True, free_joints=(), contact=ContactConfig()))
    legs = Body(BodyConfig(free_flyer=True, free_joints=('right_ankle_dorsiflexion',),
                           contact=ContactConfig()))
    assert held.substeps >= 1 and legs.substeps > held.substeps
    assert legs.compiled_dynamics.substeps == legs.substeps
    assert Body(BodyConfig(free_flyer=True)).substeps == 1


@pytest.mark.parametrize('body, message', [
    ({'contact': 5}, 'contact must be true, false or a mapping'),
    ({'contact': {'stiffnes': 1.0}}, "contact: unknown key 'stiffnes'"),
    ({'contact': True}, 'need a moving base'),
    ({'contact': True, 'free_flyer': True, 'drop_height_m': -0.01}, 'drop_height_m'),
    ({'free_flyer': True, 'pelvis_vertical': True}, 'choose one base'),
    ({'free_flyer': True, 'frame_stop_m': 0.2}, 'frame_stop_m: .* needs pelvis_vertical'),
    ({'pelvis_vertical': True, 'frame_stop_m': -0.2}, 'frame_stop_m must be > 0'),
    ({'pelvis_vertical': True, 'frame_stop_m': 'low'}, 'frame_stop_m must be a number'),
])
def test_bad_floor_keys_are_refused_naming_the_key(body, message):
    data = scenario.read_yaml(config_dir() / 'drop.yaml')
    data['body'] = {'free_joints': [], **body}
    with pytest.raises(ValueError, match=message):
        scenario.from_mapping(data, config_dir())


def test_without_a_floor_the_result_has_no_contact_signals():
    r = engine.run(scenario.load(config_dir() / 'swing_up.yaml'), duration_s=0.01)
    assert r.contact == {} and r.base_position.shape == (11, 0)


def test_friction_stops_a_sliding_body_and_holds_it_on_a_flat_floor():
    """A body standing on its held joints, pushed at 0.1 m/s, stops within millimetres.

    The friction's deceleration is about mu g (7.8 m/s^2: 0.6 mm to stop). The
    push leaves the rigid body rocking on its soles (pitch about +-0.8 deg, a
    period near 1 s, lightly damped), which moves the heel back and forth by
    about 0.5 mm; it does not slide away.
    """
    sc = scenario.load(config_dir() / 'drop.yaml')
    body = Body(replace(sc.body, drop_height_m=0.0))
    model = body.model
    data = model.createData()
    frame = model.getFrameId('right_foot')
    heel = body.config.contact.foot_points_m(body.anthropometry, 'right')[0]

    def heel_xy(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[frame].act(heel)[:2].copy()

    q, v = body.initial_state()
    tau = np.zeros(body.n_free)
    for _ in range(1000):                                 # settle on the floor
        q, v = body.step(q, v, tau)
    v = v.copy()
    v[0] += 0.1                                           # pelvis frame, about forward
    start = heel_xy(q)
    track = []
    for _ in range(2000):
        q, v = body.step(q, v, tau)
        track.append(heel_xy(q) - start)
    track = np.linalg.norm(np.array(track), axis=1)
    assert 1e-4 < track.max() < 3e-3
    # No progressive sliding: the mean place of the heel over the second second is that
    # of the half second before it within 0.5 mm.
    assert abs(track[1000:].mean() - track[500:1000].mean()) < 5e-4


STANDING_JOINTS = {f'{side}_{joint}': angle for side in ('right', 'left')
                   for joint, angle in (('hip_flexion', 0.177), ('knee', 0.349),
                                        ('ankle_dorsiflexion', 0.172))}


def test_the_frame_stop_catches_a_vertical_pelvis_as_the_python_reference_does():
    config = BodyConfig(pelvis_vertical=True, free_joints=tuple(STANDING_JOINTS),
                        contact=ContactConfig(transition_speed_m_s=0.02), frame_stop_m=0.05,
                        joint_angles_rad=STANDING_JOINTS)
    compiled, reference = Body(config), Body(replace(config, compiled=False))
    assert compiled.frame_stop_height_m == pytest.approx(compiled.upright_height_m - 0.05)
    q, v = compiled.initial_state()
    qr, vr = q.copy(), v.copy()
    tau = np.zeros(compiled.n_free)
    for _ in range(250):                     # the knees fold, the stop catches the pelvis
        q, v = compiled.step(q, v, tau)
        qr, vr = reference.step(qr, vr, tau)
    assert q[0] < compiled.frame_stop_height_m
    np.testing.assert_allclose(q, qr, atol=1e-9)
    np.testing.assert_allclose(v, vr, atol=1e-7)


def test_the_foot_wrench_in_the_foot_frame_is_the_world_one_rotated():
    config = BodyConfig(free_flyer=True, free_joints=('right_ankle_dorsiflexion',),
                        contact=ContactConfig(), drop_height_m=0.0)
    body = Body(config)
    q, v = body.initial_state()
    for _ in range(100):
        q, v = body.step(q, v, np.array([2.0]))
    world = body.contact_wrenches(q, v)[0]
    foot = body.contact_wrenches(q, v, axes='foot')[0]
    data = body.model.createData()
    pin.framesForwardKinematics(body.model, data, q)
    for f, side in enumerate(('right', 'left')):
        rotation = data.oMf[body.model.getFrameId(foot_link(side))].rotation
        np.testing.assert_allclose(foot[f, :3], rotation.T @ world[f, :3], atol=1e-9)
        np.testing.assert_allclose(foot[f, 3:], rotation.T @ world[f, 3:], atol=1e-9)
    assert world[0, 2] > 100.0 and abs(foot[0, 2] - world[0, 2]) > 1e-6    # the foot tilted
    with pytest.raises(ValueError, match="axes must be 'world' or 'foot'"):
        body.contact_wrenches(q, v, axes='pelvis')
