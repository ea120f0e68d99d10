"""Raw EMG to a normalised envelope: band-pass, full-wave rectification, low-pass, / MVC.

The standard causal pipeline (SENIAM recommendations, Hermens et al. 2000;
Merletti & Parker 2004, "Electromyography", ch. 6-7), with scipy.signal
Butterworth filters in second-order sections:

1. band-pass 20-450 Hz (:data:`BAND_HZ`): removes movement artefact and
   baseline drift below, and noise above, the surface EMG band;
2. full-wave rectification, ``|x|``;
3. low-pass at 6 Hz (:data:`LOWPASS_HZ`, Lloyd & Besier 2003 and CEINMS use
   6 Hz): the linear envelope;
4. divided by the muscle's maximal voluntary contraction value ``mvc`` (the
   envelope of an MVC, in the raw signal's unit: V or mV alike).

Filters are causal (``sosfilt``) and start from rest (zero initial
conditions). :class:`EnvelopeFilter` keeps the filters' state between
blocks, so a signal fed block by block (an amplifier's topic) gives exactly
the numbers of the whole signal filtered at once (a file): the same
``sosfilt`` calls on the same samples, sample after sample.
"""

import math
from typing import Any

import numpy as np

# Surface EMG band (Hz) [SENIAM, Hermens et al. 2000: 20 Hz high-pass; Merletti & Parker
# 2004: content up to 400-500 Hz].
BAND_HZ = (20.0, 450.0)
# Linear-envelope cut-off (Hz) [Lloyd & Besier 2003; Buchanan et al. 2004; CEINMS].
LOWPASS_HZ = 6.0
# Butterworth orders as scipy.signal.butter's N [chosen: N = 2 gives a 4th-order band-pass
# and a 2nd-order low-pass, as common in EMG-driven modelling (CEINMS: 4th order)].
BAND_ORDER = 2
LOWPASS_ORDER = 2
# Lowest admissible sampling rate (Hz): the band's upper edge must sit below Nyquist
# [chosen: 1 kHz, the usual surface EMG amplifier rate, 450 Hz < 500 Hz].
MIN_RATE_HZ = 1000.0


def check_rate(rate_hz: float, where: str = 'emg') -> float:
    """Return ``rate_hz`` as a float, or raise ValueError naming ``where``."""
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or \
            not math.isfinite(rate_hz):
        raise ValueError(f'{where}: sampling rate must be a finite number (Hz), '
                         f'got {rate_hz!r}')
    if rate_hz < MIN_RATE_HZ:
        raise ValueError(f'{where}: sampling rate {rate_hz:g} Hz is below {MIN_RATE_HZ:g} Hz; '
                         f'raw EMG needs >= {MIN_RATE_HZ:g} Hz (the {BAND_HZ[1]:g} Hz band '
                         'edge below Nyquist)')
    return float(rate_hz)


def check_samples(samples: Any, where: str = 'emg') -> np.ndarray:
    """Return ``samples`` as a 1-D float array, or raise ValueError if any is not finite."""
    arr = np.asarray(samples, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f'{where}: samples must be one-dimensional, got shape {arr.shape}')
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f'{where}: sample {i} is {float(arr[i])!r}; EMG samples must be '
                         'finite')
    return arr


def design(rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the (band-pass, low-pass) second-order sections at ``rate_hz`` (Hz)."""
    from scipy import signal
    rate = check_rate(rate_hz)
    band = signal.butter(BAND_ORDER, BAND_HZ, btype='bandpass', fs=rate, output='sos')
    low = signal.butter(LOWPASS_ORDER, LOWPASS_HZ, btype='lowpass', fs=rate, output='sos')
    return band, low


class EnvelopeFilter:
    """The causal pipeline of one EMG channel, state kept between blocks.

    ``mvc``: the MVC envelope value (the raw signal's unit), > 0; the output
    is envelope / mvc (1; not clipped). ``rate_hz`` >= :data:`MIN_RATE_HZ`.
    """

    def __init__(self, rate_hz: float, mvc: float = 1.0, where: str = 'emg') -> None:
        self.rate_hz = check_rate(rate_hz, where)
        if isinstance(mvc, bool) or not isinstance(mvc, (int, float)) or \
                not math.isfinite(mvc) or mvc <= 0.0:
            raise ValueError(f'{where}.mvc: must be a positive number (the unit of the raw '
                             f'EMG), got {mvc!r}')
        self.mvc = float(mvc)
        self.where = where
        self._band, self._low = design(self.rate_hz)
        self.reset()

    def reset(self) -> None:
        """Return the filters to rest (zero state)."""
        self._band_zi = np.zeros((self._band.shape[0], 2))
        self._low_zi = np.zeros((self._low.shape[0], 2))

    def process(self, block: Any) -> np.ndarray:
        """Return the normalised envelope (1) of the next block of raw samples.

        ValueError (state unchanged) if a sample is not finite.
        """
        from scipy import signal
        raw = check_samples(block, self.where)
        band, self._band_zi = signal.sosfilt(self._band, raw, zi=self._band_zi)
        rectified = np.abs(band)
        low, self._low_zi = signal.sosfilt(self._low, rectified, zi=self._low_zi)
        return low / self.mvc


def envelope(raw: Any, rate_hz: float, mvc: 'float | None' = None,
             where: str = 'emg') -> tuple[np.ndarray, float]:
    """Filter a whole raw signal: return its normalised envelope and the mvc used.

    mvc None: the signal's own maximal envelope, so the envelope peaks at 1.
    """
    samples = check_samples(raw, where)
    rate = check_rate(rate_hz, where)
    if mvc is None:
        unscaled = EnvelopeFilter(rate, 1.0, where).process(samples)
        peak = float(unscaled.max()) if unscaled.size else 0.0
        if not peak > 0.0:
            raise ValueError(f'{where}: the EMG is flat (zero envelope); give mvc')
        return unscaled / peak, peak
    return EnvelopeFilter(rate, mvc, where).process(samples), float(mvc)
