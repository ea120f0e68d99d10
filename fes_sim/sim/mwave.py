"""The M-waves of a run: every pulse each muscle received, and the EMG they evoke.

:func:`pulses_of` reads the pulses from a run's logged muscle states (the
latest and previous pulse times, the recruitment of the latest pulse, the
fatigue output), :func:`evoked_emg` turns them into each muscle's evoked EMG
(:mod:`fes_sim.muscle.emg.mwave`) and its peak-to-peak amplitude per pulse,
also held from each pulse's step as a signal at the exchange steps.
"""

from dataclasses import dataclass
import math

import numpy as np

from fes_sim.muscle import kernel
from fes_sim.muscle.emg.mwave import m_wave, MWaveParams, synthesize
from fes_sim.muscle.layout import Family


@dataclass(frozen=True)
class Pulses:
    """One muscle's pulses: times (s), recruited fraction r (1), fatigue phi (1), step rows."""

    time: np.ndarray
    recruited: np.ndarray
    fatigue: np.ndarray
    row: np.ndarray


def pulses_of(states: np.ndarray, outs: np.ndarray, table: np.ndarray) -> 'list[Pulses]':
    """Return every muscle's pulses from logged states (n+1, n_m, N_STATE) and outputs.

    A pulse is new at row k when the latest pulse time changed since row
    k - 1; if two pulses fell in one step, the previous one is new too and
    gets the same recruitment. Ding 2003 has no recruitment: r = 1.
    """
    result = []
    for m in range(states.shape[1]):
        last = states[:, m, kernel.T_LAST]
        prev = states[:, m, kernel.T_PREV]
        full = int(table[m, kernel.P_FAMILY]) == int(Family.DING2003)
        times, rec, fat, rows = [], [], [], []
        seen = -np.inf
        for k in (np.flatnonzero(last[1:] != last[:-1]) + 1).tolist():
            r = 1.0 if full else float(states[k, m, kernel.ALPHA])
            for t_p in (prev[k], last[k]):
                if np.isfinite(t_p) and t_p > seen:
                    times.append(float(t_p))
                    rec.append(r)
                    fat.append(float(outs[k, m, kernel.OUT_FATIGUE]))
                    rows.append(k)
                    seen = t_p
        result.append(Pulses(np.array(times), np.array(rec), np.array(fat),
                             np.array(rows, dtype=np.int64)))
    return result


@dataclass(frozen=True)
class EvokedEmg:
    """Evoked EMG of a run's muscles.

    t (n_samples,) s and waveform (n_samples, n_muscles) mV at ``params.rate_hz``;
    per muscle the pulse times (s) and each pulse's peak-to-peak amplitude (mV);
    p2p_held (n_steps + 1, n_muscles) mV: the latest pulse's amplitude at each
    exchange step (0 before the first).
    """

    muscle_names: tuple[str, ...]
    params: MWaveParams
    t: np.ndarray
    waveform: np.ndarray
    pulse_times: tuple[np.ndarray, ...]
    p2p: tuple[np.ndarray, ...]
    p2p_held: np.ndarray


def evoked_emg(result, params: 'MWaveParams | None' = None) -> EvokedEmg:
    """Return the evoked EMG of a :class:`fes_sim.sim.result.Result` (its ``pulses``)."""
    p = (params or MWaveParams()).validated()
    t_end = float(result.t[-1])
    n_rows = result.t.shape[0]
    waves, times, p2p = [], [], []
    held = np.zeros((n_rows, len(result.muscle_names)))
    t = np.zeros(0)
    for m, pulses in enumerate(result.pulses):
        amplitude = p.m_max_mv * pulses.recruited * pulses.fatigue
        t, wave = synthesize(pulses.time, amplitude, t_end, p)
        waves.append(wave)
        times.append(pulses.time)
        p2p.append(amplitude)
        for j, row in enumerate(pulses.row):
            held[row:, m] = amplitude[j]
    waveform = np.stack(waves, axis=1) if waves else np.zeros((0, 0))
    return EvokedEmg(tuple(result.muscle_names), p, t, waveform, tuple(times), tuple(p2p), held)


class MWaveStream:
    """The evoked EMG of a set of muscles, step by step: what :func:`evoked_emg` gives a run.

    For the muscle nodes, which have no run's log: :meth:`observe` takes the
    muscles' states and outputs after each step (row k, time t_k) and finds the
    pulses new since the previous row as :func:`pulses_of` does; :meth:`samples`
    gives the waveform (mV) at the samples i / rate_hz in [t_a, t_b) once the
    muscles have passed t_b, each sample summed over the pulses in time order and
    blanked as :func:`fes_sim.muscle.emg.mwave.synthesize` does: the same numbers,
    bit for bit. :attr:`held` is each muscle's latest pulse amplitude (mV), the
    row of ``EvokedEmg.p2p_held``. ``full``: per muscle, whether its family models
    it fully recruited (Ding 2003, r = 1).
    """

    def __init__(self, params: MWaveParams, full: 'list[bool]') -> None:
        self.params = params.validated()
        self.full = list(full)
        self.reset()

    def reset(self) -> None:
        """Back to t_0: no pulse, nothing held."""
        n = len(self.full)
        self._last = np.full(n, np.nan)
        self._seen = np.full(n, -np.inf)
        self.pulses: list[list[tuple[float, float]]] = [[] for _ in range(n)]   # (t_p, amp)
        self.held = np.zeros(n)
        self._started = False

    def observe(self, state: np.ndarray, out: np.ndarray) -> None:
        """Take the muscles' state (n, N_STATE) and outputs (n, N_OUT) of the next row."""
        last = state[:, kernel.T_LAST]
        if not self._started:
            # Row 0: the reference the next rows are compared with (no pulse yet).
            self._last = last.copy()
            self._started = True
            return
        p = self.params
        for m in range(len(self.full)):
            if last[m] == self._last[m] or (np.isnan(last[m]) and np.isnan(self._last[m])):
                continue
            r = 1.0 if self.full[m] else float(state[m, kernel.ALPHA])
            amplitude = p.m_max_mv * r * float(out[m, kernel.OUT_FATIGUE])
            for t_p in (state[m, kernel.T_PREV], last[m]):
                if np.isfinite(t_p) and t_p > self._seen[m]:
                    self.pulses[m].append((float(t_p), amplitude))
                    self.held[m] = amplitude
                    self._seen[m] = t_p
        self._last = last.copy()

    def samples(self, i_a: int, i_b: int) -> np.ndarray:
        """Return the waveform (i_b - i_a, n) mV of samples i_a <= i < i_b (t = i / rate)."""
        p = self.params
        span = p.latency_s + 2.0 * p.duration_s
        t = np.arange(i_a, i_b) / p.rate_hz
        out = np.zeros((i_b - i_a, len(self.full)))
        for m, pulses in enumerate(self.pulses):
            for t_p, amp in pulses:
                i0 = max(int(math.ceil(t_p * p.rate_hz - 1e-9)), i_a)
                i1 = min(i_b, int(math.ceil((t_p + span) * p.rate_hz)))
                if i0 < i1 and amp != 0.0:
                    out[i0 - i_a:i1 - i_a, m] += m_wave(t[i0 - i_a:i1 - i_a] - t_p, amp, p)
            for t_p, _ in pulses:
                i0 = max(int(math.ceil(t_p * p.rate_hz - 1e-9)), i_a)
                i1 = min(i_b, int(math.ceil((t_p + p.blank_s) * p.rate_hz - 1e-9)))
                if i0 < i1:
                    out[i0 - i_a:i1 - i_a, m] = 0.0
            # Pulses whose waves end before i_b are done with.
            while pulses and math.ceil((pulses[0][0] + span) * p.rate_hz) < i_a:
                pulses.pop(0)
        return out
