"""M-waves: one per pulse, biphasic after its latency, amplitude from recruitment and fatigue."""

import numpy as np
import pytest

from fes_sim.muscle.emg.mwave import m_wave, MWaveParams, synthesize
from fes_sim.scenario import from_mapping
from fes_sim.sim import engine
from fes_sim.sim.mwave import evoked_emg

P = MWaveParams()


def test_the_wave_is_biphasic_with_the_given_peak_to_peak_inside_its_duration():
    tau = np.arange(0.0, 0.05, 1e-6)
    wave = m_wave(tau, 4.0, P)
    assert wave.max() - wave.min() == pytest.approx(4.0, rel=1e-7)
    # First phase negative-going then positive (x exp(-x^2) rises through 0 at the centre).
    assert np.argmin(wave) < np.argmax(wave)
    centre = P.latency_s + 0.5 * P.duration_s
    assert abs(tau[np.argmin(wave)] - centre) < 0.5 * P.duration_s
    energy = np.sum(wave ** 2)
    inside = (tau >= P.latency_s) & (tau <= P.latency_s + P.duration_s)
    assert np.sum(wave[inside] ** 2) > 0.998 * energy
    assert np.all(np.abs(wave[tau < P.blank_s]) < 2e-3 * 4.0)    # blanked anyway


def test_blanking_zeroes_the_window_after_each_pulse():
    t, wave = synthesize([0.1, 0.2], [5.0, 5.0], 0.3, P)
    assert t[1] - t[0] == pytest.approx(1.0 / P.rate_hz)
    for t_p in (0.1, 0.2):
        window = (t >= t_p - 1e-12) & (t < t_p + P.blank_s - 1e-12)
        assert window.sum() == int(round(P.blank_s * P.rate_hz))
        assert np.all(wave[window] == 0.0)
        one = (t >= t_p) & (t < t_p + 0.05)
        assert np.ptp(wave[one]) == pytest.approx(5.0, rel=0.03)   # sampled at 2 kHz


@pytest.mark.parametrize('field, value', [('rate_hz', 500.0), ('latency_s', 0.001),
                                          ('m_max_mv', float('nan')), ('duration_s', 0.0)])
def test_bad_m_wave_parameters_are_refused(field, value):
    with pytest.raises(ValueError, match='m_wave'):
        MWaveParams(**{field: value}).validated()


def isometric(tmp_path, model, intensity, fatigue=False, duration=0.5):
    return engine.run(from_mapping({
        'name': 'm', 'duration': duration,
        'body': {'posture': 'standing', 'free_joints': []},
        'muscles': {'right_quadriceps': {'type': 'quadriceps', 'model': model,
                                         'fatigue': fatigue},
                    'right_hamstrings': {'type': 'hamstrings'}},
        'stimulation': [{'type': 'train', 'channels': ['right_quadriceps'], 'start': 0.1,
                         'duration': duration, 'pulse_width': 5e-4, 'intensity': intensity,
                         'frequency': 20.0}]}, tmp_path))


def test_every_pulse_evokes_a_wave_of_the_recruited_fraction(tmp_path):
    r = isometric(tmp_path, 'demar', 0.05)
    emg = evoked_emg(r)
    times = emg.pulse_times[0]
    np.testing.assert_allclose(times, 0.1 + 0.05 * np.arange(len(times)), atol=1e-9)
    assert len(times) == 9 and len(emg.pulse_times[1]) == 0     # 0.1 to 0.5 s, 20 Hz
    alpha = r.signal('right_quadriceps', 'alpha')[-1]
    assert 0.0 < alpha < 1.0
    np.testing.assert_allclose(emg.p2p[0], P.m_max_mv * alpha, rtol=1e-12)
    # The waveform carries each wave; the unstimulated muscle stays silent.
    for t_p in times:
        one = (emg.t >= t_p) & (emg.t < t_p + 0.04)
        if t_p + 0.04 <= emg.t[-1]:
            assert np.ptp(emg.waveform[one, 0]) == pytest.approx(P.m_max_mv * alpha, rel=0.03)
    assert np.all(emg.waveform[:, 1] == 0.0)
    assert emg.t[1] - emg.t[0] <= 1e-3
    # Held at the exchange steps from each pulse's step on, 0 before the first.
    held = emg.p2p_held[:, 0]
    assert np.all(held[:100] == 0.0) and held[-1] == pytest.approx(P.m_max_mv * alpha)


def test_a_stronger_pulse_recruits_more_and_evokes_more(tmp_path):
    weak = evoked_emg(isometric(tmp_path, 'hmed2018', 0.04)).p2p[0]
    strong = evoked_emg(isometric(tmp_path, 'hmed2018', 0.09)).p2p[0]
    assert 0.0 < weak[0] < strong[0] <= P.m_max_mv


def test_the_m_wave_follows_fatigue(tmp_path):
    r = isometric(tmp_path, 'ding2003', 0.1, fatigue=True, duration=20.0)
    emg = evoked_emg(r)
    p2p = emg.p2p[0]
    assert p2p[0] == pytest.approx(P.m_max_mv, rel=1e-3)     # Ding 2003: fully recruited
    assert p2p[-1] < 0.99 * p2p[0]
    # Each pulse's amplitude is m_max phi at the step the pulse fell in.
    phi = r.signal('right_quadriceps', 'fatigue')
    row = int(round(emg.pulse_times[0][-1] / r.scenario.step_s))
    assert p2p[-1] == pytest.approx(P.m_max_mv * phi[row], rel=1e-4)


@pytest.mark.parametrize('name', ['hybrid', 'isometric', 'fatigue'])
def test_the_m_wave_step_by_step_is_the_runs_bit_for_bit(name):
    """The stream on the engine's steps, in 20-step blocks, is evoked_emg of the run."""
    from fes_sim import scenario
    from fes_sim.files import config_dir
    from fes_sim.muscle import kernel
    from fes_sim.muscle.layout import Family
    from fes_sim.sim import engine
    from fes_sim.sim.mwave import MWaveStream
    sc = scenario.load(config_dir() / f'{name}.yaml')
    duration, params = 0.613, MWaveParams(m_max_mv=7.0, rate_hz=3000.0)
    reference = evoked_emg(engine.run(sc, duration_s=duration), params)
    assert reference.waveform.any()
    stepper = engine.Engine(sc)
    stream = MWaveStream(params, [int(f) == int(Family.DING2003)
                                  for f in stepper.muscles.table[:, kernel.P_FAMILY]])
    stream.observe(stepper.muscles.state, stepper.muscles.out)
    held, waves, done = [stream.held.copy()], [], 0
    n = int(round(duration / sc.step_s))
    for k in range(1, n + 1):
        stepper.step()
        stream.observe(stepper.muscles.state, stepper.muscles.out)
        held.append(stream.held.copy())
        if k % 20 == 0 or k == n:
            end = int(np.floor(k * sc.step_s * params.rate_hz + 1e-9)) + (k == n)
            waves.append(stream.samples(done, end))
            done = end
    assert np.array_equal(np.concatenate(waves), reference.waveform)
    assert np.array_equal(np.array(held), reference.p2p_held)


def test_a_scenarios_m_wave_block_is_checked_naming_the_key():
    from fes_sim import scenario
    from fes_sim.files import config_dir
    data = scenario.read_yaml(config_dir() / 'hybrid.yaml')
    assert scenario.from_mapping(data, config_dir()).m_wave is None
    data['m_wave'] = None
    assert scenario.from_mapping(data, config_dir()).m_wave == MWaveParams()
    for block, message in (({'latncy_s': 0.004}, r"m_wave: unknown key 'latncy_s' \(did you "
                                                 r"mean 'latency_s'\?\)"),
                           ({'rate_hz': 500.0}, r'scenario\.m_wave\.rate_hz: must be >= 1000'),
                           ([1, 2], r'scenario\.m_wave: must be a mapping')):
        data['m_wave'] = block
        with pytest.raises(ValueError, match=message):
            scenario.from_mapping(data, config_dir())
