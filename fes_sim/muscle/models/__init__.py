"""Force model families behind one interface: DEMAR, Ding 2003, Ding 2007, Hmed 2018.

Each family is a module here: one function per published equation (tagged
with the paper's equation number), a frozen parameter dataclass (units and
sources beside each default) and the compiled per-muscle advance that
:func:`fes_sim.muscle.kernel.step` inlines. docs/models.md gives the equations.

A scenario's muscle (``muscles: NAME:``) is read by :func:`from_mapping`::

    type: quadriceps        # anatomy: geometry, and DEMAR's Table 1 preset
    model: ding2003         # demar (default) | ding2003 | ding2007 | hmed2018
    fatigue: true           # default false
    variant: new            # DEMAR only: original | new
    params: {a_rest: 3009.0, ...}   # any field of the family's dataclass, SI units
    voluntary: {...}        # EMG drive, read by the scenario (fes_sim.muscle.emg.voluntary)
"""

from dataclasses import replace
from typing import Any, Mapping

from fes_sim.keys import suggestion
from fes_sim.muscle.family import build, FamilyParams, MUSCLE_TYPES
from fes_sim.muscle.layout import Family, FAMILY_NAMES
from fes_sim.muscle.models.ding2003 import Ding2003Params
from fes_sim.muscle.models.ding2007 import Ding2007Params
from fes_sim.muscle.models.hmed2018 import Hmed2018Params
from fes_sim.muscle.params import CALIBRATED, MuscleParams, parse_variant, PRESETS

__all__ = ['FAMILIES', 'FAMILY_NAMES', 'Family', 'FamilyParams', 'MUSCLE_KEYS', 'SIGNAL_MEANING',
           'from_mapping', 'model_params', 'with_fatigue']

# Family name -> its parameter dataclass.
FAMILIES: dict[str, type] = {'demar': MuscleParams, 'ding2003': Ding2003Params,
                             'ding2007': Ding2007Params, 'hmed2018': Hmed2018Params}
assert tuple(FAMILIES) == FAMILY_NAMES

# What each published signal (fes_sim_msgs/MuscleStates) holds per family.
SIGNAL_MEANING: dict[str, dict[str, str]] = {
    'demar': {'u': 'command u (1/s)', 'alpha': 'recruitment of the latest pulse (eq. 1 / 6)',
              'k_c': 'active stiffness k_c (N/m)', 'f_c': 'contractile force F_c (N)',
              'eps_c': 'contractile strain eps_c (1)'},
    'ding2003': {'u': '0 (no command)', 'alpha': '0 (no recruitment in the model)',
                 'k_c': '0', 'f_c': 'force F (N)', 'eps_c': '0'},
    'ding2007': {'u': '0 (no command)',
                 'alpha': 'pulse-width factor of A of the latest pulse, '
                          '1 - exp(-(pw - pd0)/pdt) (1)',
                 'k_c': '0', 'f_c': 'force F (N)', 'eps_c': '0'},
    'hmed2018': {'u': '0 (no command)',
                 'alpha': 'recruitment lambda of the latest pulse (1)',
                 'k_c': '0', 'f_c': 'force F (N)', 'eps_c': '0'},
}
for _meaning in SIGNAL_MEANING.values():
    _meaning.update({'eps': 'muscle strain (L - L0)/L0 (1)', 'length': 'muscle length (m)',
                     'force': 'total force (N)',
                     'fatigue': 'fraction of the rested maximal force left (1; 1 = rested, '
                                'always 1 without fatigue)',
                     'activation': 'voluntary activation a from EMG (1; 0 without a '
                                   'voluntary drive)'})

# 'voluntary' (the muscle's EMG drive) is read by the scenario
# (fes_sim.muscle.emg.voluntary), not here.
MUSCLE_KEYS = ('type', 'model', 'fatigue', 'variant', 'params', 'voluntary')


def model_params(model: str = 'demar', kind: str = 'quadriceps', fatigue: bool = False,
                 variant: 'str | None' = None, **params: Any) -> FamilyParams:
    """Parameters of a muscle of family ``model`` and type ``kind``; ValueError names bad keys.

    ``params`` replace the family's defaults by field name (SI units).
    """
    if model not in FAMILIES:
        raise ValueError(f'muscle model {model!r} unknown{suggestion(str(model), FAMILY_NAMES)};'
                         f' known: {", ".join(FAMILY_NAMES)}')
    if kind not in MUSCLE_TYPES:
        raise ValueError(f'muscle type {kind!r} unknown{suggestion(str(kind), MUSCLE_TYPES)}; '
                         f'known: {", ".join(MUSCLE_TYPES)}')
    cls = FAMILIES[model]
    for name in params:
        if name in cls.MUSCLE_LEVEL:
            raise ValueError(f'params.{name}: {name!r} is set at the muscle level, beside '
                             f'"model", not under params')
    if not isinstance(fatigue, bool):
        raise ValueError(f'fatigue: must be true or false, got {fatigue!r}')
    if model == 'demar':
        v = parse_variant('new' if variant is None else variant)
        values = {**PRESETS[kind], **CALIBRATED[v], 'variant': v}
    else:
        if variant is not None:
            raise ValueError(f'variant: only the demar model has variants, not {model}')
        values = {}
    known = cls.settable()
    for name in params:
        if name in getattr(cls, 'HINTS', {}):
            raise ValueError(f'params: {model} has no parameter {name!r}: {cls.HINTS[name]}')
        if name not in known:
            raise ValueError(f'params: {model} has no parameter {name!r}'
                             f'{suggestion(str(name), known)}; its parameters: '
                             f'{", ".join(known)}')
    return build(cls, {**values, **params, 'fatigue': fatigue}, 'params')


def from_mapping(data: Mapping[str, Any], where: str = 'muscle') -> FamilyParams:
    """Read a scenario's muscle entry (module docstring); ValueError names the bad key."""
    if not isinstance(data, Mapping):
        raise ValueError(f'{where}: must be a mapping, got {data!r}')
    model = data.get('model', 'demar')
    cls = FAMILIES.get(model)
    for key in data:
        if key in MUSCLE_KEYS:
            continue
        if cls is not None and key in cls.settable():
            raise ValueError(f'{where}.{key}: a {model} parameter goes under params '
                             f'({where}.params.{key})')
        raise ValueError(f'{where}: unknown key {key!r}{suggestion(str(key), MUSCLE_KEYS)}; '
                         f'allowed: {", ".join(MUSCLE_KEYS)}')
    params = data.get('params', {}) or {}
    if not isinstance(params, Mapping):
        raise ValueError(f'{where}.params: must be a mapping of parameter names to values, '
                         f'got {params!r}')
    for key in params:
        if key in ('fatigue', 'variant', 'model', 'type'):
            raise ValueError(f'{where}.params.{key}: {key!r} is set at the muscle level '
                             f'({where}.{key}), not under params')
    try:
        return model_params(model, data.get('type', 'quadriceps'), data.get('fatigue', False),
                            data.get('variant'), **{str(k): v for k, v in params.items()})
    except (TypeError, ValueError) as err:
        message = str(err)
        if message.startswith(('params', 'fatigue', 'variant')):
            raise ValueError(f'{where}.{message}') from None
        raise ValueError(f'{where}: {message}') from None


def with_fatigue(p: FamilyParams, fatigue: bool = True) -> FamilyParams:
    """``p`` with its fatigue state switched on (or off)."""
    return replace(p, fatigue=fatigue).validated()
