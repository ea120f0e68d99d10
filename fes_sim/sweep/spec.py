"""Sweep files: a scenario, its cases (a full-factorial grid or a list) and the metrics.

A sweep is a YAML mapping (see ``config/sweep_knee_extension.yaml``)::

    scenario: knee_extension.yaml        # beside the sweep file (or an inline mapping)
    grid:                                # full factorial, the last key varying fastest
      body.joint_angles_rad.right_knee: [0.0, 0.5, 1.0, 1.5]
      muscles.right_vasti.params.f_m: [3000.0, 5000.0]
    metrics:                             # fes_sim.sweep.metrics
      peak_torque: {signal: torque, joint: right_knee, reduce: min}
    duration: 1.0                        # s, optional: replaces the scenario's

or, instead of ``grid``, ``cases``: a list of mappings of the same dotted keys
(a case without a key keeps the scenario's value). A dotted key is a path into
the scenario mapping; a list element is named by its index
(``stimulation.0.frequency``). Every key is checked before anything runs:
where the path leaves what the scenario file has, each step must be a key the
scenario admits there (the sets :mod:`fes_sim.scenario.loading` checks
against), or the sweep is refused with a suggestion for near misses. Values
are not checked here: a value the scenario refuses is that case's error
(:func:`fes_sim.sweep.case.run_case`).
"""

from dataclasses import dataclass, fields
import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any, Mapping, Optional

from fes_sim import scenario as scenarios
from fes_sim.body.dynamics import BodyConfig
from fes_sim.body.passive import PassiveConfig
from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.files import config_dir
from fes_sim.keys import refuse_unknown, suggestion
from fes_sim.muscle.models import FAMILIES, MUSCLE_KEYS
from fes_sim.sweep import metrics as sweep_metrics

SWEEP_KEYS = ('scenario', 'grid', 'cases', 'metrics', 'duration', 'description')
# Columns every results table has besides the swept keys and the metrics.
CASE_COLUMN, SECONDS_COLUMN, ERROR_COLUMN = 'case', 'seconds', 'error'
RESERVED_COLUMNS = (CASE_COLUMN, SECONDS_COLUMN, ERROR_COLUMN)


@dataclass(frozen=True)
class SweepBase:
    """What every case of a sweep shares; sent with each case to the workers.

    scenario: the scenario mapping, its geometry file read and inlined (so a
    worker on another machine needs no file of the sweep); base_dir: the
    scenario's directory; duration_s: replaces the scenario's duration;
    token: a digest of the rest (names the sweep's tasks and warm-up).
    """

    scenario: Mapping[str, Any]
    base_dir: str
    metrics: tuple[sweep_metrics.Metric, ...]
    duration_s: Optional[float] = None
    token: str = ''


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the shared part, the swept keys, and each case's values."""

    base: SweepBase
    keys: tuple[str, ...]
    cases: tuple[Mapping[str, Any], ...]     # per case: dotted key -> value
    description: str = ''

    @property
    def metrics(self) -> tuple[sweep_metrics.Metric, ...]:
        return self.base.metrics

    @property
    def columns(self) -> list[str]:
        """Return the results table's columns, in order."""
        return [CASE_COLUMN, *self.keys, *(m.name for m in self.metrics), SECONDS_COLUMN,
                ERROR_COLUMN]

    def case_scenario(self, index: int) -> dict[str, Any]:
        """Return the scenario mapping of case ``index`` (what ``fes-sim simulate`` runs)."""
        return case_scenario(self.base, self.cases[index])

    def token(self) -> str:
        """Return a short digest of the whole sweep, cases included."""
        return _digest([self.base.token, list(self.cases)])


def _digest(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def case_scenario(base: SweepBase, values: Mapping[str, Any]) -> dict[str, Any]:
    """Return the scenario mapping of ``base`` with ``values`` (dotted key -> value) set."""
    data = dict(base.scenario)
    if base.duration_s is not None:
        data['duration'] = base.duration_s
    for key, value in values.items():
        data = set_path(data, key_path(data, key), value)
    return data


def key_path(data: Mapping[str, Any], key: str) -> list[Any]:
    """Return the steps of a dotted key: names, and indices where the scenario has a list."""
    steps: list[Any] = []
    node: Any = data
    for part in key.split('.'):
        if isinstance(node, list):
            steps.append(int(part) if part.isdigit() else part)
            node = node[steps[-1]] if isinstance(steps[-1], int) and \
                steps[-1] < len(node) else None
        else:
            steps.append(part)
            node = node.get(part) if isinstance(node, Mapping) else None
    return steps


def set_path(data: Any, steps: list[Any], value: Any) -> Any:
    """Return ``data`` with the value at ``steps`` replaced (copies along the path only)."""
    if not steps:
        return value
    head, rest = steps[0], steps[1:]
    if isinstance(data, list):
        out = list(data)
        out[head] = set_path(out[head], rest, value)
        return out
    out = dict(data) if isinstance(data, Mapping) else {}
    out[head] = set_path(out.get(head), rest, value)
    return out


def _admitted(steps: list[Any], data: Mapping[str, Any], swept_models: Mapping[str, set]
              ) -> 'list[str] | None':
    """Return the keys the scenario admits under ``steps`` (None: its checks list none)."""
    fixed = {(): scenarios.TOP_KEYS,
             ('body',): {f.name for f in fields(BodyConfig)} - {'dt_s'},   # dt_s is `step`
             ('body', 'joint_angles_rad'): set(JOINT_NAMES),
             ('body', 'passive'): {f.name for f in fields(PassiveConfig)}}
    if tuple(steps) in fixed:
        return sorted(fixed[tuple(steps)])
    muscles = data.get('muscles') or {}
    if steps == ['muscles']:
        return list(muscles)
    if len(steps) == 2 and steps[0] == 'muscles':
        return list(MUSCLE_KEYS)
    if len(steps) == 3 and steps[0] == 'muscles' and steps[2] == 'params':
        own = muscles.get(steps[1]) or {}
        models = swept_models.get(steps[1]) or {own.get('model', 'demar')}
        names = [n for m in sorted(models) if m in FAMILIES for n in FAMILIES[m].settable()]
        return list(dict.fromkeys(names)) or None
    return None


def check_key(data: Mapping[str, Any], key: Any, value: Any, base_dir: Path,
              swept_models: Mapping[str, set], where: str) -> None:
    """Refuse a dotted key that is not a path the scenario admits (module docstring).

    value: one of the key's values, to let the scenario's own checks judge a
    step whose admitted keys are not listed (a stimulation block's keys).
    """
    if not isinstance(key, str) or not key or any(not p for p in key.split('.')):
        raise ValueError(f'{where}: {key!r} is not a dotted key (e.g. '
                         f"'body.joint_angles_rad.right_knee')")
    node: Any = data
    steps = key_path(data, key)
    for depth, step in enumerate(steps):
        here = '.'.join(str(s) for s in steps[:depth]) or 'the scenario'
        if isinstance(node, list):
            if not isinstance(step, int) or step >= len(node):
                raise ValueError(f'{where}: {key!r}: {here} is a list of {len(node)}; '
                                 f'name an element by its index 0..{len(node) - 1}')
            node = node[step]
            continue
        if node is not None and not isinstance(node, Mapping):
            raise ValueError(f'{where}: {key!r}: {here} is a value ({node!r}), not a mapping')
        if isinstance(node, Mapping) and step in node:
            node = node[step]
            continue
        admitted = _admitted(steps[:depth], data, swept_models)
        if admitted is not None and step not in admitted:
            raise ValueError(f'{where}: {key!r}: {here} has no key {step!r}'
                             f'{suggestion(str(step), admitted)}')
        if admitted is None:
            siblings = list(node) if isinstance(node, Mapping) else []
            _probe(data, steps, step, value, base_dir, f'{where}: {key!r}: ',
                   suggestion(str(step), siblings))
            return
        node = None


def _probe(data: Mapping[str, Any], steps: list[Any], step: Any, value: Any, base_dir: Path,
           prefix: str, hint: str) -> None:
    """Refuse the key at ``steps`` if the scenario's checks call its new ``step`` unknown."""
    try:
        scenarios.from_mapping(set_path(data, steps, value), base_dir)
    except ValueError as err:
        if f'key {step!r}' in str(err):
            raise ValueError(f'{prefix}{err}{hint}') from None


def _values(grid: Any) -> 'tuple[list[str], list[dict]]':
    if not isinstance(grid, Mapping) or not grid:
        raise ValueError(f'sweep.grid: must map dotted keys to lists of values, got {grid!r}')
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f'sweep.grid: {key!r}: must be a non-empty list of values, '
                             f'got {values!r}')
    keys = [str(k) for k in grid]
    return keys, [dict(zip(keys, combo)) for combo in itertools.product(*grid.values())]


def _cases(cases: Any) -> 'tuple[list[str], list[dict]]':
    if not isinstance(cases, list) or not cases:
        raise ValueError(f'sweep.cases: must be a non-empty list of mappings (dotted key: '
                         f'value), got {cases!r}')
    keys: dict[str, None] = {}
    for n, case in enumerate(cases):
        if not isinstance(case, Mapping) or not case:
            raise ValueError(f'sweep.cases[{n}]: must be a non-empty mapping of dotted keys to '
                             f'values, got {case!r}')
        keys.update(dict.fromkeys(str(k) for k in case))
    return list(keys), [{str(k): v for k, v in case.items()} for case in cases]


def _inline_geometry(data: Mapping[str, Any], base_dir: Path) -> dict[str, Any]:
    """Return ``data`` with its geometry file read once (where the scenario loader looks)."""
    name = data.get('geometry', 'muscles.yaml')
    if not isinstance(name, str):
        return dict(data)
    for candidate in (base_dir / name, config_dir() / name):
        if candidate.is_file():
            return {**data, 'geometry': scenarios.read_yaml(candidate, 'scenario.geometry')}
    return dict(data)


def from_mapping(data: Any, base_dir: 'str | Path | None' = None) -> SweepSpec:
    """Validate a sweep mapping (``scenario`` relative to ``base_dir``); ValueError names it."""
    if not isinstance(data, Mapping):
        raise ValueError(f'sweep: must be a mapping of keys, got {type(data).__name__}')
    refuse_unknown('sweep', data, SWEEP_KEYS)
    for key in ('scenario', 'metrics'):
        if key not in data:
            raise ValueError(f'sweep: missing key {key!r}')
    if ('grid' in data) == ('cases' in data):
        raise ValueError("sweep: give either 'grid' (a full factorial) or 'cases' (a list), "
                         'not both' if 'grid' in data else
                         "sweep: missing key 'grid' (a full factorial) or 'cases' (a list)")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ValueError(f'sweep.description: must be a string, got {description!r}')
    duration = data.get('duration')
    if duration is not None and (isinstance(duration, bool) or
                                 not isinstance(duration, (int, float)) or
                                 not math.isfinite(duration) or duration <= 0.0):
        raise ValueError(f'sweep.duration: must be a positive number (s), got {duration!r}')
    source = data['scenario']
    if isinstance(source, str):
        path = base / source
        scenario_data = scenarios.read_yaml(path, 'sweep.scenario')
        scenario_dir = path.parent
    elif isinstance(source, Mapping):
        scenario_data, scenario_dir = source, base
    else:
        raise ValueError(f'sweep.scenario: must be a scenario file name or mapping, '
                         f'got {source!r}')
    try:
        sc = scenarios.from_mapping(scenario_data, scenario_dir)
    except ValueError as err:
        raise ValueError(f'sweep.scenario: {err}') from None
    keys, cases = _values(data['grid']) if 'grid' in data else _cases(data['cases'])
    where = 'sweep.grid' if 'grid' in data else 'sweep.cases'
    if duration is not None and 'duration' in keys:
        raise ValueError(f"{where}: 'duration' is swept and also set by sweep.duration")
    swept_models: dict[str, set] = {}
    for case in cases:
        for key, value in case.items():
            parts = key.split('.')
            if len(parts) == 3 and parts[0] == 'muscles' and parts[2] == 'model':
                swept_models.setdefault(parts[1], set()).add(value)
    for key in keys:
        first = next(case[key] for case in cases if key in case)
        check_key(scenario_data, key, first, scenario_dir, swept_models, where)
    families = {n: sorted({p.family, *(m for m in swept_models.get(n, ()) if m in FAMILIES)})
                for n, p in zip(sc.muscle_names, sc.muscle_params)}
    metric_data = data['metrics']
    if not isinstance(metric_data, Mapping) or not metric_data:
        raise ValueError(f'sweep.metrics: must map column names to metrics, got '
                         f'{metric_data!r}')
    taken = set(keys) | set(RESERVED_COLUMNS)
    for name in metric_data:
        if not isinstance(name, str) or not name or name in taken:
            raise ValueError(f'sweep.metrics: {name!r} cannot name a column (it must be a '
                             f'name other than {", ".join(sorted(taken))})')
    metric_list = tuple(sweep_metrics.from_mapping(name, spec, families)
                        for name, spec in metric_data.items())
    inlined = _inline_geometry(scenario_data, scenario_dir)
    seconds = None if duration is None else float(duration)
    token = _digest([inlined, str(scenario_dir), seconds, [vars(m) for m in metric_list]])
    shared = SweepBase(inlined, str(scenario_dir), metric_list, seconds, token)
    return SweepSpec(shared, tuple(keys), tuple(cases), description)


def load(path: 'str | Path') -> SweepSpec:
    """Read and validate a sweep file."""
    path = Path(path)
    return from_mapping(scenarios.read_yaml(path, 'sweep'), path.parent)
