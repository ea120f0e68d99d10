"""The M-wave: the compound muscle action potential each stimulation pulse evokes.

Each pulse at t_p evokes, in the stimulated muscle, a biphasic wave of the
first-order Hermite-Rodriguez shape that Lo Conte, Merletti & Sandri (1994,
IEEE Trans Biomed Eng 41:1147) fit to surface motor unit and M-wave
potentials::

    m(t) = M x exp(-x^2) / P,  x = (t - t_p - latency - duration/2) / (duration/4)

(P = 2 exp(-1/2)/sqrt(2), so M is the peak-to-peak amplitude; the wave holds
> 99.8 % of its energy within ``duration``). Its amplitude is
``M = m_max_mv * r * phi``: r the fraction of motor units the pulse recruits
(the family's recruitment: DEMAR alpha, Hmed 2018 lambda, Ding 2007's
pulse-width factor; Ding 2003 models its muscle fully recruited, r = 1), phi
the fraction of the rested maximal force left (the ``fatigue`` output; 1
without fatigue). Scaling by phi is ours, with no published law we found:
the evoked EMG falls as stimulated muscle fatigues, which is why the DEMAR
team (Zhang, Guiraud, Benoussaad et al.) track fatigue and predict FES torque
from it.

The stimulation artefact is blanked as amplifiers do: samples within
``blank_s`` after each pulse are 0 (the artefact is not simulated, so the
blanked signal is what a blanking amplifier records). The latency must
exceed the blanking window.
"""

from dataclasses import dataclass, fields
import math
from typing import Any

import numpy as np

# Peak-to-peak of x exp(-x^2): its extrema are at x = +-1/sqrt(2).
_SHAPE_P2P = 2.0 * math.exp(-0.5) / math.sqrt(2.0)


@dataclass(frozen=True)
class MWaveParams:
    """M-wave latency, duration, amplitude, sampling and blanking (SI units, mV)."""

    latency_s: float = 0.004     # s, pulse to wave onset [chosen: 3-6 ms for surface
    #                              stimulation at the motor point of the quadriceps]
    duration_s: float = 0.010    # s, biphasic wave duration [chosen: about 10 ms, the
    #                              surface M-wave's (Merletti & Parker 2004)]
    m_max_mv: float = 10.0       # mV, peak-to-peak at full recruitment, rested [chosen:
    #                              surface M_max of the vasti is 5-15 mV]
    rate_hz: float = 2000.0      # Hz, sampling rate of the waveform [chosen: >= 1 kHz]
    blank_s: float = 0.002       # s, artefact blanking after each pulse [chosen: 1-3 ms
    #                              amplifier blanking, shorter than the latency]

    def validated(self) -> 'MWaveParams':
        """Return self, or raise ValueError naming the inadmissible field."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value < 0.0:
                raise ValueError(f'm_wave.{f.name}: must be a finite number >= 0, '
                                 f'got {value!r}')
        if self.duration_s <= 0.0 or self.m_max_mv <= 0.0:
            raise ValueError('m_wave: duration_s and m_max_mv must be > 0')
        if self.rate_hz < 1000.0:
            raise ValueError(f'm_wave.rate_hz: must be >= 1000 Hz, got {self.rate_hz!r}')
        if self.latency_s < self.blank_s:
            raise ValueError(f'm_wave.latency_s: {self.latency_s!r} s is inside the blanking '
                             f'window blank_s = {self.blank_s!r} s')
        return self


def m_wave(tau: Any, amplitude: float, p: MWaveParams) -> np.ndarray:
    """Return the wave (mV) tau (s) after its pulse, peak-to-peak ``amplitude`` (mV)."""
    tau = np.asarray(tau, dtype=float)
    x = (tau - p.latency_s - 0.5 * p.duration_s) / (0.25 * p.duration_s)
    return amplitude / _SHAPE_P2P * x * np.exp(-x * x)


def synthesize(pulse_times: Any, amplitudes: Any, t_end: float,
               p: MWaveParams) -> tuple[np.ndarray, np.ndarray]:
    """Return (t s, evoked EMG mV) of one muscle from 0 to t_end, artefacts blanked.

    Each pulse's wave is summed over [t_p, t_p + latency + 2 duration) (beyond
    that it is below 1e-9 of its amplitude); then every blanking window is set
    to 0.
    """
    p = p.validated()
    n = int(math.floor(t_end * p.rate_hz + 1e-9)) + 1
    t = np.arange(n) / p.rate_hz
    out = np.zeros(n)
    span = p.latency_s + 2.0 * p.duration_s
    pulses = np.asarray(pulse_times, dtype=float)
    amps = np.asarray(amplitudes, dtype=float)
    for t_p, amp in zip(pulses, amps):
        i0 = int(math.ceil(t_p * p.rate_hz - 1e-9))
        i1 = min(n, int(math.ceil((t_p + span) * p.rate_hz)))
        if i0 < n and amp != 0.0:
            out[i0:i1] += m_wave(t[i0:i1] - t_p, amp, p)
    for t_p in pulses:
        i0 = int(math.ceil(t_p * p.rate_hz - 1e-9))
        i1 = min(n, int(math.ceil((t_p + p.blank_s) * p.rate_hz - 1e-9)))
        out[max(i0, 0):i1] = 0.0
    return t, out
