"""Scenario files: subject, posture, free and held joints, muscles, stimulation, step, duration.

A scenario is a YAML mapping (see ``config/swing_up.yaml``)::

    name: swing_up
    description: ...
    duration: 2.0            # s, simulated
    step: 0.001              # s, exchange step
    body: {...}              # fes_sim.body.dynamics.BodyConfig keys
    geometry: muscles.yaml   # muscle paths: a file beside the scenario or in config/,
                             # or an inline mapping with a 'muscles' key
    muscles:                 # name -> {type, model, fatigue, variant, params, voluntary}
      right_quadriceps: {type: quadriceps, variant: new}
      left_quadriceps: {type: quadriceps, model: ding2003, fatigue: true,
                        params: {a_rest: 3009.0}}   # fes_sim.muscle.models
    stimulation: [...]       # protocol blocks, fes_sim.stimulation.protocols
    external: {...}          # optional: external controllers, fes_sim.scenario.external
    cycling: {...}           # optional: a ride on a crank, fes_sim.body.cycling.config

A muscle's ``voluntary`` block gives it a voluntary drive from EMG (a file
or a topic; :mod:`fes_sim.muscle.emg.voluntary`, docs/emg.md).

``geometry`` names one of two kinds of file. ``muscles.yaml`` (the default)
gives each muscle constant or polynomial moment arms
(:mod:`fes_sim.body.geometry`); its muscles need ``type`` (``quadriceps`` or
``hamstrings``: the seed's Table 1 preset). ``lower_limb.yaml`` (a mapping
with a ``source`` key) gives muscle paths on the segments
(:mod:`fes_sim.body.paths`), scaled to the subject of ``body``: there
``type`` is optional and, if given, is the muscle's name without its side
(``right_vasti``: ``vasti``); each muscle's f_m, k_m, k_s, l_c0 and l0 default
to the per-muscle values of :func:`fes_sim.scenario.path_muscles.demar_parameters`
(l0: the standing path length), other families' l0 to the standing path
length, and ``params`` overrides any of them.

A ``cycling`` block makes the scenario a ride (docs/cycling.md): the body's
hips' flexion and knees move with the crank (``body`` may not set
``free_joints``, ``free_flyer`` or ``posture``), the muscles need paths
(``lower_limb.yaml``), ``crank_angle`` stimulation blocks
(:mod:`fes_sim.stimulation.crank_angle`) stimulate by crank angle, and a
crank the legs cannot reach is refused here, naming the key.

Every key is checked: a missing, misspelt or ill-typed key raises ValueError
naming it (with a suggestion for near misses), before anything runs.
"""

from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
import difflib
import math
from pathlib import Path
from typing import Any, Mapping

import yaml

from fes_sim.body.anthropometry import Anthropometry
from fes_sim.body.cycling.config import CyclingConfig
from fes_sim.body.cycling.config import from_mapping as cycling_from_mapping
from fes_sim.body.cycling.crank import body_config_for_ride, check_reach
from fes_sim.body.dynamics import BodyConfig
from fes_sim.body.geometry import MuscleGeometry
from fes_sim.body.paths.binding import MusclePaths
from fes_sim.body.paths.config import select
from fes_sim.body.paths.geometry import PathGeometry
from fes_sim.files import config_dir
from fes_sim.keys import refuse_unknown, suggestion
from fes_sim.muscle.emg.mwave import MWaveParams
from fes_sim.muscle.emg.voluntary import from_mapping as voluntary_from_mapping
from fes_sim.muscle.emg.voluntary import Voluntary
from fes_sim.muscle.family import FamilyParams
from fes_sim.muscle.models import from_mapping as muscle_from_mapping
from fes_sim.scenario.external import ExternalControl
from fes_sim.scenario.external import from_mapping as external_from_mapping
from fes_sim.scenario.path_muscles import default_parameters
from fes_sim.stimulation.crank_angle import CrankPattern, pattern_from_blocks
from fes_sim.stimulation.protocols import expand, Setting

TOP_KEYS = {'name', 'description', 'duration', 'step', 'body', 'geometry', 'muscles',
            'stimulation', 'external', 'cycling', 'm_wave'}
# Body keys a ride decides (fes_sim.body.cycling.crank.body_config_for_ride).
RIDE_BODY_KEYS = ('free_joints', 'free_flyer', 'posture')
REQUIRED_KEYS = {'name', 'duration', 'muscles'}
DEFAULT_STEP_S = 1e-3          # s, exchange step [project design: 1 kHz lockstep]
MAX_STEP_S = 0.01              # s, longest admissible exchange step [chosen: 100 Hz]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``data`` is the mapping it was read from (for recordings)."""

    name: str
    description: str
    duration_s: float
    step_s: float
    body: BodyConfig
    muscle_names: tuple[str, ...]
    muscle_params: tuple[FamilyParams, ...]   # any family's dataclass, one per muscle
    geometry: 'MuscleGeometry | MusclePaths'
    stimulation: tuple[Setting, ...]
    data: Mapping[str, Any] = field(repr=False, default_factory=dict)
    external: ExternalControl = field(default_factory=ExternalControl)
    # Each muscle's voluntary drive (muscle_names order; None: none), or () for none at all.
    voluntary: 'tuple[Voluntary | None, ...]' = ()
    # A ride on a crank (None: none) and its stimulation by crank angle.
    cycling: 'CyclingConfig | None' = None
    crank_pattern: CrankPattern = field(default_factory=CrankPattern)
    # The M-wave the muscle nodes publish on fes/mwave (None: none; docs/emg.md).
    m_wave: 'MWaveParams | None' = None

    @property
    def emg_topics(self) -> tuple[str, ...]:
        """The EMG topics of the muscles' voluntary drives (``voluntary: {topic: NAME}``)."""
        return tuple(dict.fromkeys(v.topic for v in self.voluntary
                                   if v is not None and v.topic is not None))

    @property
    def has_voluntary(self) -> bool:
        """Whether any muscle has a voluntary drive (an EMG file or topic)."""
        return any(v is not None for v in self.voluntary)

    @property
    def muscle_models(self) -> tuple[str, ...]:
        """Each muscle's force model family ('demar', 'ding2003', ...), muscle_names order."""
        return tuple(p.family for p in self.muscle_params)

    @property
    def n_steps(self) -> int:
        """Exchange steps in the run."""
        return int(round(self.duration_s / self.step_s))


def _check_limits(setting: Any, p: FamilyParams) -> None:
    """Refuse a stimulation setting (or crank-angle window) beyond its muscle's limits."""
    for value, limit, label, unit in ((setting.pulse_width, p.pw_max_s, 'pulse_width', 's'),
                                      (setting.intensity, p.i_max_a, 'intensity', 'A'),
                                      (setting.frequency, p.f_max_hz, 'frequency', 'Hz')):
        if value > limit:
            raise ValueError(f'scenario.stimulation: {label} {value:g} {unit} for '
                             f'{setting.channel} exceeds its limit {limit:g} {unit}')


def _positive(data: Mapping[str, Any], key: str, default: 'float | None' = None) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'scenario.{key}: must be a positive number, got {value!r}')
    return float(value)


def _geometry_config(spec: Any, base_dir: Path) -> Mapping[str, Any]:
    """Return the geometry mapping a scenario's ``geometry`` names (a file or inline)."""
    if isinstance(spec, Mapping):
        return spec
    if not isinstance(spec, str):
        raise ValueError(f'scenario.geometry: must be a file name or a mapping, got {spec!r}')
    for candidate in (base_dir / spec, config_dir() / spec):
        if candidate.is_file():
            config = read_yaml(candidate, 'scenario.geometry')
            if not isinstance(config, Mapping):
                raise ValueError(f'scenario.geometry: {spec} must be a mapping')
            return config
    raise ValueError(f'scenario.geometry: file {spec!r} not found beside the scenario or in '
                     f'{config_dir()}')


def _seed_muscles(config: Mapping[str, Any], names: 'list[str]', muscles: Mapping[str, Any]
                  ) -> 'tuple[MuscleGeometry, list[FamilyParams]]':
    """Muscles of a moment-arm geometry file (muscles.yaml): geometry and parameters."""
    params = [muscle_from_mapping(muscles[n], f'scenario.muscles.{n}') for n in names]
    try:
        all_paths = MuscleGeometry.from_config(config)
    except ValueError as err:
        raise ValueError(f'scenario.geometry: {err}') from None
    known = {m.name: m for m in all_paths.muscles}
    for muscle_name in names:
        if muscle_name not in known:
            raise ValueError(f'scenario.muscles.{muscle_name}: no muscle path of that name in '
                             f'the geometry; known: {sorted(known)}'
                             f'{suggestion(muscle_name, set(known))}')
    geometry = MuscleGeometry([known[n] for n in names])
    for n, p in zip(names, params):
        path_l0 = known[n].rest_length_m
        if not math.isclose(path_l0, p.l0, rel_tol=1e-12):
            raise ValueError(f'scenario.muscles.{n}: model L0 = {p.l0} m differs from the '
                             f'geometry rest_length_m = {path_l0} m')
    return geometry, params


def _path_muscles(config: Mapping[str, Any], names: 'list[str]', muscles: Mapping[str, Any],
                  body: BodyConfig) -> 'tuple[MusclePaths, list[FamilyParams]]':
    """Muscles of a path geometry file (lower_limb.yaml): geometry and parameters.

    The paths scaled to the subject, the parameters with the per-muscle
    defaults of the file (module docstring).
    """
    known = config.get('muscles')
    known = sorted(known) if isinstance(known, Mapping) else []
    for n in names:
        if n not in known:
            raise ValueError(f'scenario.muscles.{n}: no muscle path of that name in the '
                             f'geometry; known: {known}{suggestion(n, set(known))}')
    try:
        geometry = PathGeometry.from_config(
            select(config, names), Anthropometry.from_subject(body.height_m, body.mass_kg))
        defaults = default_parameters(geometry)
    except ValueError as err:
        raise ValueError(f'scenario.geometry: {err}') from None
    params = []
    for n, default in zip(names, defaults):
        where = f'scenario.muscles.{n}'
        spec = dict(muscles[n])
        anatomy = n.split('_', 1)[1]
        kind = spec.pop('type', anatomy)
        if kind != anatomy:
            raise ValueError(f'{where}.type: {kind!r} is not this muscle; a muscle of a path '
                             f'geometry takes its type from its name ({anatomy!r}), or leave '
                             f'type out')
        own = spec.get('params') or {}
        if not isinstance(own, Mapping):
            raise ValueError(f'{where}.params: must be a mapping of parameter names to values, '
                             f'got {own!r}')
        base = (default.overrides() if spec.get('model', 'demar') == 'demar'
                else {'l0': default.l0})
        spec['params'] = {**base, **own}
        params.append(muscle_from_mapping(spec, where))
    return MusclePaths(geometry, [p.l0 for p in params]), params


def read_yaml(path: 'str | Path', what: str = 'scenario') -> Any:
    """Parse the YAML of a file; ValueError (not a traceback) if unreadable or malformed."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as err:
        raise ValueError(f'{what}: cannot read {path}: {err.strerror}'
                         f'{_similar_file(Path(path))}') from None
    return parse_yaml(text, f'{what} {path}')


def _similar_file(path: Path) -> str:
    """'; did you mean DIR/NAME?' for a missing file with a close name in its directory."""
    if path.exists() or not path.parent.is_dir():
        return ''
    names = sorted(p.name for p in path.parent.iterdir() if p.is_file())
    close = difflib.get_close_matches(path.name, names, n=1, cutoff=0.6)
    return f'; did you mean {path.parent / close[0]}?' if close else ''


def parse_yaml(text: str, what: str = 'scenario') -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(err, 'problem', None) or str(err)
        raise ValueError(f'{what}: malformed YAML{where}: {problem}') from None


def read_recorded_emg(path: Path, topic: str) -> list:
    """Return the fes_sim_msgs/Emg messages of ``topic`` in the recording ``path``.

    For a voluntary drive's ``recording`` (:meth:`fes_sim.recording.Recording.emg`).
    """
    from fes_sim.recording import Recording
    with Recording.open(path) as rec:
        return rec.emg(topic)


def from_mapping(data: Any, base_dir: 'str | Path | None' = None) -> Scenario:
    """Validate a scenario mapping; ValueError names the first bad key."""
    if not isinstance(data, Mapping):
        raise ValueError(f'scenario: must be a mapping of keys, got {type(data).__name__}')
    for key in data:
        if key not in TOP_KEYS:
            raise ValueError(f'scenario: unknown key {key!r}{suggestion(str(key), TOP_KEYS)}')
    for key in sorted(REQUIRED_KEYS):
        if key not in data:
            raise ValueError(f'scenario: missing key {key!r}')
    name = data['name']
    if not isinstance(name, str) or not name:
        raise ValueError(f'scenario.name: must be a non-empty string, got {name!r}')
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ValueError(f'scenario.description: must be a string, got {description!r}')
    duration = _positive(data, 'duration')
    step = _positive(data, 'step', DEFAULT_STEP_S)
    if step > MAX_STEP_S:
        raise ValueError(f'scenario.step: must be <= {MAX_STEP_S} s, got {step!r}')
    if duration < step:
        raise ValueError(f'scenario.duration: must be at least one step ({step} s), '
                         f'got {duration!r}')
    body_data = data.get('body', {})
    cycling = _cycling(data, body_data)
    try:
        body = BodyConfig.from_mapping({**(body_data or {}), 'dt_s': step})
    except (TypeError, ValueError) as err:
        raise ValueError(f'scenario.body: {err}') from None
    if cycling is not None:
        body = body_config_for_ride(cycling, body)
        try:
            check_reach(cycling, Anthropometry.from_subject(body.height_m, body.mass_kg))
        except ValueError as err:
            raise ValueError(f'scenario.{err}') from None
    muscles = data['muscles']
    if not isinstance(muscles, Mapping) or not muscles:
        raise ValueError(f'scenario.muscles: must map muscle names to their settings, '
                         f'got {muscles!r}')
    base = Path(base_dir) if base_dir is not None else config_dir()
    try:
        config = _geometry_config(data.get('geometry', 'muscles.yaml'), base)
    except ValueError as err:
        message = str(err)
        raise ValueError(message if message.startswith('scenario.') else
                         f'scenario.geometry: {message}') from None
    for muscle_name, spec in muscles.items():
        if not isinstance(spec, Mapping):
            raise ValueError(f'scenario.muscles.{muscle_name}: must be a mapping, got {spec!r}')
    names = [str(n) for n in muscles]
    if cycling is not None and 'source' not in config:
        raise ValueError('scenario.geometry: a ride needs muscle paths (geometry: '
                         'lower_limb.yaml): the crank moves the hips and the knees')
    if 'source' in config:
        geometry, params = _path_muscles(config, names, muscles, body)
    else:
        geometry, params = _seed_muscles(config, names, muscles)
    # Every family has the same stimulation limits fields (pw_max_s, i_max_a, f_max_hz).
    blocks = data.get('stimulation', []) or []
    settings = expand(blocks, 'scenario.stimulation')
    pattern = _crank_pattern(blocks, names, params, cycling)
    for s in settings:
        if s.channel in pattern.channels:
            raise ValueError(f'scenario.stimulation: channel {s.channel!r} has a crank_angle '
                             f'window and a timed block; give it one or the other')
    for s in settings:
        if s.channel not in names:
            raise ValueError(f'scenario.stimulation: channel {s.channel!r} is not a scenario '
                             f'muscle{suggestion(s.channel, set(names))}; muscles: {names}')
        _check_limits(s, params[names.index(s.channel)])
    external = external_from_mapping(data.get('external'))
    voluntary = tuple(
        voluntary_from_mapping(muscles[n]['voluntary'], n, base,
                               f'scenario.muscles.{n}.voluntary', read_recorded_emg)
        if muscles[n].get('voluntary') is not None else None for n in names)
    if not any(v is not None for v in voluntary):
        voluntary = ()
    if cycling is not None and voluntary:
        raise ValueError('scenario.muscles: a ride has no voluntary drive yet; remove the '
                         'voluntary blocks')
    return Scenario(name, description, duration, step, body, tuple(names), tuple(params),
                    geometry, tuple(settings), dict(data), external, voluntary, cycling,
                    pattern, _m_wave(data.get('m_wave', None), 'm_wave' in data))


def _m_wave(data: Any, given: bool) -> 'MWaveParams | None':
    """Return the ``m_wave`` block's MWaveParams ({} or null: defaults); ValueError names a key."""
    if not given:
        return None
    if data is None:
        data = {}
    known = [f.name for f in dataclass_fields(MWaveParams)]
    if not isinstance(data, Mapping):
        raise ValueError(f'scenario.m_wave: must be a mapping of {", ".join(known)}, '
                         f'got {data!r}')
    refuse_unknown('scenario.m_wave', data, known)
    try:
        return MWaveParams(**dict(data)).validated()
    except ValueError as err:
        raise ValueError(f'scenario.{err}') from None


def _cycling(data: Mapping[str, Any], body_data: Any) -> 'CyclingConfig | None':
    """Return the scenario's ride (None without a ``cycling`` key); ValueError names a key."""
    if 'cycling' not in data:
        return None
    try:
        cycling = cycling_from_mapping(data['cycling'], 'cycling')
    except ValueError as err:
        raise ValueError(f'scenario.{err}') from None
    if isinstance(body_data, Mapping):
        for key in RIDE_BODY_KEYS:
            if key in body_data:
                raise ValueError(f'scenario.body.{key}: a ride decides it (seated, the hip '
                                 f'flexions and the knees moved by the crank); leave it out')
    return cycling


def _crank_pattern(blocks: Any, names: 'list[str]', params: 'list[FamilyParams]',
                   cycling: 'CyclingConfig | None') -> CrankPattern:
    """Return the ``crank_angle`` blocks' stimulation, checked against the muscles' limits."""
    found = [(n, b) for n, b in enumerate(blocks)
             if isinstance(b, Mapping) and b.get('type') == 'crank_angle']
    if not found:
        return CrankPattern()
    if cycling is None:
        raise ValueError(f'scenario.stimulation[{found[0][0]}]: a crank_angle block needs a '
                         f'ride (a cycling block)')
    pattern = pattern_from_blocks(found, 'scenario.stimulation', names)
    for w in pattern.windows:
        _check_limits(w, params[names.index(w.channel)])
    return pattern


def load(path: 'str | Path') -> Scenario:
    """Read and validate a scenario file."""
    path = Path(path)
    return from_mapping(read_yaml(path), path.parent)


def load_text(text: str, base_dir: 'str | Path | None' = None) -> Scenario:
    """Validate a scenario given as YAML text (e.g. from a recording)."""
    return from_mapping(parse_yaml(text), base_dir)
