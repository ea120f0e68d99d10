"""Parameters of the DEMAR muscle model, with units and sources.

Sources: [seed] Eckert et al. 2009, Table 1 and eq. 1-6; [ref] the published
source named beside the value; [calibrated] fitted by us with
:mod:`fes_sim.muscle.calibration` to the target named beside the value (the
fit and the figures reached are in docs/calibration.md).
"""

from dataclasses import asdict, dataclass, fields, replace
import enum
import math
from typing import Any, Mapping

import numpy as np


class Variant(enum.IntEnum):
    """Activation model variant (the seed's two models)."""

    ORIGINAL = 0  # three-phase command (seed fig. 2), recruitment eq. 1
    NEW = 1       # continuous command (seed fig. 4), recruitment eq. 6


@dataclass(frozen=True)
class MuscleParams:
    """One muscle's constants. Field name suffixes give units where they are not N, m."""

    variant: Variant = Variant.NEW
    # Mechanics, seed Table 1 (quadriceps).
    k_m: float = 1e4            # N/m, maximal active stiffness [seed Table 1]
    f_m: float = 500.0          # N, maximal isometric force [seed Table 1]
    k_s: float = 1e4            # N/m, series spring stiffness [seed Table 1]
    k_p: float = 0.0            # N, parallel spring scale [seed Table 1]
    k_ep: float = 1.0           # 1, parallel spring exponent [seed Table 1, printed as N/m;
    #                             it multiplies a strain inside exp(), so it is dimensionless]
    l_c0: float = 0.082         # m, contractile element rest length [seed Table 1]
    l0: float = 0.492           # m, muscle rest length [seed Table 1]
    fl_width: float = 0.4       # 1, width of the force-length Gaussian [seed eq. 2]
    # Stimulation limits.
    pw_max_s: float = 500e-6    # s, eq. 1/6 pw_max [ref section 1: 450-500 us, unconfirmed]
    i_max_a: float = 0.1        # A, eq. 6 i_max [chosen: Rejc 2019 peak torque near 97 mA]
    f_max_hz: float = 100.0     # Hz, highest admissible pulse frequency [chosen: surface FES
    #                             uses 20-50 Hz; 100 Hz leaves room for fused-tetanus tests]
    # Command u(t) (seed fig. 2 and 4). The seed publishes none of these values;
    # the defaults here are the NEW variant's, CALIBRATED holds both variants'.
    u_p: float = 18.43          # 1/s, contraction rate U_p [calibrated: rise time, fusion]
    u_m: float = -4.476         # 1/s, relaxation rate U_m < 0 [calibrated: as u_p]
    t_c_s: float = 3.774e-3     # s, contraction phase after each pulse [calibrated: as u_p]
    t_tr_s: float = 11.32e-3    # s, transition phase [calibrated: as u_p]
    t_rise_s: float = 1e-3      # s, rise of the new command's bump [chosen, NEW only]
    # Eq. 6 recruitment constants (NEW only). The seed publishes none of these;
    # b, a_pw, a_i meet three threshold targets exactly at the chosen c.
    rec_a_pw: float = 1.7125    # 1 [calibrated: alpha(131 us, i_max) = 0.05, Ding 2007]
    rec_a_i: float = 0.60117    # 1 [calibrated: alpha(pw_max, 20 / 60 mA) = 0.05 / 0.95,
    #                             Veltink 1992]
    rec_b: float = 1.79517      # 1 [calibrated: as rec_a_i]
    rec_c: float = 2.5          # 1 [chosen: flat sigmoid foot, slope sech^2(c) = 0.027]
    # Numerics.
    h_max_s: float = 5e-4       # s, largest RK4 sub-step [chosen: state error < 4e-6
    #                             relative against a 1e-12 tolerance scipy reference]

    def validated(self) -> 'MuscleParams':
        """Return self, or raise ValueError naming the first inadmissible field."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == 'variant':
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f'muscle parameter {f.name} must be a finite number, '
                                 f'got {value!r}')
        positive = ('k_m', 'f_m', 'k_s', 'k_ep', 'l_c0', 'l0', 'fl_width', 'pw_max_s',
                    'i_max_a', 'f_max_hz', 'u_p', 't_c_s', 't_tr_s', 't_rise_s', 'rec_b',
                    'h_max_s')
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f'muscle parameter {name} must be > 0, got {getattr(self, name)}')
        if self.k_p < 0.0:
            raise ValueError(f'muscle parameter k_p must be >= 0, got {self.k_p}')
        if self.u_m >= 0.0:
            raise ValueError(f'muscle parameter u_m must be < 0 (relaxation), got {self.u_m}')
        for name in ('rec_a_pw', 'rec_a_i', 'rec_c'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'muscle parameter {name} must be >= 0, '
                                 f'got {getattr(self, name)}')
        return self


# Calibrated command constants per variant (docs/calibration.md). The two
# variants share Table 1 and the targets, but their commands differ in shape.
CALIBRATED: dict[Variant, dict[str, float]] = {
    Variant.ORIGINAL: {'u_p': 24.61, 'u_m': -8.044, 't_c_s': 5.885e-3, 't_tr_s': 19.25e-3},
    Variant.NEW: {'u_p': 18.43, 'u_m': -4.476, 't_c_s': 3.774e-3, 't_tr_s': 11.32e-3},
}

# Table 1 differs between the two muscles only in L_c0.
PRESETS: dict[str, dict[str, float]] = {
    'quadriceps': {'l_c0': 0.082},   # m [seed Table 1]
    'hamstrings': {'l_c0': 0.107},   # m [seed Table 1]
}


def muscle_params(kind: str = 'quadriceps', variant: 'Variant | str' = Variant.NEW,
                  **overrides: Any) -> MuscleParams:
    """Table 1 parameters of a muscle ``kind`` with the calibrated command of ``variant``.

    ``overrides`` replace any field (ValueError names unknown or bad fields).
    """
    if kind not in PRESETS:
        raise ValueError(f'muscle type {kind!r} unknown; known: {sorted(PRESETS)}')
    variant = parse_variant(variant)
    known = {f.name for f in fields(MuscleParams)}
    for name in overrides:
        if name not in known:
            raise ValueError(f'muscle parameter {name!r} unknown; known: {sorted(known)}')
    values: dict[str, Any] = {**PRESETS[kind], **CALIBRATED[variant], **overrides}
    values['variant'] = variant
    return replace(MuscleParams(), **values).validated()


def parse_variant(variant: 'Variant | str') -> Variant:
    """Variant from an enum member or its name ('original' / 'new')."""
    if isinstance(variant, Variant):
        return variant
    try:
        return Variant[str(variant).upper()]
    except KeyError:
        raise ValueError(f'muscle variant {variant!r} unknown; use "original" or "new"') from None


# Column layout of the packed parameter matrix used by the compiled kernel.
PARAM_COLUMNS = ('variant', 'k_m', 'f_m', 'k_s', 'k_p', 'k_ep', 'l_c0', 'l0', 'fl_width',
                 'pw_max_s', 'i_max_a', 'f_max_hz', 'u_p', 'u_m', 't_c_s', 't_tr_s',
                 't_rise_s', 'rec_a_pw', 'rec_a_i', 'rec_b', 'rec_c', 'h_max_s')
assert set(PARAM_COLUMNS) == {f.name for f in fields(MuscleParams)}


# Derived columns appended after PARAM_COLUMNS: where the new command crosses
# u = 0 after a pulse (s), on its rise and on its fall. |u| and the sign in eq. 4
# have kinks there, so the step splits its sub-steps at these times too.
DERIVED_COLUMNS = ('t_zero_rise_s', 't_zero_fall_s')


def _smoothstep_inverse(level: float) -> float:
    """Return the x in [0, 1] with 3x^2 - 2x^3 = level (bisection to machine precision)."""
    lo, hi = 0.0, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if mid * mid * (3.0 - 2.0 * mid) < level:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def zero_crossings(p: MuscleParams) -> tuple[float, float]:
    """Return the times (s) after a lone pulse where the new command u crosses 0 (rise, fall)."""
    level = -p.u_m / (p.u_p - p.u_m)   # bump activation at which u = 0
    return (p.t_rise_s * _smoothstep_inverse(level),
            p.t_c_s + p.t_tr_s * _smoothstep_inverse(1.0 - level))


def pack(params: 'list[MuscleParams]') -> np.ndarray:
    """Parameter matrix (n, len(PARAM_COLUMNS) + len(DERIVED_COLUMNS)), columns in order."""
    table = np.empty((len(params), len(PARAM_COLUMNS) + len(DERIVED_COLUMNS)))
    for row, p in enumerate(params):
        d = asdict(p)
        table[row] = [float(d[name]) for name in PARAM_COLUMNS] + list(zero_crossings(p))
    return table


def from_mapping(data: Mapping[str, Any], where: str = 'muscle') -> MuscleParams:
    """Build MuscleParams from a configuration mapping: keys 'type', 'variant', overrides."""
    data = dict(data)
    kind = data.pop('type', 'quadriceps')
    variant = data.pop('variant', 'new')
    try:
        return muscle_params(kind, variant, **data)
    except (TypeError, ValueError) as err:
        raise ValueError(f'{where}: {err}') from None
