"""The lower limb (path geometry, config/lower_limb.yaml) in the scenarios and the engine."""

import copy
from functools import lru_cache
import math

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.paths.binding import MusclePaths
from fes_sim.body.paths.geometry import PathGeometry
from fes_sim.body.paths.kernels import moving_parts, path_kinematics
from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.files import config_dir
from fes_sim.scenario import read_yaml
from fes_sim.scenario.path_muscles import default_parameters, PATH_MUSCLE_H_MAX_S
from fes_sim.sim import engine
from fes_sim.wire.fields import MUSCLE_SIGNALS


def mapping(name: str) -> dict:
    return read_yaml(config_dir() / f'{name}.yaml')


def load(data: dict) -> scenario.Scenario:
    return scenario.from_mapping(data, config_dir())


def with_angles(data: dict, **angles_deg: float) -> dict:
    data = copy.deepcopy(data)
    held = data['body'].setdefault('joint_angles_rad', {})
    held.update({k: math.radians(v) for k, v in angles_deg.items()})
    return data


def only(data: dict, channel: str) -> dict:
    """Return ``data`` with only the stimulation blocks of ``channel``."""
    data = copy.deepcopy(data)
    data['stimulation'] = [b for b in data['stimulation'] if b['channels'] == [channel]]
    return data


@lru_cache(maxsize=None)
def knee_curve() -> tuple[tuple[float, float], ...]:
    from fes_sim.cli import scan
    data = mapping('knee_extension')
    return tuple((p.angle_deg, p.peak_torque_n_m) for p in scan.scan(
        data, 'right_knee', scan.angles(0.0, 90.0, 10.0), config_dir(), duration_s=0.7))


# ---- loading ----

def test_a_lower_limb_muscle_takes_the_per_muscle_values_of_the_path_file():
    sc = scenario.load(config_dir() / 'knee_extension.yaml')
    assert isinstance(sc.geometry, MusclePaths)
    geometry = PathGeometry.from_yaml(anthropometry=Anthropometry.from_subject(
        sc.body.height_m, sc.body.mass_kg))
    expected = dict(zip(geometry.muscle_names, default_parameters(geometry)))
    for name, p in zip(sc.muscle_names, sc.muscle_params):
        for key, value in expected[name].overrides().items():
            assert getattr(p, key) == pytest.approx(value, rel=1e-12), (name, key)
    assert list(sc.geometry.rest_length_m) == [p.l0 for p in sc.muscle_params]


@pytest.mark.parametrize('name', ['knee_extension', 'kick'])
def test_the_lower_limb_sub_step_keeps_force_and_angles_close_to_a_fine_integration(name):
    """PATH_MUSCLE_H_MAX_S (1 ms) against RK4 sub-steps of 10 us: the bound its comment states."""
    def run(h_max_s):
        data = mapping(name)
        for spec in data['muscles'].values():
            spec.setdefault('params', {})['h_max_s'] = h_max_s
        return engine.run(load(data), duration_s=0.6)

    default = engine.run(load(mapping(name)), duration_s=0.6)
    assert run(PATH_MUSCLE_H_MAX_S).muscle['force'].tobytes() == \
        default.muscle['force'].tobytes()
    fine = run(1e-5)
    peak = np.abs(fine.muscle['force']).max(axis=0)
    active = peak > 1.0                 # N: the muscles stimulated in the first 0.6 s
    assert active.sum() >= 2
    error = np.abs(default.muscle['force'] - fine.muscle['force']).max(axis=0)
    assert (error[active] / peak[active]).max() < 3e-6
    assert np.abs(default.position - fine.position).max() < 3e-6


def test_params_override_the_path_defaults_and_l0_is_the_strain_reference():
    data = mapping('knee_extension')
    data['muscles']['right_vasti']['params'] = {'f_m': 1000.0, 'l0': 0.3}
    sc = load(data)
    vasti = sc.muscle_params[0]
    assert vasti.f_m == 1000.0 and vasti.l0 == 0.3
    r = engine.run(sc, duration_s=0.01)
    lengths = PathGeometry.from_yaml().lengths(r.position[0])
    assert r.signal('right_vasti', 'eps')[0] == pytest.approx(lengths[0] / 0.3 - 1.0)


def test_the_subject_scales_the_paths():
    data = mapping('knee_extension')
    data['body']['height_m'] = 1.9
    tall = load(data)
    assert tall.geometry.geometry.anthropometry.height_m == 1.9
    assert tall.muscle_params[0].l0 > load(mapping('knee_extension')).muscle_params[0].l0


@pytest.mark.parametrize('spec, message', [
    ({'type': 'quadriceps'}, 'scenario.muscles.right_vasti.type: .quadriceps. is not this '
                             'muscle'),
    ({'params': {'f_m': -1.0}}, 'f_m'),
    ({'params': [1]}, 'scenario.muscles.right_vasti.params: must be a mapping'),
])
def test_bad_lower_limb_muscle_entries_are_refused_naming_the_field(spec, message):
    data = mapping('knee_extension')
    data['muscles']['right_vasti'] = spec
    with pytest.raises(ValueError, match=message.replace('(', r'\(')):
        load(data)


def test_type_may_name_the_muscle_itself():
    data = mapping('knee_extension')
    data['muscles']['right_vasti']['type'] = 'vasti'
    assert load(data).muscle_params[0] == load(mapping('knee_extension')).muscle_params[0]


def test_a_muscle_not_in_the_path_file_is_refused_with_a_suggestion():
    data = mapping('knee_extension')
    data['muscles']['right_vastus'] = data['muscles'].pop('right_vasti')
    with pytest.raises(ValueError, match=r'right_vastus: no muscle path .*right_vasti'):
        load(data)


def test_every_lower_limb_muscle_runs_in_one_scenario():
    data = mapping('knee_extension')
    data['muscles'] = {n: {} for n in PathGeometry.from_yaml().muscle_names}
    data['stimulation'] = [{'type': 'train', 'channels': list(data['muscles']), 'start': 0.0,
                            'duration': 0.2, 'pulse_width': 5e-4, 'intensity': 0.1,
                            'frequency': 50.0}]
    r = engine.run(load(data), duration_s=0.2)
    assert len(r.muscle_names) == 18
    assert np.all(np.isfinite(r.effort)) and np.all(r.muscle['force'][-1] > 0.0)


# ---- the engine: fused, step by step, the nodes' step functions ----

def test_the_moving_parts_are_those_a_free_joint_moves():
    geometry = PathGeometry.from_yaml()
    arrays = geometry.arrays
    names = geometry.muscle_names
    column = {n: i for i, n in enumerate(JOINT_NAMES)}
    joints, muscles = moving_parts(arrays, [column['left_ankle_dorsiflexion']])
    assert sorted(names[m] for m in muscles) == ['left_gastrocnemius', 'left_soleus',
                                                 'left_tibialis_anterior']
    assert [JOINT_NAMES[arrays.j_q[j]] for j in joints][0] == 'left_ankle_dorsiflexion'
    # A muscle's numbers do not depend on a joint it does not cross.
    q = np.zeros(len(JOINT_NAMES))
    out = [np.empty(len(names)), np.empty(len(names)), np.zeros((len(names), len(JOINT_NAMES)))]
    path_kinematics(q, q, arrays, *out)
    q2 = q.copy()
    q2[column['left_ankle_dorsiflexion']] = 0.4
    out2 = [np.empty(len(names)), np.empty(len(names)), np.zeros((len(names), len(JOINT_NAMES)))]
    path_kinematics(q2, q, arrays, *out2)
    fixed = [m for m in range(len(names)) if m not in muscles]
    for a, b in zip(out, out2):
        assert np.array_equal(a[fixed], b[fixed])
        assert not np.array_equal(a[muscles], b[muscles]) or a is out[1]
    assert moving_parts(arrays, [])[1].size == 0


def test_the_fused_path_loop_equals_the_step_by_step_engine():
    """Also with muscles that no free joint moves (computed once per chunk)."""
    data = mapping('knee_extension')
    data['body']['free_joints'] = ['right_knee']
    data['muscles'] = {n: {} for n in PathGeometry.from_yaml().muscle_names}
    data['stimulation'] = [{'type': 'train', 'channels': list(data['muscles']), 'start': 0.0,
                            'duration': 0.3, 'pulse_width': 3e-4, 'intensity': 0.05,
                            'frequency': 50.0}]
    sc = load(data)
    coupling = engine.Engine(sc).coupling
    assert engine.can_fuse(engine.Engine(sc))
    _, moving, fixed = coupling.moving_parts()
    # The shank's muscles too: their points ride on frames the knee moves.
    assert sorted(sc.muscle_names[i] for i in moving) == [
        'right_biceps_femoris_short', 'right_gastrocnemius', 'right_hamstrings',
        'right_rectus_femoris', 'right_soleus', 'right_tibialis_anterior', 'right_vasti']
    assert len(fixed) == 11
    fused = engine.run(sc, duration_s=0.3)
    stepped = engine.run(sc, duration_s=0.3, fused=False)
    assert np.array_equal(fused.position, stepped.position)
    assert np.array_equal(fused.effort, stepped.effort)
    for name in fused.muscle:
        assert np.array_equal(fused.muscle[name], stepped.muscle[name]), name


@pytest.mark.parametrize('name', ['kick', 'knee_extension'])
def test_the_nodes_step_functions_equal_the_engine(name):
    """The nodes' step functions give the engine's numbers bit for bit.

    muscle_exchange_joints / body_exchange_joints as the nodes call them (two
    muscle nodes, one body).
    """
    sc = scenario.load(config_dir() / f'{name}.yaml')
    n = 120
    reference = engine.run(sc, duration_s=n * sc.step_s)
    body_side = engine.couple(sc)
    groups = [np.arange(0, 2), np.arange(2, len(sc.muscle_names))]
    sides = [engine.couple(sc) for _ in groups]
    muscles = [c.new_muscles([sc.muscle_names[i] for i in rows])
               for c, rows in zip(sides, groups)]
    schedule = engine.Schedule(sc.stimulation)
    q, v = body_side.body.initial_state()
    tau_free, tau_held = body_side.geometry.torques(np.zeros(len(sc.muscle_names)))
    joints = np.zeros((3, 36))
    body_side.body.joint_state_into(q, v, tau_free, tau_held, joints)
    for k in range(n):
        t0 = k * sc.step_s
        due = schedule.due(t0)
        forces = np.concatenate([m.force for m in muscles])
        for m, c, rows in zip(muscles, sides, groups):
            names = set(m.names)
            engine.apply_settings(m, [s for s in due if s.channel in names])
            signals = np.zeros((len(MUSCLE_SIGNALS), len(rows)))
            engine.muscle_exchange_joints(m, c, rows, t0, sc.step_s, joints[:2].copy(),
                                          signals)
        engine.body_exchange_joints(body_side, q, v, forces, tau_free, tau_held, joints)
        assert np.array_equal(joints[0], reference.position[k + 1]), k
        assert np.array_equal(joints[2], reference.effort[k + 1]), k
    got = np.concatenate([m.force for m in muscles])
    assert np.array_equal(got, reference.muscle['force'][n])


def test_the_kick_runs_on_the_tree_step_and_moves_the_leg():
    sc = scenario.load(config_dir() / 'kick.yaml')
    e = engine.Engine(sc)
    assert e.body.compiled_dynamics.step.name == 'tree' and engine.can_fuse(e)
    r = engine.run(sc)
    knee = np.degrees(r.joint('right_knee'))
    t = r.t
    assert knee[(t > 0.2) & (t < 0.7)].min() < 20.0     # the quadriceps extend the knee
    assert knee[(t > 0.7) & (t < 1.1)].max() > 80.0     # then the hamstrings flex it
    hip = np.degrees(r.joint('right_hip_flexion'))
    assert hip.min() > 87.0             # the seat holds the thigh (it sinks about 1 deg)
    assert hip.max() > 95.0             # the hip flexors lift it off
    assert np.ptp(r.joint('right_ankle_dorsiflexion')) > 0.1
    assert np.all(np.isfinite(r.position))


# ---- the experiments ----

def test_knee_extension_torque_angle_curve_peaks_between_30_and_75_deg():
    curve = knee_curve()
    angle, peak = min(curve, key=lambda p: p[1])     # extension: negative torque
    assert 30.0 <= angle <= 75.0, curve
    assert all(tau < 0.0 for _, tau in curve)
    # Target band (docs/lower_limb.md, "Experiments"): 40 to 200 N m.
    assert 40.0 <= -peak <= 200.0, curve


def ankle_torque(knee_deg: float, muscle: str) -> float:
    data = only(with_angles(mapping('ankle'), right_knee=knee_deg), muscle)
    tau = engine.run(load(data)).torque('right_ankle_dorsiflexion')
    return float(tau[np.argmax(np.abs(tau))])


def test_gastrocnemius_plantar_flexion_falls_as_the_knee_flexes():
    straight = ankle_torque(0.0, 'right_gastrocnemius')
    bent = ankle_torque(90.0, 'right_gastrocnemius')
    assert straight < 0.0 and bent < 0.0                  # plantar flexion
    assert abs(bent) < 0.5 * abs(straight)


def test_soleus_plantar_flexion_does_not_depend_on_the_knee():
    straight = ankle_torque(0.0, 'right_soleus')
    assert straight < -20.0
    for knee in (45.0, 90.0):
        assert ankle_torque(knee, 'right_soleus') == pytest.approx(straight, rel=1e-9)


def test_tibialis_anterior_dorsiflexes():
    assert ankle_torque(0.0, 'right_tibialis_anterior') > 5.0
