"""Standing in a frame (config/standing.yaml): FES of the vasti holds it; without, it falls.

The pelvis slides vertically only, the legs' hip flexion, knee and ankle
dorsiflexion are free and the feet stand on the floor; the frame's stop
catches the pelvis 0.20 m below its upright height.
"""

from dataclasses import replace
import math

import numpy as np
import pinocchio as pin
import pytest

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.sim import engine

KNEES = ('right_knee', 'left_knee')


@pytest.fixture(scope='module')
def standing():
    sc = scenario.load(config_dir() / 'standing.yaml')
    return sc, engine.Engine(sc).body, engine.run(sc)


@pytest.fixture(scope='module')
def collapse():
    sc = replace(scenario.load(config_dir() / 'standing.yaml'), stimulation=())
    return sc, engine.Engine(sc).body, engine.run(sc)


def foot_positions_m(body, result, rows):
    """Return the world position (m) of each foot frame's origin (the ankle) at the rows."""
    model = body.model
    data = model.createData()
    out = np.empty((len(rows), 2, 3))
    for k, row in enumerate(rows):
        q = np.concatenate([result.base_position[row],
                            result.position[row, body.free_joint_index]])
        pin.framesForwardKinematics(model, data, q)
        for f, side in enumerate(('right', 'left')):
            out[k, f] = data.oMf[model.getFrameId(f'{side}_foot')].translation
    return out


def test_the_scenario_starts_with_flexed_knees_flat_feet_touching_the_floor(standing):
    sc, body, r = standing
    for knee in KNEES:
        assert math.degrees(r.joint(knee)[0]) == pytest.approx(20.0)
    assert r.contact['right'][0, 2] == 0.0 and r.contact['left'][0, 2] == 0.0
    # The pelvis starts 1.3 cm below its upright height; the stop lies 0.20 m below that.
    assert body.upright_height_m - r.base_position[0, 0] == pytest.approx(0.013, abs=1e-3)
    assert body.frame_stop_height_m == pytest.approx(body.upright_height_m - 0.20)


def test_with_the_vasti_stimulated_it_stands_on_locked_knees(standing):
    sc, body, r = standing
    after = r.t >= 1.5
    for knee in KNEES:
        assert np.all(np.degrees(r.joint(knee)[after]) < 5.0), knee
    pelvis = r.base_position[:, 0]
    assert np.all(np.abs(pelvis[after] - body.upright_height_m) < 0.02)
    # Over the whole run it sinks at most 7 cm (while the vasti build up force) and never
    # reaches the frame's stop.
    assert pelvis.min() > body.upright_height_m - 0.07 > body.frame_stop_height_m


def test_standing_the_feet_carry_the_whole_weight(standing):
    sc, body, r = standing
    weight = body.anthropometry.mass_kg * body.config.gravity_m_s2
    last = r.t > r.t[-1] - 1.0
    vertical = r.contact['right'][last, 2] + r.contact['left'][last, 2]
    assert np.all(np.abs(vertical / weight - 1.0) < 0.02)
    # Each foot about half.
    assert r.contact['right'][-1, 2] == pytest.approx(0.5 * weight, rel=0.02)


def test_standing_friction_holds_the_feet_in_place(standing):
    sc, body, r = standing
    rows = [int(round(t / sc.step_s)) for t in (2.0, 10.0)]
    feet = foot_positions_m(body, r, rows)
    # The ankles creep less than 2 mm horizontally over the last 8 s.
    assert np.all(np.abs(feet[1, :, :2] - feet[0, :, :2]) < 2e-3)


def test_without_stimulation_the_knees_fold_onto_the_frame_stop(collapse):
    sc, body, r = collapse
    for knee in KNEES:
        assert np.degrees(r.joint(knee)).max() > 45.0, knee
    pelvis = r.base_position[:, 0]
    assert pelvis[0] - pelvis[-1] > 0.10
    # The frame's stop catches it: the pelvis rests within 2 cm below the stop, which
    # carries most of the weight.
    assert body.frame_stop_height_m - 0.02 < pelvis[-1] < body.frame_stop_height_m
    weight = body.anthropometry.mass_kg * body.config.gravity_m_s2
    assert r.contact['right'][-1, 2] + r.contact['left'][-1, 2] < 0.5 * weight


def test_the_sub_step_rule_resolves_the_standing_run():
    sc = scenario.load(config_dir() / 'standing.yaml')
    n = engine.Engine(sc).body.substeps
    base = engine.run(sc, duration_s=1.5)
    fine = engine.run(replace(sc, body=replace(sc.body, substeps=2 * n)), duration_s=1.5)
    assert np.max(np.abs(base.position - fine.position)) < math.radians(0.01)
    assert np.max(np.abs(base.base_position - fine.base_position)) < 1e-5
