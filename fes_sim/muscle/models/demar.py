"""DEMAR force model family (the seed's model, variants original and new), compiled advance.

The equations are :mod:`fes_sim.muscle.equations` (seed eq. 1-6), the
parameters :class:`fes_sim.muscle.params.MuscleParams`. Here: the fatigue
equation (ours) and the per-muscle advance that :func:`fes_sim.muscle.kernel.step`
inlines for DEMAR rows.

Each muscle's interval is split at every pulse and every command phase edge
(the places where u(t) or its derivative jumps), and each piece is integrated
with classical RK4 in equal sub-steps no longer than ``h_max_s``. Between edges
the right-hand side is smooth, so the integrator keeps its fourth order across
pulse switching.

Fatigue (ours: no published DEMAR fatigue equation was found). A fitness
phi in (0, 1] scales the maximal force and stiffness, F_m phi and k_m phi, in
Ding 2003's form (a recovery to rest with time constant tau_fat and a decline
proportional to the force produced):
``dphi/dt = -(phi - 1)/tau_fat + alpha_phi F_c/F_m``. phi is the ``fatigue``
output. Without fatigue phi stays exactly 1 and is not integrated.

Voluntary drive (ours; the seed names EMG input as the model's next step).
The activation a (state column VOL, from EMG: fes_sim.muscle.emg) acts
through DEMAR's two inputs, recruitment and chemical control: will recruits
a_v = a (1 - alpha) of the motor units (alpha: the stimulation's recruitment
while a train is on, else 0; :func:`fes_sim.muscle.equations.voluntary_recruitment`),
and these units, firing asynchronously, are held in contraction by the
constant command U_p. They are a second population of the contractile
element with its own share (k_v, F_v) of k_c and F_c
(:func:`fes_sim.muscle.equations.demar_voluntary_rhs`). A constant a at
fixed length gives F_c -> a F0: the tetanic force of a recruitment a. While
a muscle has no voluntary activation nor voluntary share, the step is the
stimulation-only one above, unchanged.
"""

import math

from numba import njit
import numpy as np

from fes_sim.muscle import equations as eq
from fes_sim.muscle.layout import (ALPHA, AMP, EPS_C, F_C, F_V, K_C, K_V, OUT_FATIGUE, OUT_FORCE,
                                   OUT_U, P_A_I, P_A_PW, P_ALPHA_PHI, P_B, P_C, P_F_M, P_FATIGUE,
                                   P_FL_WIDTH, P_H_MAX, P_I_MAX, P_K_EP, P_K_M, P_K_P, P_K_S, P_L0,
                                   P_L_C0, P_PW_MAX, P_T_C, P_T_RISE, P_T_TR, P_T_ZERO_FALL,
                                   P_T_ZERO_RISE, P_TAU_FAT_PHI, P_U_M, P_U_P, P_VARIANT, PHI, PW,
                                   T_LAST, T_NEXT, T_PREV, VOL)

_jit = njit(cache=True, nogil=True)
# Helpers that take array rows are inlined into the step: as separate
# functions, every call would pay reference counting on its array arguments.
_inline = njit(cache=True, nogil=True, inline='always')

# Times closer than this are the same instant (s): well below any sub-step.
TIME_TOL = 1e-12

# Own states published with their units (name, unit, state column).
STATES = (('k_c', 'N/m', K_C), ('f_c', 'N', F_C), ('eps_c', '1', EPS_C), ('phi', '1', PHI))


@_jit
def fitness_rate(phi: float, f_c: float, f_m: float, tau_fat: float, alpha_phi: float) -> float:
    """Fatigue of DEMAR (ours, in the form of Ding 2003 eq. 5): dphi/dt (1/s).

    -(phi - 1)/tau_fat + alpha_phi F_c/F_m; F_m is the rested maximal force.
    """
    return -(phi - 1.0) / tau_fat + alpha_phi * f_c / f_m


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
def _rk4(t, h, s, p, deps, u_segment, u1, shape1):
    """One classical RK4 step of (k_c, F_c, eps_c) in place, no fatigue; returns u at t + h.

    u_segment: the original command's constant value on this piece (its edges
    are jumps, so a stage on the piece's end must not see the next phase), or
    nan for the new command, which is continuous and evaluated at each stage.
    u1, shape1: the command at t and the force-length shape of eps_c at t
    (the caller has them from the previous step's end).
    """
    alpha = s[ALPHA]
    k_m, f_m, k_s, l0, l_c0, w = p[P_K_M], p[P_F_M], p[P_K_S], p[P_L0], p[P_L_C0], p[P_FL_WIDTH]
    k, f, e = s[K_C], s[F_C], s[EPS_C]
    if math.isnan(u_segment):
        u2 = _u_at(t + 0.5 * h, s, p)
        u4 = _u_at(t + h, s, p)
    else:
        u2 = u4 = u_segment
    dk1, df1, de1 = eq.demar_rhs_shaped(u1, alpha, deps, k, f, shape1, k_m, f_m, k_s, l0, l_c0)
    dk2, df2, de2 = eq.demar_rhs(u2, alpha, deps, k + 0.5 * h * dk1, f + 0.5 * h * df1,
                                 e + 0.5 * h * de1, k_m, f_m, k_s, l0, l_c0, w)
    dk3, df3, de3 = eq.demar_rhs(u2, alpha, deps, k + 0.5 * h * dk2, f + 0.5 * h * df2,
                                 e + 0.5 * h * de2, k_m, f_m, k_s, l0, l_c0, w)
    dk4, df4, de4 = eq.demar_rhs(u4, alpha, deps, k + h * dk3, f + h * df3, e + h * de3,
                                 k_m, f_m, k_s, l0, l_c0, w)
    s[K_C] = k + h / 6.0 * (dk1 + 2.0 * dk2 + 2.0 * dk3 + dk4)
    s[F_C] = f + h / 6.0 * (df1 + 2.0 * df2 + 2.0 * df3 + df4)
    s[EPS_C] = e + h / 6.0 * (de1 + 2.0 * de2 + 2.0 * de3 + de4)
    return u4


@_inline
def _rk4_fatigue(t, h, s, p, deps, u_segment, u1, shape1):
    """One classical RK4 step of (k_c, F_c, eps_c, phi) in place: F_m, k_m scaled by phi.

    As :func:`_rk4` (u1, shape1 at t given; returns u at t + h).
    """
    alpha = s[ALPHA]
    k_m, f_m, k_s, l0, l_c0, w = p[P_K_M], p[P_F_M], p[P_K_S], p[P_L0], p[P_L_C0], p[P_FL_WIDTH]
    tau_fat, a_phi = p[P_TAU_FAT_PHI], p[P_ALPHA_PHI]
    k, f, e, ph = s[K_C], s[F_C], s[EPS_C], s[PHI]
    if math.isnan(u_segment):
        u2 = _u_at(t + 0.5 * h, s, p)
        u4 = _u_at(t + h, s, p)
    else:
        u2 = u4 = u_segment
    dk1, df1, de1 = eq.demar_rhs_shaped(u1, alpha, deps, k, f, shape1, k_m * ph, f_m * ph, k_s,
                                        l0, l_c0)
    dp1 = fitness_rate(ph, f, f_m, tau_fat, a_phi)
    k2, f2, e2, p2 = k + 0.5 * h * dk1, f + 0.5 * h * df1, e + 0.5 * h * de1, ph + 0.5 * h * dp1
    dk2, df2, de2 = eq.demar_rhs(u2, alpha, deps, k2, f2, e2, k_m * p2, f_m * p2, k_s, l0, l_c0,
                                 w)
    dp2 = fitness_rate(p2, f2, f_m, tau_fat, a_phi)
    k3, f3, e3, p3 = k + 0.5 * h * dk2, f + 0.5 * h * df2, e + 0.5 * h * de2, ph + 0.5 * h * dp2
    dk3, df3, de3 = eq.demar_rhs(u2, alpha, deps, k3, f3, e3, k_m * p3, f_m * p3, k_s, l0, l_c0,
                                 w)
    dp3 = fitness_rate(p3, f3, f_m, tau_fat, a_phi)
    k4, f4, e4, p4 = k + h * dk3, f + h * df3, e + h * de3, ph + h * dp3
    dk4, df4, de4 = eq.demar_rhs(u4, alpha, deps, k4, f4, e4, k_m * p4, f_m * p4, k_s, l0, l_c0,
                                 w)
    dp4 = fitness_rate(p4, f4, f_m, tau_fat, a_phi)
    s[K_C] = k + h / 6.0 * (dk1 + 2.0 * dk2 + 2.0 * dk3 + dk4)
    s[F_C] = f + h / 6.0 * (df1 + 2.0 * df2 + 2.0 * df3 + df4)
    s[EPS_C] = e + h / 6.0 * (de1 + 2.0 * de2 + 2.0 * de3 + de4)
    s[PHI] = ph + h / 6.0 * (dp1 + 2.0 * dp2 + 2.0 * dp3 + dp4)
    return u4


@_inline
def _voluntary_rates(u, k, f, e, kv, fv, ph, c, fatigue):
    """Return the rates of (k_c, F_c, eps_c, k_v, F_v, phi) of :func:`_rk4_voluntary`.

    c: (alpha, a_v, U_p, deps, k_m, F_m, k_s, L0, L_c0, force-length width,
    tau_fat, alpha_phi); F_m and k_m are scaled by phi; phi's rate is 0
    without fatigue.
    """
    alpha, a_v, u_v, deps, k_m, f_m, k_s, l0, l_c0, w, tau_fat, a_phi = c
    dk, df, de, dkv, dfv = eq.demar_voluntary_rhs(
        u, alpha, a_v, u_v, deps, k, f, kv, fv, eq.force_length(e, w), k_m * ph, f_m * ph,
        k_s, l0, l_c0)
    dp = fitness_rate(ph, f, f_m, tau_fat, a_phi) if fatigue else 0.0
    return dk, df, de, dkv, dfv, dp


@_inline
def _rk4_voluntary(t, h, s, p, deps, u_segment, u1, a_v, fatigue):
    """One RK4 step of (k_c, F_c, eps_c, k_v, F_v, and phi with fatigue) in place.

    As :func:`_rk4` with the voluntary population (recruitment a_v, command
    U_p) beside the stimulated one; F_m, k_m scaled by phi. Returns u at t + h.
    """
    alpha = s[ALPHA]
    u_v = p[P_U_P]
    k_m, f_m, k_s, l0, l_c0, w = p[P_K_M], p[P_F_M], p[P_K_S], p[P_L0], p[P_L_C0], p[P_FL_WIDTH]
    tau_fat, a_phi = p[P_TAU_FAT_PHI], p[P_ALPHA_PHI]
    k, f, e, kv, fv, ph = s[K_C], s[F_C], s[EPS_C], s[K_V], s[F_V], s[PHI]
    if math.isnan(u_segment):
        u2 = _u_at(t + 0.5 * h, s, p)
        u4 = _u_at(t + h, s, p)
    else:
        u2 = u4 = u_segment
    c = (alpha, a_v, u_v, deps, k_m, f_m, k_s, l0, l_c0, w, tau_fat, a_phi)
    dk1, df1, de1, dkv1, dfv1, dp1 = _voluntary_rates(u1, k, f, e, kv, fv, ph, c, fatigue)
    dk2, df2, de2, dkv2, dfv2, dp2 = _voluntary_rates(
        u2, k + 0.5 * h * dk1, f + 0.5 * h * df1, e + 0.5 * h * de1, kv + 0.5 * h * dkv1,
        fv + 0.5 * h * dfv1, ph + 0.5 * h * dp1, c, fatigue)
    dk3, df3, de3, dkv3, dfv3, dp3 = _voluntary_rates(
        u2, k + 0.5 * h * dk2, f + 0.5 * h * df2, e + 0.5 * h * de2, kv + 0.5 * h * dkv2,
        fv + 0.5 * h * dfv2, ph + 0.5 * h * dp2, c, fatigue)
    dk4, df4, de4, dkv4, dfv4, dp4 = _voluntary_rates(
        u4, k + h * dk3, f + h * df3, e + h * de3, kv + h * dkv3, fv + h * dfv3, ph + h * dp3,
        c, fatigue)
    s[K_C] = k + h / 6.0 * (dk1 + 2.0 * dk2 + 2.0 * dk3 + dk4)
    s[F_C] = f + h / 6.0 * (df1 + 2.0 * df2 + 2.0 * df3 + df4)
    s[EPS_C] = e + h / 6.0 * (de1 + 2.0 * de2 + 2.0 * de3 + de4)
    s[K_V] = kv + h / 6.0 * (dkv1 + 2.0 * dkv2 + 2.0 * dkv3 + dkv4)
    s[F_V] = fv + h / 6.0 * (dfv1 + 2.0 * dfv2 + 2.0 * dfv3 + dfv4)
    if fatigue:
        s[PHI] = ph + h / 6.0 * (dp1 + 2.0 * dp2 + 2.0 * dp3 + dp4)
    return u4


@_inline
def _voluntary_numerator(u, s, p, deps, a_v):
    """Eq. 4 numerator with the voluntary population, for the current state."""
    f0 = p[P_F_M] * s[PHI] * eq.force_length(s[EPS_C], p[P_FL_WIDTH])
    return eq.voluntary_numerator(deps, u, s[ALPHA], a_v, p[P_U_P], s[F_C], s[F_V], f0,
                                  p[P_K_S], p[P_L0])


@_inline
def _next_sub_step(t, t_stop, h_max, h_kink):
    """Return the next RK4 sub-step (s) of a piece.

    Up to the kink when one was found (h_kink > 0), else equal sub-steps of at
    most h_max to t_stop.
    """
    if h_kink > 0.0:
        return h_kink
    remaining = t_stop - t
    return remaining / max(1, int(math.ceil(remaining / h_max - 1e-9)))


@_inline
def _kink_inside(h, h_kink, n_start, n_end):
    """Return where the eq. 4 numerator changes sign inside a step of h (secant), or -1.

    -1 also when the step already ends at a kink (h_kink > 0) or the crossing
    lies within 1e-3 h of either end.
    """
    if h_kink <= 0.0 and n_start * n_end < 0.0:
        h_cross = h * n_start / (n_start - n_end)
        if 1e-3 * h < h_cross < (1.0 - 1e-3) * h:
            return h_cross
    return -1.0


@_inline
def _integrate_piece_voluntary(t, t_stop, s, p, deps, u_segment, a_v, fatigue):
    """:func:`_integrate_piece` with the voluntary population (same sub-steps, same kink rule)."""
    h_max = p[P_H_MAX]
    u_start = u_segment if not math.isnan(u_segment) else _u_at(t, s, p)
    n_start = _voluntary_numerator(u_start, s, p, deps, a_v)
    h_kink = -1.0
    while t < t_stop - TIME_TOL:
        h = _next_sub_step(t, t_stop, h_max, h_kink)
        k, f, e, kv, fv, ph = s[K_C], s[F_C], s[EPS_C], s[K_V], s[F_V], s[PHI]
        u_end = _rk4_voluntary(t, h, s, p, deps, u_segment, u_start, a_v, fatigue)
        n_end = _voluntary_numerator(u_end, s, p, deps, a_v)
        h_cross = _kink_inside(h, h_kink, n_start, n_end)
        if h_cross > 0.0:
            s[K_C], s[F_C], s[EPS_C], s[K_V], s[F_V], s[PHI] = k, f, e, kv, fv, ph
            h_kink = h_cross
            continue
        h_kink = -1.0
        t += h
        n_start = n_end
        u_start = u_end


@_inline
def _numerator(u, shape, s, p, deps, phi):
    """Eq. 4 numerator for the current state (its sign is S), given u and eps_c's shape."""
    f0 = p[P_F_M] * shape
    if phi != 1.0:
        f0 = phi * f0
    return eq.eps_c_numerator(deps, u, s[ALPHA], s[F_C], f0, p[P_K_S], p[P_L0])


@_inline
def _integrate_piece(t, t_stop, s, p, deps, u_segment, fatigue):
    """RK4 from t to t_stop over a piece with no command edge inside.

    Sub-steps are equal and at most h_max_s. The one remaining kink, where the
    eq. 4 numerator (hence S and |deps_c/dt|) changes sign at a state-dependent
    time, is located by a secant on the numerator and made a step boundary, so
    that RK4 keeps its order across it.
    """
    h_max = p[P_H_MAX]
    w = p[P_FL_WIDTH]
    # The command and eps_c's force-length shape at t: each step's end values are the next
    # step's start values (the same numbers, computed once).
    u_start = u_segment if not math.isnan(u_segment) else _u_at(t, s, p)
    shape_start = eq.force_length(s[EPS_C], w)
    n_start = _numerator(u_start, shape_start, s, p, deps, s[PHI])
    # A step that meets the kink is redone up to it (h_kink > 0). One RK4 call
    # site per variant of the step: each is inlined, and compiling them costs.
    h_kink = -1.0
    while t < t_stop - TIME_TOL:
        h = _next_sub_step(t, t_stop, h_max, h_kink)
        k, f, e, ph = s[K_C], s[F_C], s[EPS_C], s[PHI]
        if fatigue:
            u_end = _rk4_fatigue(t, h, s, p, deps, u_segment, u_start, shape_start)
        else:
            u_end = _rk4(t, h, s, p, deps, u_segment, u_start, shape_start)
        shape_end = eq.force_length(s[EPS_C], w)
        n_end = _numerator(u_end, shape_end, s, p, deps, s[PHI])
        h_cross = _kink_inside(h, h_kink, n_start, n_end)
        if h_cross > 0.0:
            s[K_C], s[F_C], s[EPS_C], s[PHI] = k, f, e, ph
            h_kink = h_cross
            continue
        h_kink = -1.0
        t += h
        n_start = n_end
        u_start = u_end
        shape_start = shape_end


@_inline
def fire_pulse(s, p):
    """Deliver the pulse due at s[T_NEXT]: the recruitment of its pw and intensity (eq. 1 / 6)."""
    s[ALPHA] = eq.recruitment(int(p[P_VARIANT]), s[PW], s[AMP], p[P_PW_MAX], p[P_I_MAX],
                              p[P_A_PW], p[P_A_I], p[P_B], p[P_C])


@_inline
def piece_end(t, s, p):
    """End of the piece that starts at t: the next command edge (inf if none)."""
    return _next_edge(t, s, p)


@_inline
def advance_piece(t, seg_end, s, p, deps):
    """Integrate one muscle from t to seg_end (no pulse, no command edge inside)."""
    u_segment = _u_at(0.5 * (t + seg_end), s, p) if p[P_VARIANT] == 0.0 else math.nan
    if s[VOL] > 0.0 or s[K_V] != 0.0 or s[F_V] != 0.0:
        alpha_fes = s[ALPHA] if s[T_NEXT] < math.inf else 0.0
        a_v = eq.voluntary_recruitment(s[VOL], alpha_fes)
        _integrate_piece_voluntary(t, seg_end, s, p, deps, u_segment, a_v,
                                   p[P_FATIGUE] != 0.0)
    else:
        _integrate_piece(t, seg_end, s, p, deps, u_segment, p[P_FATIGUE] != 0.0)


@_inline
def outputs(t_end, eps, s, p, o):
    """Command, total force (eq. 5) and fatigue at t_end into the output row o."""
    o[OUT_U] = _u_at(t_end, s, p)
    o[OUT_FORCE] = eq.total_force(s[F_C], eps, p[P_K_P], p[P_K_EP])
    o[OUT_FATIGUE] = s[PHI]


@_inline
def finite(s):
    """Whether the integrated states are finite."""
    return math.isfinite(s[K_C]) and math.isfinite(s[F_C]) and math.isfinite(s[EPS_C]) and \
        math.isfinite(s[PHI]) and math.isfinite(s[K_V]) and math.isfinite(s[F_V])


def initial(state_row: np.ndarray, table_row: np.ndarray, eps: float) -> None:
    """Relaxed: no force, no stiffness, rested (phi = 1).

    With F_c = 0 the series spring is slack, and a passive contractile element
    follows the whole muscle (eq. 4 with k_c = F_c = alpha = 0 gives
    L_c0 deps_c = L0 deps), so eps_c = eps L0 / L_c0.
    """
    state_row[EPS_C] = eps * table_row[P_L0] / table_row[P_L_C0]
    state_row[PHI] = 1.0


def rested_u(table_row: np.ndarray) -> float:
    """Command before any pulse (1/s): U_m."""
    return float(table_row[P_U_M])
