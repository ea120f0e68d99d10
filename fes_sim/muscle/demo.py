"""Isometric muscle demo data: twitch, unfused and fused tetanus of both DEMAR variants.

Runs the compiled muscle step on an isometric quadriceps (eps = 0, full
recruitment), and evaluates the command u(t) after two pulses and the two
recruitment functions; ``fes-sim demo`` draws them
(:func:`fes_sim.cli.figures.muscle_demo_figure`).
"""

from typing import Sequence

import numpy as np

from fes_sim.muscle import equations as eq
from fes_sim.muscle.model import MuscleSet
from fes_sim.muscle.params import muscle_params, Variant

DT = 1e-3            # s
DURATION = 1.0       # s
# (label, frequency Hz, pulses or None for a continuous train)
PROTOCOLS = (('twitch', 10.0, 1), ('10 Hz (unfused)', 10.0, None),
             ('25 Hz (fusion)', 25.0, None), ('50 Hz (fused)', 50.0, None))
# The pulses of the command curve (s).
COMMAND_PULSES_S = (0.0, 0.05)
# Intensities of the eq. 6 recruitment curves (A).
RECRUITMENT_INTENSITIES_A = (0.03, 0.05, 0.07, 0.1)


def isometric_run(variant: Variant, frequency: float, n_pulses: 'int | None') -> dict:
    """Signals (arrays over time) of one isometric quadriceps protocol."""
    p = muscle_params('quadriceps', variant)
    muscles = MuscleSet(['quadriceps'], [p])
    muscles.set_stimulation(['quadriceps'], [p.pw_max_s], [p.i_max_a], [frequency])
    n = int(round(DURATION / DT))
    stop = None if n_pulses is None else int(np.ceil((n_pulses - 0.5) / frequency / DT))
    out = {key: np.empty(n) for key in ('t', 'u', 'k_c', 'f_c', 'eps_c')}
    zero = np.zeros(1)
    for k in range(n):
        if k == stop:
            muscles.set_stimulation(['quadriceps'], [0.0], [0.0], [0.0])
        muscles.step(k * DT, DT, zero, zero)
        out['t'][k] = (k + 1) * DT
        out['u'][k] = muscles.u[0]
        out['k_c'][k] = muscles.k_c[0]
        out['f_c'][k] = muscles.f_c[0]
        out['eps_c'][k] = muscles.eps_c[0]
    return out


def isometric_runs() -> dict:
    """(variant, protocol label) -> :func:`isometric_run` of every variant and protocol."""
    return {(v, label): isometric_run(v, f, n) for v in Variant for label, f, n in PROTOCOLS}


def command_curve(variant: Variant, t_s: Sequence[float]) -> list[float]:
    """Return the command u (1/s) of the quadriceps at the times ``t_s`` (s) after the pulses."""
    p = muscle_params('quadriceps', variant)
    pulses = np.array(COMMAND_PULSES_S)
    u = []
    for t in t_s:
        fired = pulses[pulses <= t]
        last = t - fired[-1] if fired.size else -1.0
        prev = t - fired[-2] if fired.size > 1 else -1.0
        u.append(eq.command(int(variant), last, prev, p.u_p, p.u_m, p.t_c, p.t_tr, p.t_rise))
    return u


def recruitment_curves(n: int = 200) -> tuple[np.ndarray, list[float], dict[float, list[float]]]:
    """Recruitment alpha (1) of the new-variant quadriceps over ``n`` pulse widths.

    Returns the pulse widths (s, 0 to pw_max), eq. 1's alpha (pulse width
    only) and intensity (A, RECRUITMENT_INTENSITIES_A) -> eq. 6's alpha.
    """
    p = muscle_params('quadriceps', Variant.NEW)
    pw = np.linspace(0.0, p.pw_max_s, n)
    original = [eq.recruitment_original(x, p.pw_max_s) for x in pw]
    new = {i: [eq.recruitment_new(x, i, p.pw_max_s, p.i_max_a, p.rec_a_pw, p.rec_a_i,
                                  p.rec_b, p.rec_c) for x in pw]
           for i in RECRUITMENT_INTENSITIES_A}
    return pw, original, new
