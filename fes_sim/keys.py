"""Checks every configuration loader shares: unknown keys, named, with a near miss.

Scenario files, sweep files, the ride and contact blocks and node settings all
refuse a key they do not know the same way::

    scenario.cycling.load: unknown key 'mass_kilos' for a trike load (did you mean
    'mass_kg'?); allowed: ...
"""

import difflib
from typing import Any, Iterable, Mapping, Sequence


def suggestion(key: str, allowed: Iterable[str]) -> str:
    """Return ' (did you mean X?)' for a near miss of ``key`` among ``allowed``, else ''.

    A near miss: the closest by :func:`difflib.get_close_matches`, else the
    first allowed name that ``key`` begins (a shortened form: ``friction`` for
    ``friction_coefficient``).
    """
    names = sorted(allowed)
    close = (difflib.get_close_matches(key, names, n=1)
             or [name for name in names if key and name.startswith(key)][:1])
    return f' (did you mean {close[0]!r}?)' if close else ''


def refuse_unknown(where: str, data: Iterable[Any], allowed: Sequence[str] | set[str],
                   what: str = '') -> None:
    """Raise ValueError naming the first key of ``data`` not in ``allowed``.

    The message: ``{where}: unknown key 'k'{what} (did you mean 'x'?); allowed:
    a, b, c`` (``what`` e.g. ``' for a trike load'``; the allowed keys in
    order, sorted if a set).
    """
    for key in data:
        if key not in allowed:
            names = sorted(allowed) if isinstance(allowed, (set, frozenset)) else list(allowed)
            raise ValueError(f'{where}: unknown key {key!r}{what}'
                             f'{suggestion(str(key), names)}; allowed: {", ".join(names)}')


def typed_block(where: str, block: Any, keys_by_type: Mapping[str, set[str]],
                what: str) -> str:
    """Return the ``type`` of a block whose keys depend on it, after checking its keys.

    ``keys_by_type``: each type's allowed keys (``type`` among them); ``what``
    names the block in messages (``load``: "unknown key 'x' for a trike load").
    """
    if not isinstance(block, Mapping):
        raise ValueError(f'{where}: must be a mapping with a type, got {block!r}')
    kind = block.get('type')
    if kind not in keys_by_type:
        raise ValueError(f'{where}.type: must be one of {sorted(keys_by_type)}, got {kind!r}')
    refuse_unknown(where, block, keys_by_type[kind], f' for a {kind} {what}')
    return kind
