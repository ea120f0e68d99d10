"""The M-waves of a run: every pulse each muscle received, and the EMG they evoke.

:func:`pulses_of` reads the pulses from a run's logged muscle states (the
latest and previous pulse times, the recruitment of the latest pulse, the
fatigue output), :func:`evoked_emg` turns them into each muscle's evoked EMG
(:mod:`fes_sim.muscle.emg.mwave`) and its peak-to-peak amplitude per pulse,
also held from each pulse's step as a signal at the exchange steps.
"""

from dataclasses import dataclass

import numpy as np

from fes_sim.muscle import kernel
from fes_sim.muscle.emg.mwave import MWaveParams, synthesize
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
