"""Compiled exchange step of many muscles at once, of any force model family.

One call advances every muscle from t0 to t0 + dt. Per muscle it dispatches on
the family column of the parameter table to that family's inlined advance
(:mod:`fes_sim.muscle.models`): the engine, the nodes and the recorder call
this one step whatever families a scenario mixes. The column layout of the
state, parameter and output matrices is :mod:`fes_sim.muscle.layout`.

Pulse schedule (per muscle, every family): a channel switched on at t0 fires
at t0; pulses then follow at 1/f. A frequency change keeps the train's phase
where it can (next pulse at max(t0, t_last + 1/f_new)); f = 0 stops the train.
Pulse width and intensity are sampled at each pulse, which sets the pulse's
effect until the next one. A pulse of zero charge (pw = 0 or i = 0) is no
pulse. Each muscle's interval is split at every pulse (and, for DEMAR, every
command phase edge), and each piece is integrated with classical RK4 in equal
sub-steps no longer than ``h_max_s``.

Inputs are checked before anything is changed: on a bad input the state is
left as it was and a nonzero code says which muscle and which field
(:func:`decode_error`).
"""

import math

from numba import njit
import numpy as np

from fes_sim.muscle import layout
from fes_sim.muscle.layout import (ALPHA, AMP, EPS_C, F_C, Family, FREQ, K_C, N_OUT, N_PARAM,
                                   N_STATE, OUT_EPS, OUT_FATIGUE, OUT_FORCE, OUT_LENGTH, OUT_U,
                                   P_A_I, P_A_PW, P_B, P_C, P_F_M, P_F_MAX, P_FAMILY, P_FATIGUE,
                                   P_FL_WIDTH, P_H_MAX, P_I_MAX, P_K_EP, P_K_M, P_K_P, P_K_S,
                                   P_L0, P_L_C0, P_PW_MAX, P_T_C, P_T_RISE, P_T_TR,
                                   P_T_ZERO_FALL, P_T_ZERO_RISE, P_U_M, P_U_P, P_VARIANT, PW,
                                   T_LAST, T_NEXT, T_PREV, VOL)
from fes_sim.muscle.models import demar, ding2003, ding2007, hmed2018
from fes_sim.wire.fields import MUSCLE_SIGNALS

__all__ = [
    'ALPHA', 'AMP', 'EPS_C', 'F_C', 'FREQ', 'K_C', 'N_OUT', 'N_PARAM', 'N_STATE', 'OUT_EPS',
    'OUT_FATIGUE', 'OUT_FORCE', 'OUT_LENGTH', 'OUT_U', 'P_A_I', 'P_A_PW', 'P_B', 'P_C', 'P_F_M',
    'P_F_MAX', 'P_FAMILY', 'P_FATIGUE', 'P_FL_WIDTH', 'P_H_MAX', 'P_I_MAX', 'P_K_EP', 'P_K_M',
    'P_K_P', 'P_K_S', 'P_L0', 'P_L_C0', 'P_PW_MAX', 'P_T_C', 'P_T_RISE', 'P_T_TR',
    'P_T_ZERO_FALL', 'P_T_ZERO_RISE', 'P_U_M', 'P_U_P', 'P_VARIANT', 'PW', 'SIGNALS',
    'STATE_COLUMNS', 'T_LAST', 'T_NEXT', 'T_PREV', 'VOL', 'decode_error', 'fatigue_into',
    'initial_outputs', 'initial_state', 'model_state_labels', 'model_states',
    'model_states_into', 'signals_into', 'step']

STATE_COLUMNS = ('k_c', 'f_c', 'eps_c', 't_last', 't_prev', 't_next', 'alpha', 'pulse_width',
                 'intensity', 'frequency', 'family_0', 'family_1', 'family_2', 'family_3',
                 'family_4', 'family_5', 'activation')
assert len(STATE_COLUMNS) == N_STATE

# Error fields (decode_error).
ERROR_FIELDS = ('', 'pulse_width', 'intensity', 'frequency', 'eps', 'deps', 'time',
                'state')
_FIELD_SLOTS = 8
ERROR_TIME = 6
_inline = njit(cache=True, nogil=True, inline='always')

# Times closer than this are the same instant (s): well below any sub-step.
TIME_TOL = demar.TIME_TOL

_DEMAR = int(Family.DEMAR)
_DING2003 = int(Family.DING2003)
_DING2007 = int(Family.DING2007)
_HMED2018 = int(Family.HMED2018)


@_inline
def _fire_due_pulses(t, s, p, family):
    """Deliver every pulse scheduled at or before t."""
    while s[T_NEXT] <= t + TIME_TOL:
        s[T_PREV] = s[T_LAST]
        s[T_LAST] = s[T_NEXT]
        if family == _DEMAR:
            demar.fire_pulse(s, p)
        elif family == _DING2003:
            ding2003.fire_pulse(s, p)
        elif family == _DING2007:
            ding2007.fire_pulse(s, p)
        else:
            hmed2018.fire_pulse(s, p)
        s[T_NEXT] = s[T_NEXT] + 1.0 / s[FREQ]


@_inline
def _apply_setting(t0, s, pw, amp, freq):
    """Take a new stimulation setting at t0 and (re)schedule the pulse train."""
    was_on = s[FREQ] > 0.0 and s[PW] > 0.0 and s[AMP] > 0.0
    on = freq > 0.0 and pw > 0.0 and amp > 0.0
    if on and not was_on:
        s[T_NEXT] = t0
    elif on and freq != s[FREQ]:
        s[T_NEXT] = max(t0, s[T_LAST] + 1.0 / freq) if s[T_LAST] > -math.inf else t0
    elif not on:
        s[T_NEXT] = math.inf
    s[PW] = pw
    s[AMP] = amp
    s[FREQ] = freq


@njit(cache=True, nogil=True)
def _check(params, pw, amp, freq, eps0, deps, t0, dt):
    if not (math.isfinite(t0) and math.isfinite(dt) and dt > 0.0):
        return ERROR_TIME
    for m in range(params.shape[0]):
        p = params[m]
        base = (m + 1) * _FIELD_SLOTS
        if not (math.isfinite(pw[m]) and 0.0 <= pw[m] <= p[P_PW_MAX]):
            return base + 1
        if not (math.isfinite(amp[m]) and 0.0 <= amp[m] <= p[P_I_MAX]):
            return base + 2
        if not (math.isfinite(freq[m]) and 0.0 <= freq[m] <= p[P_F_MAX]):
            return base + 3
        if not math.isfinite(eps0[m]):
            return base + 4
        if not math.isfinite(deps[m]):
            return base + 5
        if not 0 <= int(p[P_FAMILY]) <= _HMED2018:
            return base + 7
    return 0


@njit(cache=True, nogil=True)
def step(state, params, pw, amp, freq, eps0, deps, t0, dt, out):
    """Advance every muscle from t0 to t0 + dt (s) in place; 0 on success.

    state (n, N_STATE), params (n, N_PARAM); pw (s), amp (A), freq (Hz): the
    stimulation setting holding over the step; eps0 (1): muscle strain at t0;
    deps (1/s): its rate, constant over the step (0 = isometric). Fills out
    (n, N_OUT) with u, eps, length, total force and fatigue at t0 + dt. A
    nonzero return is an error code for :func:`decode_error`; the state is then
    unchanged.
    """
    code = _check(params, pw, amp, freq, eps0, deps, t0, dt)
    if code != 0:
        return code
    t_end = t0 + dt
    backup = state.copy()
    for m in range(state.shape[0]):
        s = state[m]
        p = params[m]
        family = int(p[P_FAMILY])
        _apply_setting(t0, s, pw[m], amp[m], freq[m])
        t = t0
        while True:
            _fire_due_pulses(t, s, p, family)
            if t >= t_end - TIME_TOL:
                break
            if family == _DEMAR:
                seg_end = min(t_end, s[T_NEXT], demar.piece_end(t, s, p))
                demar.advance_piece(t, seg_end, s, p, deps[m])
            else:
                seg_end = min(t_end, s[T_NEXT])
                ding2003.advance_piece(t, seg_end, s, p)
            t = seg_end
        eps = eps0[m] + deps[m] * dt
        o = out[m]
        o[OUT_EPS] = eps
        o[OUT_LENGTH] = p[P_L0] * (1.0 + eps)
        if family == _DEMAR:
            demar.outputs(t_end, eps, s, p, o)
            ok = demar.finite(s)
        else:
            ding2003.outputs(s, p, o)
            ok = ding2003.finite(s)
        if not ok:
            state[:] = backup
            return (m + 1) * _FIELD_SLOTS + 7
    return 0


def decode_error(code: int) -> tuple[int, str]:
    """(muscle index or -1, field name) of a nonzero :func:`step` code."""
    if code == ERROR_TIME:
        return -1, 'time'
    return code // _FIELD_SLOTS - 1, ERROR_FIELDS[code % _FIELD_SLOTS]


# The signals a muscle publishes, in the order of the fes_sim_msgs/MuscleStates
# float64[] fields (defined once, in fes_sim.wire.fields), and where each is:
# (matrix, column), matrix 0 = state, 1 = out. Every family writes its
# counterpart of each signal at these columns (0 where it has none; the table
# of what each means per family is SIGNAL_MEANING in fes_sim.muscle.models).
SIGNALS = MUSCLE_SIGNALS
_SOURCE_OF_SIGNAL = {'u': (1, OUT_U), 'alpha': (0, ALPHA), 'k_c': (0, K_C), 'f_c': (0, F_C),
                     'eps_c': (0, EPS_C), 'eps': (1, OUT_EPS), 'length': (1, OUT_LENGTH),
                     'force': (1, OUT_FORCE), 'fatigue': (1, OUT_FATIGUE),
                     'activation': (0, VOL)}
_SIGNAL_SOURCES = tuple(_SOURCE_OF_SIGNAL[name] for name in SIGNALS)


@njit(cache=True, nogil=True)
def signals_into(state, out, dst):
    """Copy every signal (SIGNALS order) into the rows of dst (len(SIGNALS), n_muscles)."""
    for row in range(len(_SIGNAL_SOURCES)):
        matrix, column = _SIGNAL_SOURCES[row]
        src = state if matrix == 0 else out
        for m in range(state.shape[0]):
            dst[row, m] = src[m, column]


@njit(cache=True, nogil=True)
def fatigue_into(out, dst):
    """Copy each muscle's fatigue (fraction of its rested maximal force left, 1) into dst (n,)."""
    for m in range(out.shape[0]):
        dst[m] = out[m, OUT_FATIGUE]


# Each family's own states (name, unit, state column), the order they are published in.
_MODEL_STATES = {Family.DEMAR: demar.STATES, Family.DING2003: ding2003.STATES,
                 Family.DING2007: ding2003.STATES, Family.HMED2018: ding2003.STATES}
_MAX_STATES = max(len(v) for v in _MODEL_STATES.values())
_STATE_COLUMNS_OF = np.full((len(Family), _MAX_STATES), -1, dtype=np.int64)
_STATE_COUNT_OF = np.zeros(len(Family), dtype=np.int64)
for _family, _states in _MODEL_STATES.items():
    _STATE_COUNT_OF[int(_family)] = len(_states)
    _STATE_COLUMNS_OF[int(_family), :len(_states)] = [column for _, _, column in _states]


def _family_of(family: 'Family | str | int') -> Family:
    if isinstance(family, str):
        try:
            return Family[family.upper()]
        except KeyError:
            raise ValueError(f'muscle model {family!r} unknown; known: '
                             f'{", ".join(layout.FAMILY_NAMES)}') from None
    return Family(int(family))


def model_states(family: 'Family | str | int') -> tuple[tuple[str, str, int], ...]:
    """Return a family's own states: (name, unit, state column) each, in publication order."""
    return _MODEL_STATES[_family_of(family)]


@njit(cache=True, nogil=True)
def model_states_into(state, table, dst):
    """Copy every muscle's own states, muscle after muscle, into the flat dst; return the count.

    The order is that of :func:`model_state_labels` for the same table.
    """
    k = 0
    for m in range(state.shape[0]):
        family = int(table[m, P_FAMILY])
        for j in range(_STATE_COUNT_OF[family]):
            dst[k] = state[m, _STATE_COLUMNS_OF[family, j]]
            k += 1
    return k


def model_state_labels(names, table: np.ndarray) -> list[tuple[str, str, str]]:
    """(muscle, state, unit) of every entry :func:`model_states_into` writes, in order."""
    labels = []
    for name, row in zip(names, table):
        for state, unit, _ in model_states(int(row[P_FAMILY])):
            labels.append((name, state, unit))
    return labels


def initial_state(params: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Relaxed, rested state matrix: no force, no pulse yet, fatigue states at rest."""
    n = params.shape[0]
    eps = np.asarray(eps, dtype=float)
    state = np.zeros((n, N_STATE))
    state[:, T_LAST] = -np.inf
    state[:, T_PREV] = -np.inf
    state[:, T_NEXT] = np.inf
    for m in range(n):
        if int(params[m, P_FAMILY]) == _DEMAR:
            demar.initial(state[m], params[m], float(eps[m]))
        else:
            ding2003.initial(state[m], params[m], float(eps[m]))
    return state


def initial_outputs(params: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Return the outputs of relaxed, rested muscles at strain eps (n, N_OUT)."""
    eps = np.asarray(eps, dtype=float)
    out = np.zeros((params.shape[0], N_OUT))
    for m in range(params.shape[0]):
        if int(params[m, P_FAMILY]) == _DEMAR:
            out[m, OUT_U] = demar.rested_u(params[m])
    out[:, OUT_EPS] = eps
    out[:, OUT_LENGTH] = params[:, P_L0] * (1.0 + eps)
    out[:, OUT_FATIGUE] = 1.0
    return out
