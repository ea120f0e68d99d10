"""Raw EMG to its normalised envelope: the known envelope of a synthetic EMG, blocks, bad input."""

import numpy as np
import pytest
from scipy import signal

from fes_sim.muscle.emg.envelope import design, envelope, EnvelopeFilter

RATE_HZ = 2000.0


def synthetic(seconds=20.0, seed=0):
    """Return unit white noise modulated by a known profile p (slow raised-cosine bursts)."""
    t = np.arange(int(seconds * RATE_HZ)) / RATE_HZ
    profile = 0.5 - 0.5 * np.cos(2.0 * np.pi * 0.25 * t)
    return t, profile, profile * np.random.default_rng(seed).standard_normal(t.size)


def rectified_noise_level():
    """E|n_bp| of band-passed unit white noise: sqrt(2/pi) sigma, sigma^2 = sum of h^2."""
    band, _ = design(RATE_HZ)
    impulse = np.zeros(20000)
    impulse[0] = 1.0
    h = signal.sosfilt(band, impulse)
    return np.sqrt(2.0 / np.pi) * np.sqrt(np.sum(h ** 2))


@pytest.mark.parametrize('seed', [0, 1])
def test_envelope_of_modulated_noise_is_the_low_passed_profile(seed):
    t, profile, raw = synthetic(seed=seed)
    level = rectified_noise_level()
    got, mvc = envelope(raw, RATE_HZ, mvc=level)
    assert mvc == level
    _, low = design(RATE_HZ)
    known = signal.sosfilt(low, profile)     # the profile through the same 6 Hz low-pass
    settled = t > 0.5
    error = got[settled] - known[settled]
    assert abs(error.mean()) < 0.01           # the level: rectification and scaling right
    assert np.sqrt(np.mean(error ** 2)) < 0.07    # ripple of a 6 Hz envelope of noise
    assert np.corrcoef(got[settled], known[settled])[0, 1] > 0.98


def test_block_wise_filtering_equals_the_whole_signal_exactly():
    _, _, raw = synthetic(seconds=3.0, seed=4)
    whole, _ = envelope(raw, RATE_HZ, mvc=0.3)
    live = EnvelopeFilter(RATE_HZ, mvc=0.3)
    rng = np.random.default_rng(1)
    edges = np.sort(rng.choice(np.arange(1, raw.size), 60, replace=False))
    blocks = [live.process(b) for b in np.split(raw, edges)]
    np.testing.assert_array_equal(np.concatenate(blocks), whole)


def test_without_mvc_the_signal_own_maximum_normalises():
    _, _, raw = synthetic(seconds=6.0)
    got, mvc = envelope(raw, RATE_HZ)
    assert got.max() == 1.0
    np.testing.assert_array_equal(got, envelope(raw, RATE_HZ, mvc=mvc)[0])


@pytest.mark.parametrize('samples, rate, match', [
    ([0.0, np.nan, 0.1], RATE_HZ, 'sample 1 is nan'),
    ([0.0, np.inf], RATE_HZ, 'finite'),
    (np.zeros(10), 500.0, 'below 1000 Hz'),
    (np.zeros(10), float('nan'), 'finite number'),
    (np.zeros((2, 5)), RATE_HZ, 'one-dimensional'),
])
def test_bad_raw_emg_is_refused(samples, rate, match):
    with pytest.raises(ValueError, match=match):
        envelope(samples, rate, mvc=1.0)


def test_a_bad_block_leaves_the_filter_state_unchanged():
    live = EnvelopeFilter(RATE_HZ, mvc=1.0)
    reference = EnvelopeFilter(RATE_HZ, mvc=1.0)
    block = np.random.default_rng(2).standard_normal(100)
    live.process(block)
    reference.process(block)
    with pytest.raises(ValueError, match='finite'):
        live.process([1.0, np.nan])
    np.testing.assert_array_equal(live.process(block), reference.process(block))


@pytest.mark.parametrize('mvc', [0.0, -1.0, float('inf'), True])
def test_bad_mvc_is_refused_by_name(mvc):
    with pytest.raises(ValueError, match='mvc'):
        EnvelopeFilter(RATE_HZ, mvc=mvc)


def test_flat_emg_without_mvc_is_refused():
    with pytest.raises(ValueError, match='flat'):
        envelope(np.zeros(100), RATE_HZ)
