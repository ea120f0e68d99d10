"""A subject drawn per episode: the muscles' strength and fatigability scaled at random.

Which parameter each factor scales, by model family (the first field a family has):

- strength (``SubjectRanges.force_scale``): ``f_m`` (DEMAR, N), ``a_rest`` (Ding 2003,
  Hmed 2018, N/s), ``a_scale`` (Ding 2007, N/s);
- fatigability (``SubjectRanges.fatigue_scale``): ``alpha_phi`` (DEMAR, 1/s),
  ``alpha_a`` (the Ding families, 1/s^2).

Each muscle gets its own factors, drawn uniformly in the ranges from the
episode's generator (``env.np_random``), so ``reset(seed=s)`` draws the same
subject again.
"""

from dataclasses import replace
from typing import Sequence

import numpy as np

from fes_sim.gym.tasks import SubjectRanges
from fes_sim.muscle.family import FamilyParams

STRENGTH_FIELDS = ('f_m', 'a_rest', 'a_scale')
FATIGUE_FIELDS = ('alpha_phi', 'alpha_a')


def _first_field(params: FamilyParams, names: Sequence[str]) -> 'str | None':
    return next((n for n in names if hasattr(params, n)), None)


def check_ranges(ranges: SubjectRanges) -> None:
    """Raise ValueError naming a range that is not 0 < low <= high."""
    for name in ('force_scale', 'fatigue_scale'):
        value = getattr(ranges, name)
        if len(value) != 2 or not all(np.isfinite(value)) or not 0.0 < value[0] <= value[1]:
            raise ValueError(f'task.subject.{name}: must be (low, high) with 0 < low <= high, '
                             f'got {value!r}')


def randomised_params(params: Sequence[FamilyParams], ranges: SubjectRanges,
                      rng: np.random.Generator) -> list[FamilyParams]:
    """Each muscle's parameters with its strength and fatigability scaled (module docstring)."""
    drawn = []
    for p in params:
        force = rng.uniform(*ranges.force_scale)
        fatigue = rng.uniform(*ranges.fatigue_scale)
        changes = {}
        strength_field = _first_field(p, STRENGTH_FIELDS)
        if strength_field is not None:
            changes[strength_field] = getattr(p, strength_field) * force
        fatigue_field = _first_field(p, FATIGUE_FIELDS)
        if fatigue_field is not None:
            changes[fatigue_field] = getattr(p, fatigue_field) * fatigue
        drawn.append(replace(p, **changes))
    return drawn
