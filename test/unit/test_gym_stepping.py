"""The environment's control-period stepping gives the engine's numbers exactly."""

import numpy as np
import pytest

from fes_sim.gym.stepping import ControlStepper
from fes_sim.scenario import load
from fes_sim.sim.coupling.paths import PathCoupling
from fes_sim.sim.engine import Engine
from fes_sim.stimulation.protocols import Schedule

# (pulse width s, intensity A, frequency Hz) per muscle, one setting per 20 ms period.
SETTINGS = [(4e-4, 0.08, 40.0), (0.0, 0.0, 0.0), (2e-4, 0.1, 50.0), (4.5e-4, 0.05, 30.0)]


def engine_and_stepper(name: str) -> tuple[Engine, ControlStepper]:
    scenario = load(f'config/{name}')
    engine = Engine(scenario)
    engine.schedule = Schedule([])       # the stimulation comes from outside, as in the env
    return engine, ControlStepper(scenario)


@pytest.mark.parametrize('name, paths', [('gym_knee_tracking.yaml', True),
                                         ('swing_up.yaml', False)])
def test_a_period_at_a_time_equals_the_engine_step_by_step(name, paths):
    engine, stepper = engine_and_stepper(name)
    assert stepper.fused and isinstance(stepper.coupling, PathCoupling) == paths
    n = len(stepper.muscles)
    for period in range(12):
        setting = [SETTINGS[(period + i) % len(SETTINGS)] for i in range(n)]
        for muscles in (engine.muscles, stepper.muscles):
            muscles.pulse_width[:] = [s[0] for s in setting]
            muscles.intensity[:] = [s[1] for s in setting]
            muscles.frequency[:] = [s[2] for s in setting]
        for _ in range(20):
            engine.step()
        stepper.advance(20)
        assert stepper.k == engine.k
        np.testing.assert_array_equal(stepper.q, engine.q)
        np.testing.assert_array_equal(stepper.v, engine.v)
        np.testing.assert_array_equal(stepper.muscles.state, engine.muscles.state)
        np.testing.assert_array_equal(stepper.muscles.out, engine.muscles.out)
    assert abs(engine.q[-1] - stepper.body.initial_state()[0][-1]) > 0.01   # it moved


def test_the_python_steps_of_other_scenarios_equal_the_compiled_ones():
    _, compiled = engine_and_stepper('gym_knee_tracking.yaml')
    _, stepped = engine_and_stepper('gym_knee_tracking.yaml')
    stepped.fused = False
    for stepper in (compiled, stepped):
        stepper.muscles.pulse_width[:] = 4e-4
        stepper.muscles.intensity[:] = [0.08, 0.0, 0.0]
        stepper.muscles.frequency[:] = 40.0
        stepper.advance(100)
    np.testing.assert_array_equal(compiled.q, stepped.q)
    np.testing.assert_array_equal(compiled.muscles.state, stepped.muscles.state)


def test_reset_starts_over_at_rest():
    _, stepper = engine_and_stepper('gym_knee_tracking.yaml')
    q0, v0 = stepper.q.copy(), stepper.v.copy()
    state0 = stepper.muscles.state.copy()
    stepper.muscles.pulse_width[:] = 4e-4
    stepper.muscles.intensity[:] = 0.08
    stepper.muscles.frequency[:] = 40.0
    stepper.advance(50)
    stepper.reset()
    assert stepper.k == 0 and stepper.time_s == 0.0
    np.testing.assert_array_equal(stepper.q, q0)
    np.testing.assert_array_equal(stepper.v, v0)
    np.testing.assert_array_equal(stepper.muscles.state, state0)
    assert not stepper.muscles.pulse_width.any()


def test_a_failing_step_names_the_input():
    _, stepper = engine_and_stepper('gym_knee_tracking.yaml')
    stepper.v[:] = np.nan
    with pytest.raises(ValueError, match='deps|eps|not finite|non-finite'):
        stepper.advance(5)


def test_the_crank_stepper_with_the_pattern_set_each_step_equals_the_ride():
    # The ride sets its crank-angle pattern at (theta_k, omega_k) before step k; doing
    # that from outside, one step per call, gives the ride's numbers bit for bit.
    from fes_sim.gym.stepping import CrankStepper
    from fes_sim.muscle import kernel
    from fes_sim.sim.cycling import run_ride
    from fes_sim.stimulation.crank_angle import pattern_into

    scenario = load('config/cycling.yaml')
    ride = run_ride(scenario, duration_s=0.5)
    stepper = CrankStepper(scenario)
    pattern = scenario.crank_pattern
    arrays = pattern.arrays(scenario.muscle_names)
    muscles = stepper.muscles
    for k in range(500):
        pattern_into(stepper.theta, stepper.omega, pattern.lead_s, *arrays,
                     muscles.pulse_width, muscles.intensity, muscles.frequency)
        stepper.advance(1)
        assert stepper.theta == ride.crank_angle[k + 1]
    assert stepper.omega * 60.0 / (2.0 * np.pi) == pytest.approx(ride.cadence_rpm[-1],
                                                                 rel=1e-15)
    np.testing.assert_array_equal(muscles.out[:, kernel.OUT_FORCE], ride.muscle['force'][-1])
    stepper.reset()
    assert (stepper.theta, stepper.k) == (ride.crank_angle[0], 0)
    assert stepper.omega == pytest.approx(ride.cadence_rpm[0] * 2 * np.pi / 60, rel=1e-15)
    np.testing.assert_array_equal(muscles.out[:, kernel.OUT_FORCE], ride.muscle['force'][0])
