"""Schema text, type hash and QoS metadata of a ROS 2 topic, as rosbag2 (Jazzy) puts them in MCAP.

Pure Python: reads the ament index (``$AMENT_PREFIX_PATH/share/<pkg>/msg/``)
and never imports rclpy.

``ros2msg`` schema (rosbag2 ``docs/message_definition_encoding.md`` and
``rosbag2_cpp/.../local_message_definition_source.cpp``, branch jazzy): the
top-level ``.msg`` file text as it is on disk, then every message type it
depends on, once, depth first. Each dependency is appended as a newline, a
line of exactly 80 ``=``, a line ``MSG: pkg/Type`` (the type as the field
names it: ``std_msgs/Header``, or ``pkg/Type`` for a same-package type named
bare) and that type's file text. Dependencies of one file are taken in sorted
order (rosbag2 keeps them in a ``std::set``) and are found the way rosbag2
finds them: the type token at the start of each non-comment line.

One deliberate difference: ``wstring`` is a primitive here; rosbag2 (jazzy)
would look for a message called ``wstring`` and fall back to IDL.
"""

from dataclasses import dataclass
import json
import os
from pathlib import Path
import re
from typing import Iterable, Mapping, Optional, Sequence, Union

# The delimiter line rosbag2 writes before each dependency.
SCHEMA_DELIMITER = '=' * 80
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'

# 'foo_msgs/Bar' or 'foo_msgs/msg/Bar' (rosbag2's PACKAGE_TYPENAME_REGEX).
_TYPE_NAME_RE = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$')
# The type token at the start of a line: 'foo_msgs/Bar' in 'foo_msgs/Bar[] bar'
# (rosbag2's MSG_FIELD_TYPE_REGEX).
_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})
# Maximum nesting of message types, as rosbag2's recursion guard.
_MAX_DEPTH = 50

PathLike = Union[str, 'os.PathLike[str]']


def ament_prefixes(prefixes: Optional[Iterable[PathLike]] = None) -> list[Path]:
    """Return the ament prefixes to search: ``prefixes``, else ``$AMENT_PREFIX_PATH``.

    Raises ValueError when neither gives a prefix.
    """
    if prefixes is None:
        value = os.environ.get('AMENT_PREFIX_PATH', '')
        result = [Path(p) for p in value.split(os.pathsep) if p]
        if not result:
            raise ValueError('AMENT_PREFIX_PATH is not set: cannot find message definitions '
                             '(source scripts/env.sh, or pass prefixes=)')
        return result
    return [Path(p) for p in prefixes]


def split_type_name(type_name: str) -> tuple[str, str]:
    """Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, Type)``; ValueError otherwise."""
    match = _TYPE_NAME_RE.match(type_name)
    if not match:
        raise ValueError(f'message type {type_name!r}: expected pkg/msg/Type (or pkg/Type)')
    return match.group(1), match.group(2)


def full_type_name(type_name: str) -> str:
    """``pkg/msg/Type`` for ``pkg/Type`` or ``pkg/msg/Type``."""
    package, name = split_type_name(type_name)
    return f'{package}/msg/{name}'


def interface_file(type_name: str, suffix: str,
                   prefixes: Optional[Iterable[PathLike]] = None) -> Path:
    """Path of ``share/<pkg>/msg/<Type><suffix>`` in the first prefix that has it.

    suffix: ``'.msg'`` or ``'.json'``. Raises ValueError naming the type and the
    prefixes searched.
    """
    package, name = split_type_name(type_name)
    searched = ament_prefixes(prefixes)
    for prefix in searched:
        path = prefix / 'share' / package / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    raise ValueError(f'message type {type_name!r}: no share/{package}/msg/{name}{suffix} in '
                     f'the ament prefixes {[str(p) for p in searched]}')


def msg_dependencies(text: str, package: str) -> list[str]:
    """Message types a ``.msg`` text uses, sorted, as written (bare names get ``package/``)."""
    found = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        token = match.group(1)
        if token in PRIMITIVE_TYPES:
            continue
        found.add(token if '/' in token else f'{package}/{token}')
    return sorted(found)


def ros2msg_schema(type_name: str, prefixes: Optional[Iterable[PathLike]] = None) -> str:
    """Build the rosbag2 ``ros2msg`` schema text of ``type_name`` (see the module docstring).

    Raises ValueError if a definition is missing or the types nest too deeply.
    """
    texts: dict[str, str] = {}

    def load(name: str) -> str:
        if name not in texts:
            path = interface_file(name, '.msg', prefixes)
            texts[name] = path.read_bytes().decode('utf-8')
        return texts[name]

    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth > _MAX_DEPTH:
            raise ValueError(f'message type {type_name!r}: definitions nest deeper than '
                             f'{_MAX_DEPTH} levels (a cycle?)')
        text = load(name)
        parts = [text]
        for dep in msg_dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                parts.append(f'\n{SCHEMA_DELIMITER}\nMSG: {dep}\n')
                parts.append(append(dep, depth + 1))
        return ''.join(parts)

    return append(type_name, 1)


def type_hash(type_name: str, prefixes: Optional[Iterable[PathLike]] = None) -> str:
    """Return the ``RIHS01_...`` type description hash of ``type_name`` (its ``.json``)."""
    full = full_type_name(type_name)
    path = interface_file(type_name, '.json', prefixes)
    try:
        data = json.loads(path.read_text(encoding='utf-8'))
        for entry in data['type_hashes']:
            if entry['type_name'] == full:
                return str(entry['hash_string'])
    except (ValueError, KeyError, TypeError) as err:
        raise ValueError(f'{path}: not a type description file ({err})') from None
    raise ValueError(f'{path}: no type_hashes entry for {full}')


# Durations are (sec, nsec). rmw's RMW_DURATION_INFINITE, which Fast DDS reports
# for an unset deadline, lifespan or lease: rosbag2 records exactly this.
DURATION_INFINITE = (9223372036, 854775807)
HISTORY_POLICIES = ('system_default', 'keep_last', 'keep_all', 'unknown')
RELIABILITY_POLICIES = ('system_default', 'reliable', 'best_effort', 'best_available',
                        'unknown')
DURABILITY_POLICIES = ('system_default', 'transient_local', 'volatile', 'best_available',
                       'unknown')
LIVELINESS_POLICIES = ('system_default', 'automatic', 'manual_by_topic', 'best_available',
                       'unknown')


@dataclass(frozen=True)
class QosProfile:
    """An offered QoS profile as rosbag2 (bag format 9) records it.

    Policy names are rmw's strings (``rmw_qos_*_policy_to_str``); durations are
    ``(sec, nsec)``. The defaults are what a default rclpy publisher (depth 10)
    offers over Fast DDS.
    """

    reliability: str = 'reliable'
    durability: str = 'volatile'
    history: str = 'keep_last'
    depth: int = 10
    deadline: tuple[int, int] = DURATION_INFINITE
    lifespan: tuple[int, int] = DURATION_INFINITE
    liveliness: str = 'automatic'
    liveliness_lease_duration: tuple[int, int] = DURATION_INFINITE
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for field, allowed in (('reliability', RELIABILITY_POLICIES),
                               ('durability', DURABILITY_POLICIES),
                               ('history', HISTORY_POLICIES),
                               ('liveliness', LIVELINESS_POLICIES)):
            value = getattr(self, field)
            if value not in allowed:
                raise ValueError(f'QosProfile.{field}: {value!r} is not one of {allowed}')
        if not isinstance(self.depth, int) or isinstance(self.depth, bool) or self.depth < 0:
            raise ValueError(f'QosProfile.depth: must be an integer >= 0, got {self.depth!r}')
        for field in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            value = getattr(self, field)
            if (len(value) != 2 or any(not isinstance(v, int) or v < 0 for v in value)
                    or value[1] >= 10**9 and tuple(value) != DURATION_INFINITE):
                raise ValueError(f'QosProfile.{field}: expected (sec, nsec) with integers >= 0 '
                                 f'and nsec < 1e9, got {value!r}')

    def as_dict(self) -> dict:
        """Return the profile as the mapping bag format 9 stores (keys in rosbag2's order)."""
        def duration(value: tuple[int, int]) -> dict:
            return {'sec': int(value[0]), 'nsec': int(value[1])}

        return {
            'history': self.history,
            'depth': int(self.depth),
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': duration(self.deadline),
            'lifespan': duration(self.lifespan),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': duration(self.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(self.avoid_ros_namespace_conventions),
        }


# QoS of /clock, as nodes with use_sim_time subscribe to it: best effort, depth 1.
CLOCK_QOS = QosProfile(reliability='best_effort', depth=1)


def offered_qos_profiles_yaml(profiles: Union[QosProfile, Sequence[QosProfile]]) -> str:
    """Return the ``offered_qos_profiles`` channel metadata (bag format 9), like YAML::Dump.

    An empty sequence gives ``''``, as rosbag2 writes for a topic without offers.
    """
    if isinstance(profiles, QosProfile):
        profiles = [profiles]
    if not profiles:
        return ''
    return dump_yaml([p.as_dict() for p in profiles])


# Plain scalars that a YAML 1.1/1.2 reader would not read back as the same string.
_PLAIN_RE = re.compile(r'^[A-Za-z_/.][A-Za-z0-9_./-]*$')
_RESERVED = frozenset({'true', 'false', 'yes', 'no', 'on', 'off', 'null', 'y', 'n', '~'})


def _scalar(value: object) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _PLAIN_RE.match(text) and text.lower() not in _RESERVED:
        return text
    # A JSON string is a valid YAML double-quoted scalar.
    return json.dumps(text)


def _dump_item(key: str, value: object, indent: int, lines: list[str]) -> None:
    pad = ' ' * indent
    if isinstance(value, Mapping):
        if not value:
            lines.append(f'{pad}{key}: ~')
            return
        lines.append(f'{pad}{key}:')
        for k, v in value.items():
            _dump_item(str(k), v, indent + 2, lines)
    elif isinstance(value, (list, tuple)):
        if not value:
            lines.append(f'{pad}{key}:')
            lines.append(f'{pad}  []')
            return
        lines.append(f'{pad}{key}:')
        _dump_sequence(value, indent + 2, lines)
    else:
        lines.append(f'{pad}{key}: {_scalar(value)}')


def _dump_sequence(items: Sequence[object], indent: int, lines: list[str]) -> None:
    pad = ' ' * indent
    for item in items:
        if isinstance(item, Mapping) and item:
            start = len(lines)
            for k, v in item.items():
                _dump_item(str(k), v, indent + 2, lines)
            # The first key goes on the dash line.
            lines[start] = f'{pad}- {lines[start][indent + 2:]}'
        elif isinstance(item, (list, tuple)) and item:
            start = len(lines)
            _dump_sequence(item, indent + 2, lines)
            lines[start] = f'{pad}- {lines[start][indent + 2:]}'
        else:
            if isinstance(item, Mapping):
                text = '~'
            elif isinstance(item, (list, tuple)):
                text = '[]'
            else:
                text = _scalar(item)
            lines.append(f'{pad}- {text}')


def dump_yaml(value: object) -> str:
    """Block-style YAML of mappings, sequences and scalars, laid out like yaml-cpp's Dump.

    No trailing newline, as ``YAML::Dump``. Mapping keys keep their order.
    """
    lines: list[str] = []
    if isinstance(value, Mapping):
        if not value:
            return '{}'
        for k, v in value.items():
            _dump_item(str(k), v, 0, lines)
    elif isinstance(value, (list, tuple)):
        if not value:
            return '[]'
        _dump_sequence(value, 0, lines)
    else:
        return _scalar(value)
    return '\n'.join(lines)
