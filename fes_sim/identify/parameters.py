"""Which parameters of a muscle can be fitted, their start values and their bounds.

A fitted parameter is a field of the muscle's family dataclass
(:data:`fes_sim.muscle.models.FAMILIES`), spelt as a scenario's ``params``
spells it; the shared fields (stimulation limits, sub-step, rest length) are
not model parameters and are not fitted. Units are the family's (SI).

Default bounds: a factor :data:`DEFAULT_BOUND_FACTOR` either side of the
start value, on the side of zero the family admits; a parameter that starts
at 0 needs its bounds given.

A muscle with a voluntary drive (a ``voluntary`` block, docs/emg.md) also has
the activation parameters of its EMG-to-activation dynamics
(:data:`ACTIVATION_PARAMS`, :mod:`fes_sim.muscle.emg.activation`), with the
default bounds :data:`ACTIVATION_BOUNDS` inside their admissible ranges.
"""

from dataclasses import dataclass
import math
from typing import Mapping, Sequence

from fes_sim.keys import suggestion
from fes_sim.muscle.emg.activation import ActivationParams
from fes_sim.muscle.family import FamilyParams

# Search range around the start value (ratio) [chosen: one order of magnitude either
# side covers the spread of published DEMAR and Ding values between subjects].
DEFAULT_BOUND_FACTOR = 10.0

# Parameters that act only with fatigue on, or only in one DEMAR variant.
FATIGUE_ONLY = ('tau_fat', 'alpha_phi', 'alpha_a', 'alpha_km', 'alpha_tau1')
NEW_VARIANT_ONLY = ('t_rise', 'rec_a_pw', 'rec_a_i', 'rec_b', 'rec_c')

# The voluntary drive's activation parameters (scenario keys of the voluntary block).
ACTIVATION_PARAMS = ('emd_s', 'gamma1', 'gamma2', 'shape_a')
ACTIVATION_UNITS = {'emd_s': 's', 'gamma1': '1', 'gamma2': '1', 'shape_a': '1'}
# Admissible ranges (ActivationParams.validated): emd_s in [0, 1] s, |gamma| < 1,
# shape_a in (-3, 0]; closed here, a hair inside the open ends.
ACTIVATION_ADMISSIBLE = {'emd_s': (0.0, 1.0), 'gamma1': (-0.999, 0.999),
                         'gamma2': (-0.999, 0.999), 'shape_a': (-2.999, 0.0)}
# Default bounds [emd_s: Lloyd & Besier 2003's 10-100 ms, from 0; gammas: the
# non-oscillating (negative) half of |gamma| < 1 (docs/emg.md); shape_a: Lloyd &
# Besier 2003's -3 < A <= 0].
ACTIVATION_BOUNDS = {'emd_s': (0.0, 0.1), 'gamma1': (-0.999, 0.0), 'gamma2': (-0.999, 0.0),
                     'shape_a': (-2.999, 0.0)}


def fittable(params: FamilyParams) -> list[str]:
    """Return the names of the model parameters of ``params``' family (its RULES)."""
    return list(type(params).RULES)


@dataclass(frozen=True)
class FitSpec:
    """The fitted parameters, in order, with start values and (low, high) bounds (SI)."""

    names: tuple[str, ...]
    start: tuple[float, ...]
    bounds: tuple[tuple[float, float], ...]

    @property
    def scale(self) -> tuple[float, ...]:
        """Per parameter, the value the optimiser's unit variable stands for."""
        return tuple(abs(s) if s != 0.0 else max(abs(lo), abs(hi))
                     for s, (lo, hi) in zip(self.start, self.bounds))


def _check_name(name: str, params: FamilyParams, option: str,
                activation: 'ActivationParams | None' = None) -> None:
    known = fittable(params)
    family = params.family
    if name in known:
        return
    if name in ACTIVATION_PARAMS:
        if activation is not None:
            return
        raise ValueError(f'{option}: {name!r} is an activation parameter of a voluntary drive '
                         f'(docs/emg.md); the muscle has no voluntary block in the scenario')
    if activation is not None:
        known = known + list(ACTIVATION_PARAMS)
    if name in ('variant', 'fatigue'):
        raise ValueError(f'{option}: {name!r} is a choice, not a fitted parameter; set it in '
                         f'the scenario')
    if name in type(params).SHARED_RULES:
        raise ValueError(f'{option}: {name!r} is a limit of the simulation, not a {family} '
                         f'model parameter; fitted parameters: {", ".join(known)}')
    raise ValueError(f'{option}: {family} has no parameter {name!r}'
                     f'{suggestion(name, known)}; its parameters: {", ".join(known)}')


def build_spec(params: FamilyParams, names: Sequence[str],
               start: 'Mapping[str, float] | None' = None,
               bounds: 'Mapping[str, tuple[float, float]] | None' = None,
               activation: 'ActivationParams | None' = None) -> FitSpec:
    """Return the fit of ``names`` of ``params``; ValueError names a bad name, start or bound.

    start: values replacing the muscle's own as start; bounds: (low, high) per name
    (the others get the default bounds, module docstring). activation: the
    muscle's voluntary drive's activation parameters (None: no drive), whose
    names (:data:`ACTIVATION_PARAMS`) may then be fitted too.
    """
    start = dict(start or {})
    bounds = dict(bounds or {})
    names = [str(n).strip() for n in names]
    if not names or any(not n for n in names):
        raise ValueError('--fit: give at least one parameter name, e.g. --fit f_m,u_p')
    if len(set(names)) != len(names):
        raise ValueError(f'--fit: a parameter is named twice in {",".join(names)}')
    for name in names:
        _check_name(name, params, '--fit', activation)
    for option, given in (('--start', start), ('--bounds', bounds)):
        for name in given:
            _check_name(name, params, option, activation)
            if name not in names:
                raise ValueError(f'{option}: {name!r} is not fitted (--fit '
                                 f'{",".join(names)})')
    family = params.family
    fatigue = bool(params.fatigue)
    variant = getattr(params, 'variant', None)
    for name in names:
        if name in FATIGUE_ONLY and not fatigue:
            raise ValueError(f'--fit: {name} acts only with fatigue; the muscle has fatigue: '
                             f'false in the scenario')
        if family == 'demar' and name in NEW_VARIANT_ONLY and variant is not None and \
                int(variant) == 0:
            raise ValueError(f'--fit: {name} acts only in the new DEMAR variant; the muscle is '
                             f'variant original')
    rules = type(params).RULES
    starts, ranges = [], []
    for name in names:
        if name in ACTIVATION_PARAMS and name not in rules:
            value, lo, hi = _activation_entry(name, activation, start, bounds)
            starts.append(value)
            ranges.append((lo, hi))
            continue
        unit, rule = rules[name]
        value, given = _start_and_bounds(name, getattr(params, name), start, bounds)
        if given is not None:
            lo, hi = given
        elif value == 0.0:
            raise ValueError(f'--bounds: {name} starts at 0 ({unit}); give its range, '
                             f'--bounds {name}=LO:HI')
        else:
            lo, hi = sorted((value / DEFAULT_BOUND_FACTOR, value * DEFAULT_BOUND_FACTOR))
        if (rule == '>0' and lo <= 0.0) or (rule == '<0' and hi >= 0.0) or \
                (rule == '>=0' and lo < 0.0) or (rule == '<=0' and hi > 0.0):
            raise ValueError(f'--bounds: {name} ({family}) {rule_words(rule)}, got '
                             f'{lo:g}:{hi:g} {unit}')
        if not lo <= value <= hi:
            raise ValueError(f'--start: {name} = {value:g} {unit} lies outside its bounds '
                             f'{lo:g}:{hi:g}')
        starts.append(value)
        ranges.append((lo, hi))
    return FitSpec(tuple(names), tuple(starts), tuple(ranges))


def _start_and_bounds(name: str, default: float, start: Mapping[str, float],
                      bounds: Mapping[str, tuple[float, float]]
                      ) -> 'tuple[float, tuple[float, float] | None]':
    """Return a parameter's start (``--start`` or ``default``) and its ``--bounds`` (or None).

    ValueError names a start that is not finite or bounds that are not LO < HI.
    """
    value = float(start.get(name, default))
    if not math.isfinite(value):
        raise ValueError(f'--start: {name} must be a finite number, got {value!r}')
    if name not in bounds:
        return value, None
    lo, hi = (float(b) for b in bounds[name])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f'--bounds: {name} needs LO < HI, both finite, got {lo:g}:{hi:g}')
    return value, (lo, hi)


def _activation_entry(name: str, activation: ActivationParams, start: Mapping[str, float],
                      bounds: Mapping[str, tuple[float, float]]
                      ) -> tuple[float, float, float]:
    """(start, low, high) of an activation parameter; ValueError names a bad start or bound."""
    unit = ACTIVATION_UNITS[name]
    value, given = _start_and_bounds(name, getattr(activation, name), start, bounds)
    if given is not None:
        lo, hi = given
    else:
        lo, hi = ACTIVATION_BOUNDS[name]
    low, high = ACTIVATION_ADMISSIBLE[name]
    if lo < low or hi > high:
        raise ValueError(f'--bounds: {name} (voluntary activation) must lie within '
                         f'{low:g}:{high:g} {unit}, got {lo:g}:{hi:g}')
    if not lo <= value <= hi:
        raise ValueError(f'--start: {name} = {value:g} {unit} lies outside its bounds '
                         f'{lo:g}:{hi:g}')
    return value, lo, hi


def rule_words(rule: str) -> str:
    """Return a RULES range in words ('must be > 0')."""
    return {'>0': 'must be > 0', '>=0': 'must be >= 0', '<0': 'must be < 0',
            '<=0': 'must be <= 0'}.get(rule, 'is unrestricted')


def parse_assignments(items: 'Sequence[str] | None', option: str) -> dict[str, str]:
    """``P=V`` items (repeated or comma separated) -> {P: V}; ValueError naming ``option``."""
    out: dict[str, str] = {}
    for item in items or []:
        for part in str(item).split(','):
            part = part.strip()
            if not part:
                continue
            name, sep, value = part.partition('=')
            if not sep or not name.strip() or not value.strip():
                raise ValueError(f'{option} {part!r}: expected NAME=VALUE')
            out[name.strip()] = value.strip()
    return out


def parse_number(text: str, option: str, name: str) -> float:
    """Return the finite float ``text`` holds; ValueError names the option and parameter."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f'{option}: {name}={text!r} is not a number') from None
    if not math.isfinite(value):
        raise ValueError(f'{option}: {name}={text!r} is not finite')
    return value


def parse_starts(items: 'Sequence[str] | None') -> dict[str, float]:
    """--start P=V items -> {P: V}."""
    return {name: parse_number(v, '--start', name)
            for name, v in parse_assignments(items, '--start').items()}


def parse_bounds(items: 'Sequence[str] | None') -> dict[str, tuple[float, float]]:
    """--bounds P=LO:HI items -> {P: (LO, HI)}."""
    out = {}
    for name, text in parse_assignments(items, '--bounds').items():
        lo, sep, hi = text.partition(':')
        if not sep:
            raise ValueError(f'--bounds {name}={text!r}: expected {name}=LO:HI')
        out[name] = (parse_number(lo, '--bounds', name), parse_number(hi, '--bounds', name))
    return out
