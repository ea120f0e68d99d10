"""The passive knee fitted to the published pendulum trace (fes_sim.identify.pendulum)."""

import copy

import numpy as np
import pytest

from fes_sim import scenario
from fes_sim.cli import validation
from fes_sim.files import config_dir
from fes_sim.identify import pendulum
from fes_sim.sim import engine


@pytest.fixture(scope='module')
def knee():
    return pendulum.Knee.of_scenario()


@pytest.mark.parametrize('damping, scale', [(0.3, 1.0), (0.24, 0.4)])
def test_the_knee_alone_swings_as_the_engine_does(knee, damping, scale):
    t, q, v = knee.swing(damping, scale)
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'pendulum.yaml'))
    data['body']['joint_angles_rad'] = {'right_knee': knee.rest_rad - 1.06}
    data['body']['passive'].update(damping_n_m_s_per_rad=damping, knee_ligament_scale=scale)
    result = engine.run(scenario.from_mapping(data, config_dir()))
    np.testing.assert_allclose(q, result.joint('right_knee'), rtol=0.0, atol=1e-12)


def test_the_figures_are_those_fes_sim_validate_prints(knee):
    t, q, v = knee.swing(0.3, 1.0)
    peaks, periods = pendulum.figures(t, q - knee.rest_rad, v)
    shown = validation.pendulum_figures()
    np.testing.assert_allclose(peaks, shown['peaks_rad'], atol=1e-12)
    np.testing.assert_allclose(periods, shown['periods_s'], atol=1e-12)


def test_the_fit_comes_closer_to_the_published_trace_than_the_shipped_damping(knee):
    shipped = pendulum.misfit(*pendulum.figures(*_from_rest(knee, 0.3, 1.0)))
    fit = pendulum.fit_damping_and_ligament(knee)
    assert fit.converged
    assert fit.rms_relative < 0.5 * np.sqrt(np.mean(shipped ** 2))
    # The first flexion peak, which the shipped damping misses by 22 %, within 10 %.
    assert abs(fit.peaks_rad[0] / pendulum.PEAKS_RAD[0] - 1.0) < 0.1
    assert pendulum.DAMPING_BOUNDS[0] < fit.values[0] < pendulum.DAMPING_BOUNDS[1]


def test_the_misfit_counts_a_missing_peak_as_a_full_miss():
    r = pendulum.misfit([0.94, 0.60], [1.10])
    assert list(r[:4]) == [0.0, 0.0, -1.0, -1.0]
    assert r[5] == -1.0


def _from_rest(knee, damping, scale):
    t, q, v = knee.swing(damping, scale)
    return t, q - knee.rest_rad, v
