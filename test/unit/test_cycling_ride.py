"""A ride in the engine: energy balance, pedals on the circle, stimulation by crank angle, keys."""

import copy
import math

import numpy as np
import pytest

from fes_sim import scenario as scenarios
from fes_sim.body.cycling.legs import leg_pedal_point
from fes_sim.files import config_dir
from fes_sim.sim import engine
from fes_sim.sim.coupling import couple
from fes_sim.sim.cycling import Ride, RideResult
from fes_sim.stimulation.crank_angle import EMA_PATTERN, window_factor

RIDE = config_dir() / 'cycling.yaml'
ISOKINETIC = config_dir() / 'cycling_isokinetic.yaml'


def ride_data(**changes):
    data = copy.deepcopy(scenarios.read_yaml(RIDE))
    data.update(changes)
    return data


@pytest.fixture(scope='module')
def ride():
    sc = scenarios.load(RIDE)
    return Ride(sc), engine.run(sc, duration_s=3.0)


def test_a_ride_runs_in_the_engine_and_not_step_by_step(ride):
    _, result = ride
    assert isinstance(result, RideResult)
    with pytest.raises(ValueError, match='runs in the engine'):
        couple(scenarios.load(RIDE))
    with pytest.raises(ValueError, match='compiled loop only'):
        engine.run(scenarios.load(RIDE), duration_s=0.01, fused=False)


def test_muscle_and_load_work_equal_the_change_of_energy(ride):
    _, result = ride
    works = result.works
    energy = works['kinetic'] + works['potential']
    done = works['muscles'] + works['load'] + works['passive']
    scale = abs(works['muscles'][-1]) + abs(works['load'][-1]) + abs(works['passive'][-1])
    assert works['muscles'][-1] > 10.0 and works['load'][-1] < 0.0
    assert np.abs((energy - energy[0]) - done).max() <= 1e-6 * scale
    # Each muscle's work sums to the muscles' work; the step powers integrate to it.
    per_muscle = result.muscle_positive_work_j.sum() + result.muscle_negative_work_j.sum()
    assert per_muscle == pytest.approx(works['muscles'][-1], rel=1e-12)
    dt = result.scenario.step_s
    assert np.sum(result.power_w[1:]) * dt == pytest.approx(works['muscles'][-1], rel=1e-12)


def test_the_logged_joints_keep_both_pedals_on_the_crank_circle(ride):
    setup, result = ride
    rider = setup.rider
    cx, cz, radius = rider.crank[0], rider.crank[1], rider.crank[2]
    names = result.joint_names
    for side, leg in zip(('right', 'left'), rider.legs):
        hip = result.position[:, names.index(f'{side}_hip_flexion')]
        knee = result.position[:, names.index(f'{side}_knee')]
        for qh, qk in zip(hip[::7], knee[::7]):
            x, z = leg_pedal_point(qh, qk, leg)
            assert abs(math.hypot(x - cx, z - cz) - radius) < 1e-9


def test_each_muscle_is_stimulated_inside_its_crank_window(ride):
    _, result = ride
    pattern = result.scenario.crank_pattern
    theta, omega = result.crank_angle, result.cadence_rpm * 2.0 * math.pi / 60.0
    for window in pattern.windows:
        column = result.muscle_names.index(window.channel)
        # The setting held over step k is logged at row k + 1, from the crank at row k.
        factor = np.array([window_factor(th + pattern.lead_s * om, window.start_rad,
                                         window.width_rad, window.ramp_rad)
                           for th, om in zip(theta[:-1], omega[:-1])])
        intensity = result.stimulation['intensity'][1:, column]
        assert np.allclose(intensity, window.intensity * factor, rtol=0.0, atol=1e-15)
        assert np.any(factor == 1.0) and np.any(factor == 0.0)


def test_the_muscles_crank_torque_is_the_sum_of_each_muscles(ride):
    _, result = ride
    assert np.allclose(result.muscle_crank_torque.sum(axis=1), result.crank_torque_muscles,
                       rtol=1e-12, atol=1e-9)


def test_the_ema_pattern_is_converted_by_the_stated_offset():
    # Their right quadriceps 100-200 deg, ours 60 deg earlier: the right push (0-180) centred.
    assert EMA_PATTERN['right_vasti'] == (40.0, 140.0)
    assert EMA_PATTERN['left_vasti'] == (220.0, 320.0)
    assert EMA_PATTERN['left_hamstrings'] == (330.0, 45.0)
    assert EMA_PATTERN['right_gluteus_maximus'] == (190.0, 290.0)
    assert window_factor(math.radians(90.0), math.radians(40.0), math.radians(100.0),
                         math.radians(10.0)) == 1.0
    assert window_factor(math.radians(45.0), math.radians(40.0), math.radians(100.0),
                         math.radians(10.0)) == pytest.approx(0.5)
    # A window through 0 deg.
    assert window_factor(math.radians(10.0), math.radians(330.0), math.radians(75.0),
                         math.radians(10.0)) == 1.0
    assert window_factor(math.radians(50.0), math.radians(330.0), math.radians(75.0),
                         math.radians(10.0)) == 0.0


def test_an_isokinetic_ride_holds_its_cadence_and_balances_the_motors_work():
    result = engine.run(scenarios.load(ISOKINETIC), duration_s=2.0)
    assert result.isokinetic
    assert np.allclose(result.cadence_rpm, 60.0, rtol=0.0, atol=1e-12)
    step = result.scenario.step_s
    assert np.allclose(np.diff(result.crank_angle), 2.0 * math.pi * step, rtol=1e-9)
    works = result.works
    energy = works['kinetic'] + works['potential']
    done = works['muscles'] + works['motor'] + works['passive']
    scale = abs(works['muscles'][-1]) + abs(works['motor'][-1])
    assert np.abs((energy - energy[0]) - done).max() <= 1e-6 * scale


@pytest.mark.parametrize('change, message', [
    ({'cycling': {'crank_centre_m': [0.9, 0.0]}},
     'scenario.cycling.crank_centre_m: the right leg cannot reach the far pedal'),
    ({'cycling': {'crank_length_m': 0.25}}, 'scenario.cycling.crank_length_m'),
    ({'cycling': {'load': {'type': 'trike', 'mass_kilos': 80}}},
     "scenario.cycling.load: unknown key 'mass_kilos'"),
    ({'cycling': {'setup': 'tandem'}}, 'scenario.cycling.setup'),
    ({'body': {'free_joints': ['right_knee']}}, 'scenario.body.free_joints: a ride decides'),
    ({'geometry': 'muscles.yaml', 'muscles': {'right_quadriceps': {'type': 'quadriceps'}},
      'stimulation': []}, 'scenario.geometry: a ride needs muscle paths'),
    ({'stimulation': [{'type': 'crank_angle', 'intensity': 0.05, 'frequency': 30.0},
                      {'type': 'train', 'channels': ['right_vasti'], 'duration': 1.0,
                       'pulse_width': 3e-4, 'intensity': 0.05, 'frequency': 30.0}]},
     "channel 'right_vasti' has a crank_angle window and a timed block"),
    ({'stimulation': [{'type': 'crank_angle', 'intensity': 0.05, 'frequency': 30.0,
                       'windows': {'right_soleus': [0, 90]}}]},
     'scenario.stimulation[0].windows.right_soleus: not a scenario muscle'),
    ({'stimulation': [{'type': 'crank_angle', 'intensity': 0.5, 'frequency': 30.0}]},
     'intensity 0.5 A for'),
])
def test_a_bad_ride_is_refused_before_it_runs_naming_the_key(change, message):
    with pytest.raises(ValueError, match=message.replace('[', r'\[').replace('(', r'\(')):
        scenarios.from_mapping(ride_data(**change), config_dir())


def test_a_crank_angle_block_needs_a_ride():
    data = scenarios.read_yaml(config_dir() / 'kick.yaml')
    data['stimulation'] = [{'type': 'crank_angle', 'intensity': 0.05, 'frequency': 30.0}]
    with pytest.raises(ValueError, match=r'scenario.stimulation\[0\]: a crank_angle block '
                                         r'needs a ride'):
        scenarios.from_mapping(data, config_dir())


def test_the_cycling_sweep_reduces_a_rides_signals(ride):
    from fes_sim.sweep import metrics, spec
    sweep = spec.load(config_dir() / 'sweep_cycling.yaml')
    assert len(sweep.cases) == 5 and 'mean_power' in sweep.columns
    _, result = ride
    power = next(m for m in sweep.metrics if m.name == 'mean_power')
    assert power.of(result) == pytest.approx(float(np.mean(result.power_w)))
    knee = engine.run(scenarios.load(config_dir() / 'kick.yaml'), duration_s=0.01)
    with pytest.raises(ValueError, match="'power' is a signal of a ride"):
        power.of(knee)
    with pytest.raises(ValueError, match='give neither joint nor muscle'):
        metrics.from_mapping('p', {'signal': 'power', 'reduce': 'mean', 'joint': 'right_knee'},
                             {})


def test_an_upright_ergometer_ride_balances_its_energy():
    data = ride_data(cycling={'setup': 'upright_ergometer', 'start_cadence_rpm': 40.0,
                              'load': {'type': 'ergometer'}})
    data['body'] = {'passive': {'damping_n_m_s_per_rad': 0.27, 'knee_ligament': True},
                    'substeps': 2}
    result = engine.run(scenarios.from_mapping(data, config_dir()), duration_s=2.0)
    works = result.works
    energy = works['kinetic'] + works['potential']
    done = works['muscles'] + works['load'] + works['passive']
    assert np.abs((energy - energy[0]) - done).max() <= 1e-6 * (abs(works['muscles'][-1])
                                                                + abs(works['load'][-1]))
    assert result.crank_angle[-1] > result.crank_angle[0]
    with pytest.raises(ValueError, match='scenario.body.integrator: a ride integrates'):
        data['body']['integrator'] = 'semi_implicit_euler'
        scenarios.from_mapping(data, config_dir())


def test_the_ride_figure_is_drawn(ride, tmp_path):
    from fes_sim.cli.figures import ride_figure
    out = ride_figure(ride[1], tmp_path / 'ride.png', last_s=1.0)
    assert out.stat().st_size > 10_000
