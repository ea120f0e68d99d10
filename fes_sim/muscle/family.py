"""What every force model family's parameter dataclass shares: limits, checks, packing.

A family's parameters (fes_sim.muscle.models) are a frozen dataclass deriving
from :class:`FamilyParams`.
Its fields are the paper's symbols in snake_case, SI units; ``RULES`` gives each
numeric field its unit and admissible range, so that a bad value is refused
with a ValueError naming the field, its range and its unit.
"""

from dataclasses import dataclass, fields, replace
import math
from typing import Any, ClassVar, Mapping, Sequence, TypeVar

import numpy as np

from fes_sim.keys import suggestion
from fes_sim.muscle import layout

# Admissible ranges of RULES.
_RANGE_TEST = {
    '>0': (lambda v: v > 0.0, 'must be > 0'),
    '>=0': (lambda v: v >= 0.0, 'must be >= 0'),
    '<0': (lambda v: v < 0.0, 'must be < 0'),
    '<=0': (lambda v: v <= 0.0, 'must be <= 0'),
    'any': (lambda v: True, ''),
}

# Muscle types: the anatomy a scenario's `type` names (its geometry and, for
# DEMAR, the seed's Table 1 preset).
MUSCLE_TYPES = ('quadriceps', 'hamstrings')

P = TypeVar('P', bound='FamilyParams')


@dataclass(frozen=True)
class FamilyParams:
    """Fields every family has: fatigue switch, stimulation limits, sub-step, rest length."""

    FAMILY: ClassVar[layout.Family]
    RULES: ClassVar[Mapping[str, tuple[str, str]]]
    # Fields a scenario sets at the muscle level, not under `params`.
    MUSCLE_LEVEL: ClassVar[tuple[str, ...]] = ('fatigue',)

    fatigue: bool = False       # fatigue state integrated (True) or held rested (False)
    # Stimulation limits, the same for every family: what a channel admits.
    pw_max_s: float = 500e-6    # s, longest pulse [ref: 450-500 us, unconfirmed]
    i_max_a: float = 0.1        # A, highest intensity [chosen: Rejc 2019 peak torque near
    #                             97 mA]
    f_max_hz: float = 100.0     # Hz, highest pulse frequency [chosen: surface FES uses
    #                             20-50 Hz; 100 Hz leaves room for fused-tetanus tests]
    h_max_s: float = 5e-4       # s, largest RK4 sub-step [chosen: error < 1e-6 relative
    #                             against a 1e-12 tolerance scipy reference]
    l0: float = 0.492           # m, muscle rest length: length = L0 (1 + eps) [seed Table 1]

    SHARED_RULES: ClassVar[Mapping[str, tuple[str, str]]] = {
        'pw_max_s': ('s', '>0'), 'i_max_a': ('A', '>0'), 'f_max_hz': ('Hz', '>0'),
        'h_max_s': ('s', '>0'), 'l0': ('m', '>0')}

    @property
    def family(self) -> str:
        """The family's name as a scenario writes it ('demar', 'ding2003', ...)."""
        return layout.FAMILY_NAMES[int(self.FAMILY)]

    @classmethod
    def rules(cls) -> dict[str, tuple[str, str]]:
        """Return (unit, range) of every numeric field."""
        return {**cls.SHARED_RULES, **cls.RULES}

    @classmethod
    def settable(cls) -> list[str]:
        """Return the field names a scenario may set under `params`."""
        return [f.name for f in fields(cls) if f.name not in cls.MUSCLE_LEVEL]

    def validated(self: P) -> P:
        """Return self, or raise ValueError naming the first inadmissible field."""
        if not isinstance(self.fatigue, bool):
            raise ValueError(f'muscle fatigue must be true or false, got {self.fatigue!r}')
        for name, (unit, rule) in self.rules().items():
            value = getattr(self, name)
            shown = f' {unit}' if unit not in ('', '1') else ''
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value):
                raise ValueError(f'muscle parameter {name} ({self.family}) must be a finite '
                                 f'number ({unit}), got {value!r}')
            test, words = _RANGE_TEST[rule]
            if not test(float(value)):
                raise ValueError(f'muscle parameter {name} ({self.family}) {words}{shown}, '
                                 f'got {value!r}{shown}')
        self.check_relations()
        return self

    def check_relations(self) -> None:
        """Check what involves several fields (a family overrides it)."""

    def family_columns(self) -> list[float]:
        """Return the family's columns of the parameter table, from layout.P_BASE on."""
        raise NotImplementedError

    def row(self) -> np.ndarray:
        """Return this muscle's row of the parameter table (layout.N_PARAM,)."""
        row = np.zeros(layout.N_PARAM)
        row[:layout.P_BASE] = [float(self.FAMILY), 1.0 if self.fatigue else 0.0, self.pw_max_s,
                               self.i_max_a, self.f_max_hz, self.h_max_s, self.l0]
        own = self.family_columns()
        row[layout.P_BASE:layout.P_BASE + len(own)] = own
        return row


def build(cls: 'type[P]', values: Mapping[str, Any], where: str = 'muscle') -> P:
    """``cls`` with ``values`` replacing its defaults; ValueError names unknown or bad keys."""
    known = [f.name for f in fields(cls)]
    for name in values:
        if name not in known:
            raise ValueError(f'{where}: {cls.FAMILY.name.lower()} has no parameter {name!r}'
                             f'{suggestion(str(name), known)}; its parameters: '
                             f'{", ".join(cls.settable())}')
    return replace(cls(), **dict(values)).validated()


def pack(params: 'Sequence[FamilyParams]') -> np.ndarray:
    """Parameter table (n, layout.N_PARAM) of muscles of any families."""
    table = np.zeros((len(params), layout.N_PARAM))
    for i, p in enumerate(params):
        table[i] = p.row()
    return table
