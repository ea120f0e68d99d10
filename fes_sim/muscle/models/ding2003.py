"""Ding 2003 force model (frequency-driven), its fatigue, and the Ding family's compiled advance.

Ding, Wexler, Binder-Macleod (2003), "Mathematical models for fatigue
minimization during functional electrical stimulation", J Electromyogr
Kinesiol 13(6):575-588. Equation numbers are the paper's (as pyomeca/cocofest
tags them). SI units: s, N, N/s.

Pulses at t_1 < t_2 < ...; for t after pulse n (eq. 1)::

    dCN/dt = (1/tau_c) sum_{i<=n} R_i exp(-(t - t_i)/tau_c) - CN/tau_c,
    R_1 = 1,  R_i = 1 + (R0 - 1) exp(-(t_i - t_{i-1})/tau_c),  R0 = Km + r0_km
    dF/dt = A CN/(Km + CN) - F/(tau1 + tau2 CN/(Km + CN))                 (eq. 2)

Fatigue (eq. 5, 11, 9): A, Km and tau1 relax to their rested values with
tau_fat and drift in proportion to the force F.

The pulse sum is not truncated, nor summed term by term: S(t) = sum_i R_i
exp(-(t - t_i)/tau_c) is a state. Between pulses dS/dt = -S/tau_c, at a pulse
S jumps by R_i (Hmed 2018: lambda_i R_i), and eq. 1 reads dCN/dt = (S - CN)/tau_c.
From (S0, CN0) at t0, with x = (t - t0)/tau_c, both have the closed form
``S = S0 e^-x``, ``CN = (CN0 + S0 x) e^-x`` (substitute: d/dt of the second is
(S - CN)/tau_c). This is eq. 1 with every term kept, exact up to rounding; a
truncated sum would drop terms. F (and A, Km, tau1 with fatigue) is integrated
by RK4 in equal sub-steps <= h_max_s between pulses, CN taken exactly at each
stage time.

R_i is evaluated with Km at the pulse time t_i (the enhancement a pulse brings
is set when it arrives); without fatigue Km = Km_rest.

Voluntary drive (ours). The activation a (state column VOL, from EMG:
fes_sim.muscle.emg) acts through the model's activation x = CN/(Km + CN),
the fraction of the force-generating sites eq. 2 sees bound: will activates
the share a of the sites stimulation leaves, so each occurrence of x in
eq. 2 (A's factor g x for Ding 2007) becomes x + a (1 - x)
(:func:`force_rate_voluntary`), saturating at 1. Without stimulation a
constant a gives F -> A a (tau1 + tau2 a); a = 1 the tetanic A (tau1 + tau2).
With a = 0 the step is the stimulation-only one, unchanged.
"""

from dataclasses import dataclass
import math
from typing import ClassVar

from numba import njit
import numpy as np

from fes_sim.muscle import layout
from fes_sim.muscle.family import FamilyParams
from fes_sim.muscle.layout import (A, ALPHA, CN, F_C, G, KM, OUT_FATIGUE, OUT_FORCE, OUT_U,
                                   P_A_REST, P_ALPHA_A, P_ALPHA_KM, P_ALPHA_TAU1, P_FATIGUE,
                                   P_H_MAX, P_KM_REST, P_R0_KM, P_TAU1_REST, P_TAU2, P_TAU_C,
                                   P_TAU_FAT, S_SUM, T_LAST, T_PREV, TAU1, VOL)

_jit = njit(cache=True, nogil=True)
_inline = njit(cache=True, nogil=True, inline='always')

TIME_TOL = 1e-12   # s, same instant (as the kernel's)

# Own states published with their units (name, unit, state column).
STATES = (('c_n', '1', CN), ('s', '1', S_SUM), ('f', 'N', F_C), ('a', 'N/s', A),
          ('km', '1', KM), ('tau1', 's', TAU1))

# Ding columns of the parameter table, from layout.P_BASE on (unused ones are 0).
DING_COLUMNS = ('tau_c', 'r0_km', 'a_rest', 'km_rest', 'tau1_rest', 'tau2', 'tau_fat',
                'alpha_a', 'alpha_km', 'alpha_tau1', 'pd0', 'pdt', 'a_r', 'b_s', 'i_s', 'c_r')
assert layout.P_BASE + DING_COLUMNS.index('c_r') == layout.P_C_R


@dataclass(frozen=True)
class DingParams(FamilyParams):
    """What the three Ding-form families share (eq. 1, 2 and the fatigue eq. 5, 9, 11)."""

    tau_c: float = 0.020           # s, CN time constant [Ding 2003]
    r0_km: float = 1.04            # 1, R0 = Km + r0_km [Ding 2003]
    km_rest: float = 0.103         # 1, CN sensitivity of the cross-bridges at rest [Ding 2003]
    tau1_rest: float = 0.050957    # s, force decline time constant at rest [Ding 2003]
    tau2: float = 0.060            # s, force decline due to cross-bridges [cocofest's "close
    #                                value" of Ding 2003; unconfirmed]
    tau_fat: float = 127.0         # s, recovery time constant of A, Km, tau1 [Ding 2003]
    alpha_a: float = -0.4          # 1/s^2, fatigue coefficient of A [Ding 2003: -4.0e-7
    #                                ms^-2; cocofest writes -4.0 * 10e-2]
    alpha_km: float = 1.9e-5       # 1/(s N), fatigue coefficient of Km [Ding 2003 as cocofest
    #                                reads it, 1.9e-8 ms^-1 N^-1; sources differ by 1000x,
    #                                docs/models.md]
    alpha_tau1: float = 2.1e-5     # 1/N, fatigue coefficient of tau1 [Ding 2003]

    DING_RULES: ClassVar[dict[str, tuple[str, str]]] = {
        'tau_c': ('s', '>0'), 'r0_km': ('1', '>=0'), 'km_rest': ('1', '>0'),
        'tau1_rest': ('s', '>0'), 'tau2': ('s', '>=0'), 'tau_fat': ('s', '>0'),
        'alpha_a': ('1/s^2', '<=0'), 'alpha_km': ('1/(s N)', '>=0'),
        'alpha_tau1': ('1/N', '>=0')}

    def a_at_rest(self) -> float:
        """A's rested value (N/s)."""
        raise NotImplementedError

    def family_columns(self) -> list[float]:
        values = {name: float(getattr(self, name, 0.0)) for name in DING_COLUMNS}
        values['a_rest'] = self.a_at_rest()
        return [values[name] for name in DING_COLUMNS]


@dataclass(frozen=True)
class Ding2003Params(DingParams):
    """Ding 2003 (frequency): the values fitted on able-bodied quadriceps."""

    FAMILY: ClassVar[layout.Family] = layout.Family.DING2003

    a_rest: float = 3009.0         # N/s, force scaling factor at rest [Ding 2003]

    RULES: ClassVar[dict[str, tuple[str, str]]] = {**DingParams.DING_RULES,
                                                   'a_rest': ('N/s', '>0')}

    def a_at_rest(self) -> float:
        return self.a_rest


# --- Equations ---------------------------------------------------------------------

@_jit
def pulse_enhancement(interval: float, km: float, r0_km: float, tau_c: float) -> float:
    """Eq. 1, R_i = 1 + (R0 - 1) exp(-(t_i - t_{i-1})/tau_c), R0 = Km + r0_km (1).

    interval (s): time since the previous pulse; inf for the first (R_1 = 1).
    """
    return 1.0 + (km + r0_km - 1.0) * math.exp(-interval / tau_c)


@_jit
def cn_rate(cn: float, pulse_sum: float, tau_c: float) -> float:
    """Eq. 1: dCN/dt = (1/tau_c) sum_i R_i exp(-(t - t_i)/tau_c) - CN/tau_c (1/s).

    pulse_sum: the sum S (each term scaled by lambda_i in Hmed 2018).
    """
    return pulse_sum / tau_c - cn / tau_c


@_jit
def cn_between_pulses(cn0: float, s0: float, x: float) -> tuple[float, float]:
    """Solve eq. 1 between pulses: (CN, S) at x = (t - t0)/tau_c from (CN0, S0), closed form."""
    decay = math.exp(-x)
    return (cn0 + s0 * x) * decay, s0 * decay


@_jit
def force_rate(cn: float, f: float, a: float, km: float, tau1: float, tau2: float) -> float:
    """Eq. 2: dF/dt = A CN/(Km + CN) - F/(tau1 + tau2 CN/(Km + CN)) (N/s)."""
    bound = cn / (km + cn)
    return a * bound - f / (tau1 + tau2 * bound)


@_jit
def force_rate_voluntary(cn: float, f: float, a: float, g: float, km: float, tau1: float,
                         tau2: float, activation: float) -> float:
    """Eq. 2 with voluntary activation (module docstring): dF/dt (N/s).

    A x_A - F/(tau1 + tau2 x_tau), x_A = g x + a (1 - g x), x_tau = x + a (1 - x),
    x = CN/(Km + CN); g: Ding 2007's pulse-width factor (1 otherwise).
    """
    bound = cn / (km + cn)
    x_a = g * bound
    x_a = x_a + activation * (1.0 - x_a)
    x_tau = bound + activation * (1.0 - bound)
    return a * x_a - f / (tau1 + tau2 * x_tau)


@_jit
def a_rate(a: float, f: float, a_rest: float, tau_fat: float, alpha_a: float) -> float:
    """Eq. 5: dA/dt = -(A - A_rest)/tau_fat + alpha_A F (N/s^2)."""
    return -(a - a_rest) / tau_fat + alpha_a * f


@_jit
def tau1_rate(tau1: float, f: float, tau1_rest: float, tau_fat: float,
              alpha_tau1: float) -> float:
    """Eq. 9: dtau1/dt = -(tau1 - tau1_rest)/tau_fat + alpha_tau1 F (1)."""
    return -(tau1 - tau1_rest) / tau_fat + alpha_tau1 * f


@_jit
def km_rate(km: float, f: float, km_rest: float, tau_fat: float, alpha_km: float) -> float:
    """Eq. 11: dKm/dt = -(Km - Km_rest)/tau_fat + alpha_Km F (1/s)."""
    return -(km - km_rest) / tau_fat + alpha_km * f


@_jit
def tetanic_force_ratio(a: float, tau1: float, a_rest: float, tau1_rest: float,
                        tau2: float) -> float:
    """Return the fatigue output: A (tau1 + tau2) over its rested value (1 = rested).

    A (tau1 + tau2) is the force eq. 2 tends to as CN grows: the fraction of
    the rested maximal force the muscle can still produce.
    """
    return a * (tau1 + tau2) / (a_rest * (tau1_rest + tau2))


# --- Compiled advance of one muscle (inlined into fes_sim.muscle.kernel.step) -----------

@_inline
def deliver(s, p, lam, g, alpha):
    """Deliver the pulse at s[T_LAST] (the previous one at s[T_PREV]): S jumps by lam R_i.

    lam: its term's scale (1; Hmed 2018's lambda_i); g: the factor it sets on A
    until the next pulse (1; Ding 2007's pulse-width factor); alpha: the
    published recruitment-like signal.
    """
    r = pulse_enhancement(s[T_LAST] - s[T_PREV], s[KM], p[P_R0_KM], p[P_TAU_C])
    s[S_SUM] += lam * r
    s[G] = g
    s[ALPHA] = alpha


@_inline
def fire_pulse(s, p):
    """Deliver a Ding 2003 pulse: every pulse counts alike."""
    deliver(s, p, 1.0, 1.0, 0.0)


@_inline
def _fatigue_rates(c, f, a, km, tau1, g, tau2, vol, rest, fat):
    """Return dF/dt, dA/dt, dKm/dt, dtau1/dt with the voluntary activation in eq. 2.

    rest: (A, Km, tau1) at rest; fat: (tau_fat, alpha_A, alpha_Km, alpha_tau1).
    """
    return (force_rate_voluntary(c, f, a, g, km, tau1, tau2, vol),
            a_rate(a, f, rest[0], fat[0], fat[1]),
            km_rate(km, f, rest[1], fat[0], fat[2]),
            tau1_rate(tau1, f, rest[2], fat[0], fat[3]))


@_inline
def _piece_start(t, t_stop, s, p):
    """Return what both advances start a piece with.

    Its span (s), tau_c (s), the number n of equal RK4 sub-steps of at most
    h_max_s and their length h (s), CN and the pulse sum at t, tau2 (s) and the
    recruitment factor g.
    """
    span = t_stop - t
    n = max(1, int(math.ceil(span / p[P_H_MAX] - 1e-9)))
    return span, p[P_TAU_C], n, span / n, s[CN], s[S_SUM], p[P_TAU2], s[G]


@_inline
def _advance_voluntary(t, t_stop, s, p, fatigue):
    """Run :func:`advance_piece` with the voluntary activation s[VOL] in eq. 2.

    Eq. 2 is :func:`force_rate_voluntary`; A, Km, tau1 are integrated with fatigue.
    """
    span, tau_c, n, h, cn0, s0, tau2, g = _piece_start(t, t_stop, s, p)
    vol = s[VOL]
    f, a, km, tau1 = s[F_C], s[A], s[KM], s[TAU1]
    rest = (p[P_A_REST], p[P_KM_REST], p[P_TAU1_REST])
    fat = (p[P_TAU_FAT], p[P_ALPHA_A], p[P_ALPHA_KM], p[P_ALPHA_TAU1])
    c1 = cn0
    for k in range(n):
        c2, _ = cn_between_pulses(cn0, s0, (k + 0.5) * h / tau_c)
        c4, _ = cn_between_pulses(cn0, s0, (k + 1.0) * h / tau_c)
        if not fatigue:
            d1 = force_rate_voluntary(c1, f, a, g, km, tau1, tau2, vol)
            d2 = force_rate_voluntary(c2, f + 0.5 * h * d1, a, g, km, tau1, tau2, vol)
            d3 = force_rate_voluntary(c2, f + 0.5 * h * d2, a, g, km, tau1, tau2, vol)
            d4 = force_rate_voluntary(c4, f + h * d3, a, g, km, tau1, tau2, vol)
            f = f + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
            c1 = c4
            continue
        f1, a1, k1, t1 = _fatigue_rates(c1, f, a, km, tau1, g, tau2, vol, rest, fat)
        f2, a2, k2, t2 = _fatigue_rates(c2, f + 0.5 * h * f1, a + 0.5 * h * a1,
                                        km + 0.5 * h * k1, tau1 + 0.5 * h * t1, g, tau2, vol,
                                        rest, fat)
        f3, a3, k3, t3 = _fatigue_rates(c2, f + 0.5 * h * f2, a + 0.5 * h * a2,
                                        km + 0.5 * h * k2, tau1 + 0.5 * h * t2, g, tau2, vol,
                                        rest, fat)
        f4, a4, k4, t4 = _fatigue_rates(c4, f + h * f3, a + h * a3, km + h * k3, tau1 + h * t3,
                                        g, tau2, vol, rest, fat)
        f = f + h / 6.0 * (f1 + 2.0 * f2 + 2.0 * f3 + f4)
        a = a + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        km = km + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        tau1 = tau1 + h / 6.0 * (t1 + 2.0 * t2 + 2.0 * t3 + t4)
        c1 = c4
    if fatigue:
        s[A], s[KM], s[TAU1] = a, km, tau1
    s[F_C] = f
    s[CN], s[S_SUM] = cn_between_pulses(cn0, s0, span / tau_c)


@_inline
def advance_piece(t, t_stop, s, p):
    """Integrate one Ding-family muscle from t to t_stop (no pulse inside)."""
    if s[VOL] > 0.0:
        _advance_voluntary(t, t_stop, s, p, p[P_FATIGUE] != 0.0)
        return
    span, tau_c, n, h, cn0, s0, tau2, g = _piece_start(t, t_stop, s, p)
    f, a, km, tau1 = s[F_C], s[A], s[KM], s[TAU1]
    c1 = cn0
    if p[P_FATIGUE] == 0.0:
        a_eff = a * g
        for k in range(n):
            c2, _ = cn_between_pulses(cn0, s0, (k + 0.5) * h / tau_c)
            c4, _ = cn_between_pulses(cn0, s0, (k + 1.0) * h / tau_c)
            d1 = force_rate(c1, f, a_eff, km, tau1, tau2)
            d2 = force_rate(c2, f + 0.5 * h * d1, a_eff, km, tau1, tau2)
            d3 = force_rate(c2, f + 0.5 * h * d2, a_eff, km, tau1, tau2)
            d4 = force_rate(c4, f + h * d3, a_eff, km, tau1, tau2)
            f = f + h / 6.0 * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
            c1 = c4
    else:
        a_rest, km_rest, tau1_rest = p[P_A_REST], p[P_KM_REST], p[P_TAU1_REST]
        tau_fat, al_a, al_km, al_t1 = p[P_TAU_FAT], p[P_ALPHA_A], p[P_ALPHA_KM], p[P_ALPHA_TAU1]
        for k in range(n):
            c2, _ = cn_between_pulses(cn0, s0, (k + 0.5) * h / tau_c)
            c4, _ = cn_between_pulses(cn0, s0, (k + 1.0) * h / tau_c)
            f1 = force_rate(c1, f, a * g, km, tau1, tau2)
            a1 = a_rate(a, f, a_rest, tau_fat, al_a)
            k1 = km_rate(km, f, km_rest, tau_fat, al_km)
            t1 = tau1_rate(tau1, f, tau1_rest, tau_fat, al_t1)
            fb, ab, kb, tb = f + 0.5 * h * f1, a + 0.5 * h * a1, km + 0.5 * h * k1, \
                tau1 + 0.5 * h * t1
            f2 = force_rate(c2, fb, ab * g, kb, tb, tau2)
            a2 = a_rate(ab, fb, a_rest, tau_fat, al_a)
            k2 = km_rate(kb, fb, km_rest, tau_fat, al_km)
            t2 = tau1_rate(tb, fb, tau1_rest, tau_fat, al_t1)
            fb, ab, kb, tb = f + 0.5 * h * f2, a + 0.5 * h * a2, km + 0.5 * h * k2, \
                tau1 + 0.5 * h * t2
            f3 = force_rate(c2, fb, ab * g, kb, tb, tau2)
            a3 = a_rate(ab, fb, a_rest, tau_fat, al_a)
            k3 = km_rate(kb, fb, km_rest, tau_fat, al_km)
            t3 = tau1_rate(tb, fb, tau1_rest, tau_fat, al_t1)
            fb, ab, kb, tb = f + h * f3, a + h * a3, km + h * k3, tau1 + h * t3
            f4 = force_rate(c4, fb, ab * g, kb, tb, tau2)
            a4 = a_rate(ab, fb, a_rest, tau_fat, al_a)
            k4 = km_rate(kb, fb, km_rest, tau_fat, al_km)
            t4 = tau1_rate(tb, fb, tau1_rest, tau_fat, al_t1)
            f = f + h / 6.0 * (f1 + 2.0 * f2 + 2.0 * f3 + f4)
            a = a + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            km = km + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            tau1 = tau1 + h / 6.0 * (t1 + 2.0 * t2 + 2.0 * t3 + t4)
            c1 = c4
        s[A], s[KM], s[TAU1] = a, km, tau1
    s[F_C] = f
    s[CN], s[S_SUM] = cn_between_pulses(cn0, s0, span / tau_c)


@_inline
def outputs(s, p, o):
    """Command (none: 0), total force F and fatigue into the output row o."""
    o[OUT_U] = 0.0
    o[OUT_FORCE] = s[F_C]
    if p[P_FATIGUE] == 0.0:
        o[OUT_FATIGUE] = 1.0
    else:
        o[OUT_FATIGUE] = tetanic_force_ratio(s[A], s[TAU1], p[P_A_REST], p[P_TAU1_REST],
                                             p[P_TAU2])


@_inline
def finite(s):
    """Whether the integrated states are finite."""
    return math.isfinite(s[F_C]) and math.isfinite(s[CN]) and math.isfinite(s[S_SUM]) and \
        math.isfinite(s[A]) and math.isfinite(s[KM]) and math.isfinite(s[TAU1])


def initial(state_row: np.ndarray, table_row: np.ndarray, eps: float) -> None:
    """At rest: no CN, no force, A, Km, tau1 at their rested values."""
    state_row[A] = table_row[P_A_REST]
    state_row[KM] = table_row[P_KM_REST]
    state_row[TAU1] = table_row[P_TAU1_REST]
    state_row[G] = 1.0
