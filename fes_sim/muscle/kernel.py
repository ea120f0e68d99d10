"""Compiled exchange step of the DEMAR model for many muscles at once.

One call advances every muscle from t0 to t0 + dt. Each muscle's interval is
split at every pulse and every command phase edge (the places where u(t) or
its derivative jumps), and each piece is integrated with classical RK4 in equal
sub-steps no longer than ``h_max_s``. Between edges the right-hand side is
smooth, so the integrator keeps its fourth order across pulse switching.

Pulse schedule (per muscle): a channel switched on at t0 fires at t0; pulses
then follow at 1/f. A frequency change keeps the train's phase where it can
(next pulse at max(t0, t_last + 1/f_new)); f = 0 stops the train. Pulse width
and intensity are sampled at each pulse, which sets alpha until the next one.
A pulse of zero charge (pw = 0 or i = 0) is no pulse: it fires no command.

Inputs are checked before anything is changed: on a bad input the state is
left as it was and a nonzero code says which muscle and which field
(:func:`decode_error`).
"""

import math

from numba import njit
import numpy as np

from fes_sim.muscle import equations as eq
from fes_sim.muscle.params import PARAM_COLUMNS
from fes_sim.wire.fields import MUSCLE_SIGNALS

# State matrix columns (n_muscles, N_STATE).
K_C, F_C, EPS_C, T_LAST, T_PREV, T_NEXT, ALPHA, PW, AMP, FREQ = range(10)
N_STATE = 10
STATE_COLUMNS = ('k_c', 'f_c', 'eps_c', 't_last', 't_prev', 't_next', 'alpha',
                 'pulse_width', 'intensity', 'frequency')
# Output matrix columns (n_muscles, N_OUT), values at t0 + dt.
OUT_U, OUT_EPS, OUT_LENGTH, OUT_FORCE = range(4)
N_OUT = 4

# Parameter matrix columns, in params.PARAM_COLUMNS order.
(P_VARIANT, P_K_M, P_F_M, P_K_S, P_K_P, P_K_EP, P_L_C0, P_L0, P_FL_WIDTH, P_PW_MAX,
 P_I_MAX, P_F_MAX, P_U_P, P_U_M, P_T_C, P_T_TR, P_T_RISE, P_A_PW, P_A_I, P_B, P_C,
 P_H_MAX, P_T_ZERO_RISE, P_T_ZERO_FALL) = range(len(PARAM_COLUMNS) + 2)

# Error fields (decode_error).
ERROR_FIELDS = ('', 'pulse_width', 'intensity', 'frequency', 'eps', 'deps', 'time',
                'state')
_FIELD_SLOTS = 8
ERROR_TIME = 6
# Helpers that take array rows are inlined into the step: as separate
# functions, every call would pay reference counting on its array arguments.
_inline = njit(cache=True, nogil=True, inline='always')

# Times closer than this are the same instant (s): well below any sub-step.
TIME_TOL = 1e-12


@_inline
def _u_at(t, s, p):
    return eq.command(int(p[P_VARIANT]), t - s[T_LAST], t - s[T_PREV], p[P_U_P], p[P_U_M],
                      p[P_T_C], p[P_T_TR], p[P_T_RISE])


@_inline
def _next_edge(t, s, p):
    """Earliest command phase edge strictly after t (inf if none)."""
    best = math.inf
    t_c = p[P_T_C]
    t_tr = p[P_T_TR]
    # The original command jumps at t_c and t_c + t_tr. The new one has slope
    # jumps at t_rise, t_c and t_c + t_tr, and kinks of |u| where it crosses 0;
    # the previous pulse's bump still shapes it.
    if p[P_VARIANT] == 0.0:
        offsets = (t_c, t_c + t_tr, t_c, t_c, t_c)
    else:
        offsets = (p[P_T_RISE], t_c, t_c + t_tr, p[P_T_ZERO_RISE], p[P_T_ZERO_FALL])
    for base in (s[T_LAST], s[T_PREV]):
        if base == -math.inf:
            continue
        for offset in offsets:
            edge = base + offset
            if t + TIME_TOL < edge < best:
                best = edge
    return best


@_inline
def _rk4(t, h, s, p, deps, u_segment):
    """One classical RK4 step of (k_c, F_c, eps_c) in place.

    u_segment: the original command's constant value on this piece (its edges
    are jumps, so a stage on the piece's end must not see the next phase), or
    nan for the new command, which is continuous and evaluated at each stage.
    """
    alpha = s[ALPHA]
    k_m, f_m, k_s, l0, l_c0, w = p[P_K_M], p[P_F_M], p[P_K_S], p[P_L0], p[P_L_C0], p[P_FL_WIDTH]
    k, f, e = s[K_C], s[F_C], s[EPS_C]
    if math.isnan(u_segment):
        u1 = _u_at(t, s, p)
        u2 = _u_at(t + 0.5 * h, s, p)
        u4 = _u_at(t + h, s, p)
    else:
        u1 = u2 = u4 = u_segment
    dk1, df1, de1 = eq.demar_rhs(u1, alpha, deps, k, f, e, k_m, f_m, k_s, l0, l_c0, w)
    dk2, df2, de2 = eq.demar_rhs(u2, alpha, deps, k + 0.5 * h * dk1, f + 0.5 * h * df1,
                                 e + 0.5 * h * de1, k_m, f_m, k_s, l0, l_c0, w)
    dk3, df3, de3 = eq.demar_rhs(u2, alpha, deps, k + 0.5 * h * dk2, f + 0.5 * h * df2,
                                 e + 0.5 * h * de2, k_m, f_m, k_s, l0, l_c0, w)
    dk4, df4, de4 = eq.demar_rhs(u4, alpha, deps, k + h * dk3, f + h * df3, e + h * de3,
                                 k_m, f_m, k_s, l0, l_c0, w)
    s[K_C] = k + h / 6.0 * (dk1 + 2.0 * dk2 + 2.0 * dk3 + dk4)
    s[F_C] = f + h / 6.0 * (df1 + 2.0 * df2 + 2.0 * df3 + df4)
    s[EPS_C] = e + h / 6.0 * (de1 + 2.0 * de2 + 2.0 * de3 + de4)


@_inline
def _numerator(t, s, p, deps, u_segment):
    """Eq. 4 numerator at t for the current state (its sign is S)."""
    u = u_segment if not math.isnan(u_segment) else _u_at(t, s, p)
    f0 = p[P_F_M] * eq.force_length(s[EPS_C], p[P_FL_WIDTH])
    return eq.eps_c_numerator(deps, u, s[ALPHA], s[F_C], f0, p[P_K_S], p[P_L0])


@_inline
def _integrate_piece(t, t_stop, s, p, deps, u_segment):
    """RK4 from t to t_stop over a piece with no command edge inside.

    Sub-steps are equal and at most h_max_s. The one remaining kink, where the
    eq. 4 numerator (hence S and |deps_c/dt|) changes sign at a state-dependent
    time, is located by a secant on the numerator and made a step boundary, so
    that RK4 keeps its order across it.
    """
    h_max = p[P_H_MAX]
    n_start = _numerator(t, s, p, deps, u_segment)
    while t < t_stop - TIME_TOL:
        remaining = t_stop - t
        h = remaining / max(1, int(math.ceil(remaining / h_max - 1e-9)))
        k, f, e = s[K_C], s[F_C], s[EPS_C]
        _rk4(t, h, s, p, deps, u_segment)
        n_end = _numerator(t + h, s, p, deps, u_segment)
        if n_start * n_end < 0.0:
            h_cross = h * n_start / (n_start - n_end)
            if 1e-3 * h < h_cross < (1.0 - 1e-3) * h:
                s[K_C], s[F_C], s[EPS_C] = k, f, e
                _rk4(t, h_cross, s, p, deps, u_segment)
                t += h_cross
                n_start = _numerator(t, s, p, deps, u_segment)
                continue
        t += h
        n_start = n_end


@_inline
def _fire_due_pulses(t, s, p):
    """Deliver every pulse scheduled at or before t."""
    while s[T_NEXT] <= t + TIME_TOL:
        s[T_PREV] = s[T_LAST]
        s[T_LAST] = s[T_NEXT]
        s[ALPHA] = eq.recruitment(int(p[P_VARIANT]), s[PW], s[AMP], p[P_PW_MAX], p[P_I_MAX],
                                  p[P_A_PW], p[P_A_I], p[P_B], p[P_C])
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
    return 0


@njit(cache=True, nogil=True)
def step(state, params, pw, amp, freq, eps0, deps, t0, dt, out):
    """Advance every muscle from t0 to t0 + dt (s) in place; 0 on success.

    state (n, N_STATE), params (n, len(PARAM_COLUMNS)); pw (s), amp (A), freq
    (Hz): the stimulation setting holding over the step; eps0 (1): muscle strain
    at t0; deps (1/s): its rate, constant over the step (0 = isometric). Fills
    out (n, N_OUT) with u, eps, length and total force at t0 + dt. A nonzero
    return is an error code for :func:`decode_error`; the state is then unchanged.
    """
    code = _check(params, pw, amp, freq, eps0, deps, t0, dt)
    if code != 0:
        return code
    t_end = t0 + dt
    backup = state.copy()
    for m in range(state.shape[0]):
        s = state[m]
        p = params[m]
        _apply_setting(t0, s, pw[m], amp[m], freq[m])
        t = t0
        while True:
            _fire_due_pulses(t, s, p)
            if t >= t_end - TIME_TOL:
                break
            seg_end = min(t_end, s[T_NEXT], _next_edge(t, s, p))
            u_segment = _u_at(0.5 * (t + seg_end), s, p) if p[P_VARIANT] == 0.0 else math.nan
            _integrate_piece(t, seg_end, s, p, deps[m], u_segment)
            t = seg_end
        eps = eps0[m] + deps[m] * dt
        out[m, OUT_U] = _u_at(t_end, s, p)
        out[m, OUT_EPS] = eps
        out[m, OUT_LENGTH] = p[P_L0] * (1.0 + eps)
        out[m, OUT_FORCE] = eq.total_force(s[F_C], eps, p[P_K_P], p[P_K_EP])
        if not (math.isfinite(s[K_C]) and math.isfinite(s[F_C]) and math.isfinite(s[EPS_C])):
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
# (matrix, column), matrix 0 = state, 1 = out.
SIGNALS = MUSCLE_SIGNALS
_SOURCE_OF_SIGNAL = {'u': (1, OUT_U), 'alpha': (0, ALPHA), 'k_c': (0, K_C), 'f_c': (0, F_C),
                     'eps_c': (0, EPS_C), 'eps': (1, OUT_EPS), 'length': (1, OUT_LENGTH),
                     'force': (1, OUT_FORCE)}
_SIGNAL_SOURCES = tuple(_SOURCE_OF_SIGNAL[name] for name in SIGNALS)


@njit(cache=True, nogil=True)
def signals_into(state, out, dst):
    """Copy every signal (SIGNALS order) into the rows of dst (len(SIGNALS), n_muscles)."""
    for row in range(len(_SIGNAL_SOURCES)):
        matrix, column = _SIGNAL_SOURCES[row]
        src = state if matrix == 0 else out
        for m in range(state.shape[0]):
            dst[row, m] = src[m, column]


def initial_state(params: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Relaxed state matrix: no force, no stiffness, no pulse yet.

    With F_c = 0 the series spring is slack, and a passive contractile element
    follows the whole muscle (eq. 4 with k_c = F_c = alpha = 0 gives
    L_c0 deps_c = L0 deps), so eps_c = eps L0 / L_c0.
    """
    n = params.shape[0]
    state = np.zeros((n, N_STATE))
    state[:, EPS_C] = np.asarray(eps, dtype=float) * params[:, P_L0] / params[:, P_L_C0]
    state[:, T_LAST] = -np.inf
    state[:, T_PREV] = -np.inf
    state[:, T_NEXT] = np.inf
    return state
