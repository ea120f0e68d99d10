"""The lower-limb file (``config/lower_limb.yaml``): reading, checking, mapping to Human 36.

:func:`read_config` reads the file, :func:`select` keeps some of its
muscles, :func:`parse_paths` turns the mapping into the path model
(:mod:`fes_sim.body.paths.model`) on one subject's segments; every field is
checked and a ValueError names it. Sources of the data: OpenSim gait2392,
Delp et al. 1990, IEEE TBME 37:757 (the file says which values come from
where).

Source frames to Human 36 frames: OpenSim's body frames are x forward, y up,
z right; Human 36's (REP 103) x forward, y left, z up, so a right-side point
(x, y, z) maps to (x, -z, y) (a proper rotation), then scales with the
segment (pelvis: hip width; femur: hip centre to knee centre; tibia and
foot: knee centre to ankle centre; ratios Human 36 / source). The left leg is
the mirror image (y -> -y) of the right; the Human 36 left-leg joint axes are
mirrored too, so the same joint angles give the same lengths on both sides.
"""

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from fes_sim.body.anthropometry import Anthropometry, SIDES
from fes_sim.body.paths.kernels import MAX_POINTS
from fes_sim.body.paths.model import (MusclePathSpec, MuscleProperties, PathPoint,
                                      SegmentScales, SourceModel)
from fes_sim.body.paths.spline import fmm_spline, JointFunction
from fes_sim.files import config_dir

DEFAULT_CONFIG = config_dir() / 'lower_limb.yaml'
# Source body -> Human 36 segment (without the side prefix).
SOURCE_BODIES = {'pelvis': 'pelvis', 'femur': 'thigh', 'tibia': 'shank', 'calcn': 'foot'}
# Source coordinate -> (Human 36 joint without side, sign: h36 angle = sign * source angle).
# gait2392's knee_angle is negative in flexion; hip_flexion and ankle_angle
# (dorsiflexion) are positive the same way as Human 36's.
SOURCE_COORDINATES = {'knee_angle': ('knee', -1.0), 'hip_flexion': ('hip_flexion', 1.0),
                      'ankle_angle': ('ankle_dorsiflexion', 1.0)}
# OpenSim (x forward, y up, z right) -> Human 36 (x forward, y left, z up).
SOURCE_TO_BODY = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
MIRROR = np.array([1.0, -1.0, 1.0])

MUSCLE_KEYS = ('heads_n', 'path_of', 'max_isometric_force_n', 'optimal_fibre_length_m',
               'tendon_slack_length_m', 'pennation_at_optimal_rad', 'points', 'mirror_of')


def read_config(path: 'str | Path' = DEFAULT_CONFIG) -> Mapping[str, Any]:
    """Read the lower-limb YAML file as a mapping."""
    import yaml   # only needed for files
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, Mapping):
        raise ValueError(f'{path}: the lower-limb file must be a mapping')
    return data


def select(geometry_config: Mapping[str, Any], names: Sequence[str]) -> dict[str, Any]:
    """Return the lower-limb mapping with only the muscles ``names``, in that order.

    A mirrored muscle (``mirror_of``) takes the data of the muscle it mirrors,
    so the selection needs no other muscle. ValueError names an unknown muscle.
    """
    muscles = geometry_config.get('muscles')
    if not isinstance(muscles, Mapping):
        raise ValueError('muscles must map muscle names to their paths')
    chosen = {}
    for name in names:
        if name not in muscles:
            raise ValueError(f'no muscle path {name!r}; known: {sorted(muscles)}')
        data = muscles[name]
        if isinstance(data, Mapping) and 'mirror_of' in data:
            other = data['mirror_of']
            if other not in muscles:
                raise ValueError(f'muscles.{name}.mirror_of {other!r} must name a muscle given '
                                 f'in full')
            data = muscles[other]
        chosen[name] = data
    return {**geometry_config, 'muscles': chosen}


def number(where: str, value: Any) -> float:
    """Return ``value`` as a float; ValueError naming ``where`` unless a finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{where} must be a number, got {value!r}')
    if not math.isfinite(float(value)):
        raise ValueError(f'{where} must be finite, got {value!r}')
    return float(value)


def _vector(where: str, value: Any, n: int = 3) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ValueError(f'{where} must be a list of {n} numbers, got {value!r}')
    return tuple(number(f'{where}[{i}]', x) for i, x in enumerate(value))


def _numbers(where: str, value: Any) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or not value:
        raise ValueError(f'{where} must be a non-empty list of numbers, got {value!r}')
    return tuple(number(f'{where}[{i}]', x) for i, x in enumerate(value))


def _mapping(where: str, value: Any, keys: Sequence[str], required: Sequence[str]) -> Mapping:
    if not isinstance(value, Mapping):
        raise ValueError(f'{where} must be a mapping, got {value!r}')
    for key in value:
        if key not in keys:
            raise ValueError(f'{where}.{key} unknown; known: {", ".join(sorted(keys))}')
    for key in required:
        if key not in value:
            raise ValueError(f'{where}.{key} is missing')
    return value


def _parse_spline(where: str, data: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    data = _mapping(where, data, ('knots', 'values'), ('knots', 'values'))
    knots = _numbers(f'{where}.knots', data['knots'])
    values = _numbers(f'{where}.values', data['values'])
    fmm_spline(knots, values, where)   # validates
    return knots, values


def parse_source(data: Any) -> SourceModel:
    """Parse the ``source`` mapping of the lower-limb file; ValueError names the field."""
    keys = ('model', 'file', 'citation', 'mass_kg', 'hip_midpoint_m', 'hip_width_m',
            'tibia_length_m', 'talus_to_calcn_m', 'knee_translation')
    # ankle_axis: used only by fes_sim.body.gait2392 (the validation reference).
    data = _mapping('source', data, keys + ('ankle_axis',), keys[3:])
    knee = _mapping('source.knee_translation', data['knee_translation'], ('x', 'y'), ('x', 'y'))
    mass = number('source.mass_kg', data['mass_kg'])
    width = number('source.hip_width_m', data['hip_width_m'])
    tibia = number('source.tibia_length_m', data['tibia_length_m'])
    for name, value in (('mass_kg', mass), ('hip_width_m', width), ('tibia_length_m', tibia)):
        if value <= 0.0:
            raise ValueError(f'source.{name} must be > 0, got {value!r}')
    return SourceModel(str(data.get('model', '')), mass,
                       _vector('source.hip_midpoint_m', data['hip_midpoint_m']),  # type: ignore
                       width, tibia,
                       _vector('source.talus_to_calcn_m',  # type: ignore
                               data['talus_to_calcn_m']),
                       _parse_spline('source.knee_translation.x', knee['x']),
                       _parse_spline('source.knee_translation.y', knee['y']))


def _map_point(body: str, location: Sequence[float], source: SourceModel,
               scales: SegmentScales) -> np.ndarray:
    """Map a right-side source point in its body frame to the Human 36 segment frame (m)."""
    p = np.asarray(location, dtype=float)
    if body == 'pelvis':
        p = p - np.asarray(source.hip_midpoint_m)
    elif body == 'tibia':
        pass   # the tibia origin is the knee centre of the path chain (with its translation)
    elif body == 'calcn':
        p = p + np.asarray(source.talus_to_calcn_m)   # talus origin = ankle centre
    return scales.of(body) * (SOURCE_TO_BODY @ p)


def _parse_point(where: str, data: Any, side: str, source: SourceModel,
                 scales: SegmentScales) -> PathPoint:
    keys = ('body', 'location_m', 'active_when', 'range_rad', 'moving_with', 'x', 'y', 'z')
    data = _mapping(where, data, keys, ('body',))
    body = data['body']
    if body not in SOURCE_BODIES:
        raise ValueError(f'{where}.body {body!r} unknown; known: {", ".join(SOURCE_BODIES)}')
    segment = SOURCE_BODIES[body]
    segment = segment if segment == 'pelvis' else f'{side}_{segment}'
    mirror = MIRROR if side == 'left' else np.ones(3)
    active = None
    if 'active_when' in data or 'range_rad' in data:
        coord = data.get('active_when')
        if coord not in SOURCE_COORDINATES:
            raise ValueError(f'{where}.active_when {coord!r} unknown; known: '
                             f'{", ".join(SOURCE_COORDINATES)}')
        low, high = _vector(f'{where}.range_rad', data.get('range_rad'), 2)
        if low > high:
            raise ValueError(f'{where}.range_rad must be [lower, upper], got {[low, high]}')
        joint, sign = SOURCE_COORDINATES[coord]
        bounds = sorted((sign * low, sign * high))
        active = (f'{side}_{joint}', bounds[0], bounds[1])
    if 'moving_with' in data:
        coord = data['moving_with']
        if coord not in SOURCE_COORDINATES:
            raise ValueError(f'{where}.moving_with {coord!r} unknown; known: '
                             f'{", ".join(SOURCE_COORDINATES)}')
        if 'location_m' in data:
            raise ValueError(f'{where}: a moving point has x, y, z splines, not location_m')
        joint, sign = SOURCE_COORDINATES[coord]
        splines = [_parse_spline(f'{where}.{axis}', data.get(axis)) for axis in 'xyz']
        offset = _map_point(body, (0.0, 0.0, 0.0), source, scales)
        # H36 axis k takes source axis src[k] with sign sgn[k] (rows of SOURCE_TO_BODY).
        functions = []
        for k in range(3):
            src = int(np.flatnonzero(SOURCE_TO_BODY[k])[0])
            gain = scales.of(body) * SOURCE_TO_BODY[k, src] * mirror[k]
            knots, values = splines[src]
            functions.append(JointFunction(f'{side}_{joint}', knots, values, sign, gain,
                                           offset[k] * mirror[k]))
        return PathPoint(segment, (0.0, 0.0, 0.0), tuple(functions), active)  # type: ignore
    if 'location_m' not in data:
        raise ValueError(f'{where}.location_m is missing')
    position = _map_point(body, _vector(f'{where}.location_m', data['location_m']), source,
                          scales) * mirror
    return PathPoint(segment, tuple(float(x) for x in position), None, active)  # type: ignore


def parse_properties(name: str, data: Mapping[str, Any]) -> MuscleProperties:
    """Parse a muscle's properties from its mapping in the lower-limb file."""
    where = f'muscles.{name}'
    f = number(f'{where}.max_isometric_force_n', data.get('max_isometric_force_n'))
    l_opt = number(f'{where}.optimal_fibre_length_m', data.get('optimal_fibre_length_m'))
    l_ts = number(f'{where}.tendon_slack_length_m', data.get('tendon_slack_length_m'))
    penn = number(f'{where}.pennation_at_optimal_rad', data.get('pennation_at_optimal_rad'))
    for key, value in (('max_isometric_force_n', f), ('optimal_fibre_length_m', l_opt),
                       ('tendon_slack_length_m', l_ts)):
        if value <= 0.0:
            raise ValueError(f'{where}.{key} must be > 0, got {value!r}')
    heads = data.get('heads_n')
    if not isinstance(heads, Mapping) or not heads:
        raise ValueError(f'{where}.heads_n must map source muscles to their forces (N)')
    heads = {str(k): number(f'{where}.heads_n.{k}', v) for k, v in heads.items()}
    path_of = data.get('path_of')
    if path_of not in heads:
        raise ValueError(f'{where}.path_of {path_of!r} must be one of heads_n')
    if not math.isclose(sum(heads.values()), f, rel_tol=1e-9, abs_tol=1e-6):
        raise ValueError(f'{where}.max_isometric_force_n {f} differs from the sum of '
                         f'heads_n {sum(heads.values())}')
    return MuscleProperties(name, f, l_opt, l_ts, penn, heads, str(path_of))


def parse_paths(config: Any, anthropometry: Anthropometry
                ) -> tuple[SourceModel, list[MusclePathSpec], list[MuscleProperties]]:
    """Return the source model and each muscle's path and properties, in the file's order.

    config: the lower-limb mapping (``source`` and ``muscles``); the points
    are mapped to the segment frames of ``anthropometry`` (module
    docstring). ValueError names the field.
    """
    if not isinstance(config, Mapping):
        raise ValueError('lower-limb configuration must be a mapping')
    for key in ('source', 'muscles'):
        if key not in config:
            raise ValueError(f'lower-limb configuration: {key} is missing')
    source = parse_source(config['source'])
    scales = SegmentScales.between(source, anthropometry)
    muscles = config['muscles']
    if not isinstance(muscles, Mapping) or not muscles:
        raise ValueError('muscles must map muscle names to their paths')
    paths, props = [], []
    for name, data in muscles.items():
        where = f'muscles.{name}'
        side = str(name).split('_', 1)[0]
        if side not in SIDES:
            raise ValueError(f'{where}: a name starts with right_ or left_')
        data = _mapping(where, data, MUSCLE_KEYS, ())
        if 'mirror_of' in data:
            other = data['mirror_of']
            if other not in muscles or 'mirror_of' in muscles[other]:
                raise ValueError(f'{where}.mirror_of {other!r} must name a muscle given '
                                 f'in full')
            if set(data) != {'mirror_of'}:
                raise ValueError(f'{where}: a mirrored muscle has only mirror_of')
            data = muscles[other]
        points = data.get('points')
        if not isinstance(points, list) or len(points) < 2:
            raise ValueError(f'{where}.points must list at least 2 points')
        if len(points) > MAX_POINTS:
            raise ValueError(f'{where}.points: at most {MAX_POINTS} points')
        paths.append(MusclePathSpec(name, tuple(
            _parse_point(f'{where}.points[{i}]', p, side, source, scales)
            for i, p in enumerate(points))))
        props.append(parse_properties(name, data))
    return source, paths, props
