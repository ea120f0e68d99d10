"""The DEMAR skeletal muscle model, one function per equation of the seed paper.

Eckert, Hayashibe, Guiraud, Wieber, Fraisse (2009), "Simulating the human motion
under Functional Electrical Stimulation using the HuMAnS toolbox" (HAL
lirmm-00342335), after El Makssoud et al. Equation numbers are the seed's.

Every function takes and returns plain floats and uses only :mod:`math`. They
are numba-compiled so that the fast step (:mod:`fes_sim.muscle.kernel`) and the
scipy reference (:mod:`fes_sim.muscle.reference`) evaluate the very same
equations; ``f.py_func`` is the interpreted original.

Units (SI): stiffness N/m, force N, length m, time s, command u 1/s, pulse width
s, intensity A. Strains ``eps`` (whole muscle, relative to L0) and ``eps_c``
(contractile element, relative to L_c0) are dimensionless.
"""

import math

from numba import njit

# Compiled on first call and cached on disk; fastmath stays off so compiled and
# interpreted evaluation round alike.
_jit = njit(cache=True, nogil=True)

# Relaxed denominators of eq. 4 below this fraction of k_s * L_c0 are clamped.
# Chosen by us: the clamp never acts for Table 1 muscles in their physiological
# range (F_c < k_s L_c0 = 820 N for the quadriceps), it only keeps eq. 4 finite.
DENOMINATOR_FLOOR = 1e-3


@_jit
def recruitment_original(pulse_width: float, pw_max: float) -> float:
    """Eq. 1: recruitment alpha (0..1) from pulse width alone (s, s).

    alpha = 1/2 + 1/2 tanh(5 (pw/pw_max - 1/2)) / tanh(5/2); exactly 0 at pw = 0
    and 1 at pw = pw_max.
    """
    x = pulse_width / pw_max
    alpha = 0.5 + 0.5 * math.tanh(5.0 * (x - 0.5)) / math.tanh(2.5)
    return min(max(alpha, 0.0), 1.0)


@_jit
def recruitment_new(pulse_width: float, intensity: float, pw_max: float, i_max: float,
                    a_pw: float, a_i: float, b: float, c: float) -> float:
    """Eq. 6: recruitment alpha (0..1) from pulse width (s) and intensity (A).

    alpha = d (tanh(R - c) + tanh(c)),
    R = b (1 + a_pw pw/pw_max) (1 + a_i i/i_max) (q/q_max).

    Our reading (the seed gives no definition of q): q = pw * i is the charge per
    pulse (C) and q_max = pw_max * i_max. Then R = 0, hence alpha = 0, whenever
    pw = 0 or i = 0, as the seed states; each cross section is a sigmoid of a
    quadratic in pw (or i); a_pw != a_i gives the partial decoupling of the two
    inputs. d normalises alpha(pw_max, i_max) = 1.
    """
    x = pulse_width / pw_max
    y = intensity / i_max
    r = b * (1.0 + a_pw * x) * (1.0 + a_i * y) * x * y
    if r <= 0.0:
        return 0.0
    r_max = b * (1.0 + a_pw) * (1.0 + a_i)
    d = 1.0 / (math.tanh(r_max - c) + math.tanh(c))
    alpha = d * (math.tanh(r - c) + math.tanh(c))
    return min(max(alpha, 0.0), 1.0)


@_jit
def force_length(eps_c: float, width: float) -> float:
    """Eq. 2 shape factor exp(-(eps_c/width)^2); k0 = k_m * it, F0 = F_m * it."""
    z = eps_c / width
    return math.exp(-z * z)


@_jit
def eps_c_numerator(deps: float, u: float, alpha: float, f_c: float, f0: float, k_s: float,
                    l0: float) -> float:
    """Eq. 4 numerator k_s L0 deps/dt + F_c |u| - alpha F0 |u|_+ (N/s); its sign is S."""
    return k_s * l0 * deps + f_c * abs(u) - alpha * f0 * max(u, 0.0)


@_jit
def eps_c_rate(deps: float, u: float, alpha: float, k_c: float, f_c: float, f0: float,
               k_s: float, l0: float, l_c0: float) -> float:
    """Eq. 4: contractile strain rate deps_c/dt (1/s).

    deps_c/dt = (k_s L0 deps/dt + F_c |u| - alpha F0 |u|_+) / (k_s L_c0 + k_c L_c0 - S F_c),
    S = sign(deps_c/dt).

    S is implicit. The denominator D_S = (k_s + k_c) L_c0 - S F_c; the root with
    S = sign(numerator) is self-consistent whenever D_S > 0, and the root with
    the other sign never is (it would need D_-S < 0, i.e. (k_s + k_c) L_c0 <
    -|F_c|, impossible for k_s, k_c >= 0). So S = sign(numerator), and D_S is
    clamped to at least DENOMINATOR_FLOOR * k_s * L_c0 for the one case with no
    consistent root (F_c beyond (k_s + k_c) L_c0).
    """
    numerator = eps_c_numerator(deps, u, alpha, f_c, f0, k_s, l0)
    if numerator == 0.0:
        return 0.0
    sign = 1.0 if numerator > 0.0 else -1.0
    denominator = max((k_s + k_c) * l_c0 - sign * f_c, DENOMINATOR_FLOOR * k_s * l_c0)
    return numerator / denominator


@_jit
def stiffness_rate(u: float, deps_c: float, alpha: float, k_c: float, k0: float) -> float:
    """Eq. 3, first line: dk_c/dt = -(|u| + |deps_c/dt|) k_c + alpha k0 |u|_+ (N/m/s)."""
    return -(abs(u) + abs(deps_c)) * k_c + alpha * k0 * max(u, 0.0)


@_jit
def contractile_force_rate(u: float, deps_c: float, alpha: float, k_c: float, f_c: float,
                           f0: float, l_c0: float) -> float:
    """Eq. 3, second line: dF_c/dt of the contractile element (N/s).

    -(|u| + |deps_c/dt|) F_c + alpha F0 |u|_+ + k_c L_c0 deps_c/dt.
    """
    return -(abs(u) + abs(deps_c)) * f_c + alpha * f0 * max(u, 0.0) + k_c * l_c0 * deps_c


@_jit
def series_force_rate(deps: float, deps_c: float, k_s: float, l0: float, l_c0: float) -> float:
    """Eq. 3, third line: dF_c/dt = k_s (L0 deps/dt - L_c0 deps_c/dt) (N/s), series spring."""
    return k_s * (l0 * deps - l_c0 * deps_c)


@_jit
def total_force(f_c: float, eps: float, k_p: float, k_ep: float) -> float:
    """Eq. 5: F = F_c + k_p/k_ep (exp(k_ep eps) - 1) (N); k_p = 0 in Table 1."""
    if k_p == 0.0:
        return f_c
    return f_c + k_p / k_ep * (math.exp(k_ep * eps) - 1.0)


@_jit
def smoothstep(x: float) -> float:
    """C1 step: 0 for x <= 0, 3x^2 - 2x^3 on (0, 1), 1 for x >= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


@_jit
def command_original(tau: float, u_p: float, u_m: float, t_c: float, t_tr: float) -> float:
    """Original three-phase command u (1/s) at time tau (s) after the latest pulse.

    Seed figure 2: contraction phase (u = U_p) for t_c after each pulse, then a
    transition phase (u = 0: the chemical state neither builds nor relaxes) for
    t_tr, then relaxation (u = U_m < 0) until the next pulse. Before any pulse
    (tau < 0 means "no pulse yet") u = U_m. The phase edges are discontinuities.
    """
    if tau < 0.0:
        return u_m
    if tau < t_c:
        return u_p
    if tau < t_c + t_tr:
        return 0.0
    return u_m


@_jit
def pulse_activation(tau: float, t_c: float, t_tr: float, t_rise: float) -> float:
    """Continuous activation bump (0..1) of one pulse, tau (s) after it.

    Rises smoothly to 1 over t_rise, holds until t_c, falls smoothly to 0 over the
    transition t_tr. Compact support [0, t_c + t_tr], so it is causal and its
    edges are exact sub-step split points.
    """
    if tau < 0.0:
        return 0.0
    return smoothstep(tau / t_rise) * (1.0 - smoothstep((tau - t_c) / t_tr))


@_jit
def command_new(tau_last: float, tau_prev: float, u_p: float, u_m: float, t_c: float,
                t_tr: float, t_rise: float) -> float:
    """Return the new continuous command u (1/s) (seed figure 4) from the two latest pulses.

    u = U_m + (U_p - U_m) * a, with a = 1 - (1 - a_last)(1 - a_prev) combining the
    activation bumps of the latest and the previous pulse (tau_* < 0: no such
    pulse). The same three phases as the original (contraction, transition,
    relaxation) but |u| is continuous, which is what the seed changed. Combining
    two bumps keeps u continuous when a pulse arrives before the previous bump
    has ended (trains above 1 / (t_c + t_tr)).
    """
    a_last = pulse_activation(tau_last, t_c, t_tr, t_rise)
    a_prev = pulse_activation(tau_prev, t_c, t_tr, t_rise)
    a = 1.0 - (1.0 - a_last) * (1.0 - a_prev)
    return u_m + (u_p - u_m) * a


@_jit
def command(variant: int, tau_last: float, tau_prev: float, u_p: float, u_m: float,
            t_c: float, t_tr: float, t_rise: float) -> float:
    """Command u (1/s) of a variant (0 = original, 1 = new), tau_* (s) after the pulses."""
    if variant == 0:
        return command_original(tau_last, u_p, u_m, t_c, t_tr)
    return command_new(tau_last, tau_prev, u_p, u_m, t_c, t_tr, t_rise)


@_jit
def recruitment(variant: int, pulse_width: float, intensity: float, pw_max: float,
                i_max: float, a_pw: float, a_i: float, b: float, c: float) -> float:
    """Recruitment alpha of a variant: eq. 1 (original) or eq. 6 (new)."""
    if variant == 0:
        return recruitment_original(pulse_width, pw_max)
    return recruitment_new(pulse_width, intensity, pw_max, i_max, a_pw, a_i, b, c)


@_jit
def demar_rhs(u: float, alpha: float, deps: float, k_c: float, f_c: float, eps_c: float,
              k_m: float, f_m: float, k_s: float, l0: float, l_c0: float,
              fl_width: float) -> tuple[float, float, float]:
    """Eq. 2-4 right-hand side: (dk_c/dt N/m/s, dF_c/dt N/s, deps_c/dt 1/s).

    dF_c/dt is taken from the series spring (eq. 3, third line): eq. 4 makes it
    equal to the second line, and this form keeps F_c - k_s (L0 eps - L_c0 eps_c)
    invariant under any Runge-Kutta step.
    """
    return demar_rhs_shaped(u, alpha, deps, k_c, f_c, force_length(eps_c, fl_width), k_m, f_m,
                            k_s, l0, l_c0)


@_jit
def demar_rhs_shaped(u: float, alpha: float, deps: float, k_c: float, f_c: float, shape: float,
                     k_m: float, f_m: float, k_s: float, l0: float,
                     l_c0: float) -> tuple[float, float, float]:
    """:func:`demar_rhs` with the force-length shape of eps_c given (:func:`force_length`)."""
    k0 = k_m * shape
    f0 = f_m * shape
    deps_c = eps_c_rate(deps, u, alpha, k_c, f_c, f0, k_s, l0, l_c0)
    return (stiffness_rate(u, deps_c, alpha, k_c, k0),
            series_force_rate(deps, deps_c, k_s, l0, l_c0),
            deps_c)


# --- Voluntary drive (ours, after the seed's stated next step: EMG as the input) -----------
#
# The motor units recruited by will fire asynchronously, so their contraction is
# fused: they form a second population of the contractile element, recruited in
# the fraction a_v and driven by the constant contraction command U_p, beside
# the FES population (recruitment alpha, pulse-locked command u). Both share
# eps_c, hence the series spring; k_c and F_c are the totals, k_v and F_v the
# voluntary population's share. Summing eq. 3's second line over the two
# populations and equating it to the third gives eq. 4 with the totals in the
# denominator and each population's terms in the numerator.


@_jit
def voluntary_recruitment(activation: float, alpha_fes: float) -> float:
    """Fraction of the motor units recruited by will, a (1 - alpha_fes) (1).

    Will recruits the share a of the units that stimulation leaves; together
    they recruit 1 - (1 - alpha_fes)(1 - a) <= 1. A unit both would recruit
    follows the stimulator (its voluntary action potentials collide
    antidromically with the evoked ones), so it is counted as stimulated.
    """
    return activation * (1.0 - alpha_fes)


@_jit
def voluntary_numerator(deps: float, u: float, alpha: float, a_v: float, u_v: float,
                        f_c: float, f_v: float, f0: float, k_s: float, l0: float) -> float:
    """Eq. 4 numerator with both populations (N/s); its sign is S.

    k_s L0 deps/dt + F_f |u| - alpha F0 |u|_+ + F_v U_v - a_v F0 U_v, F_f = F_c - F_v.
    """
    return (k_s * l0 * deps + (f_c - f_v) * abs(u) - alpha * f0 * max(u, 0.0)
            + f_v * u_v - a_v * f0 * u_v)


@_jit
def demar_voluntary_rhs(u: float, alpha: float, a_v: float, u_v: float, deps: float,
                        k_c: float, f_c: float, k_v: float, f_v: float, shape: float,
                        k_m: float, f_m: float, k_s: float, l0: float, l_c0: float
                        ) -> tuple[float, float, float, float, float]:
    """Eq. 2-4 with a voluntary population: (dk_c, dF_c, deps_c, dk_v, dF_v)/dt.

    u, alpha: the stimulated population's command (1/s) and recruitment; a_v,
    u_v: the voluntary one's (:func:`voluntary_recruitment`, U_p). k_c, F_c
    totals, k_v, F_v the voluntary share (N/m, N); shape: eps_c's force-length
    factor. The denominator and its sign rule are :func:`eps_c_rate`'s.
    """
    k0 = k_m * shape
    f0 = f_m * shape
    numerator = voluntary_numerator(deps, u, alpha, a_v, u_v, f_c, f_v, f0, k_s, l0)
    if numerator == 0.0:
        deps_c = 0.0
    else:
        sign = 1.0 if numerator > 0.0 else -1.0
        denominator = max((k_s + k_c) * l_c0 - sign * f_c, DENOMINATOR_FLOOR * k_s * l_c0)
        deps_c = numerator / denominator
    dk_v = stiffness_rate(u_v, deps_c, a_v, k_v, k0)
    return (stiffness_rate(u, deps_c, alpha, k_c - k_v, k0) + dk_v,
            series_force_rate(deps, deps_c, k_s, l0, l_c0),
            deps_c,
            dk_v,
            contractile_force_rate(u_v, deps_c, a_v, k_v, f_v, f0, l_c0))
