"""The rule the package tree states, checked on the imports of every module of fes_sim.

- :data:`LAYERS` is the one table of which layer (a package of fes_sim, or a
  module at its top) may import which: an import from one layer into
  another that its row does not name is refused, upward or sideways alike.
  The table has no cycle, so the layers stack, bottom to top: the bottom
  modules (files, exit codes, numba's cache), the wire format, the models
  (muscle, stimulation, body), the recording library beside them, on the
  wire format alone; scenarios (which may take a voluntary drive's EMG from a
  recording), the simulation; identification, sweeps and
  Gymnasium on the simulation; then ROS, then the command line.
- Nothing outside ``fes_sim/ros/`` and ``fes_sim/cli/`` imports rclpy or a
  rosidl message package (those need a sourced ROS 2 and belong to the ROS
  layer).
- No module imports another module's ``_private`` name (nor a ``_private`` module).
- The Gymnasium hook (``fes_sim_gymnasium.py``, run by a ``.pth`` file at every
  interpreter start) imports the standard library only.

Static imports only (``import`` and ``from ... import``, at any depth of a
function); the one ``importlib`` call of :mod:`fes_sim.recording.replay_plan`
loads the generated message module of a recorded type, never rclpy. Every
module imports the package ``fes_sim`` itself first (its ``__init__``, which
imports only the bottom layer): an import of it alone is no edge.
"""

import ast
from pathlib import Path
import sys
from typing import Mapping, Optional, Sequence

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / 'fes_sim'
GYM_HOOK = REPO / 'fes_sim_gymnasium.py'

# Layer -> the layers it may import. A layer is a package of fes_sim or a module at its
# top; 'fes_sim' is the package's own __init__.
LAYERS: dict[str, tuple[str, ...]] = {
    'files': (),
    'keys': (),
    'exit_codes': (),
    'numba_cache': (),
    'fes_sim': ('numba_cache',),
    'wire': (),
    'muscle': ('files', 'keys', 'wire'),
    'stimulation': ('keys', 'muscle'),
    'body': ('files', 'keys'),
    'scenario': ('body', 'files', 'keys', 'muscle', 'recording', 'stimulation'),
    'sim': ('body', 'muscle', 'scenario', 'stimulation', 'wire'),
    'recording': ('files', 'wire'),
    'identify': ('body', 'files', 'keys', 'muscle', 'recording', 'scenario', 'sim', 'stimulation'),
    'sweep': ('body', 'files', 'keys', 'muscle', 'scenario', 'sim', 'stimulation'),
    'gym': ('files', 'muscle', 'scenario', 'sim', 'stimulation'),
    'ros': ('body', 'exit_codes', 'files', 'gym', 'muscle', 'numba_cache', 'recording',
            'scenario', 'sim', 'stimulation', 'wire'),
    'cli': ('body', 'exit_codes', 'files', 'gym', 'identify', 'muscle', 'recording', 'ros',
            'scenario', 'sim', 'stimulation', 'sweep', 'wire'),
}

# Top-level packages of the ROS layer: rclpy itself and the rosidl-generated
# packages (message modules, and rcl_interfaces for parameter descriptors).
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'rosgraph_msgs',
                'builtin_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
                'tf2_msgs', 'diagnostic_msgs', 'fes_sim_msgs'}
ROS_LAYERS = ('ros', 'cli')


def module_name(path: Path) -> str:
    """Return the dotted name of the module at ``path`` under fes_sim/."""
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def layer_of(module: str) -> Optional[str]:
    """Return the layer of a module of fes_sim (its package under fes_sim), None outside."""
    parts = module.split('.')
    if parts[0] != 'fes_sim':
        return None
    return parts[1] if len(parts) > 1 else 'fes_sim'


def imports_of(source: str, module: str) -> list[tuple[int, str, str]]:
    """(line, imported module, imported name or '') of every import in ``source``."""
    found = []
    package = module if module.count('.') == 0 else module.rsplit('.', 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name, '') for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            found += [(node.lineno, base, alias.name) for alias in node.names]
    return found


def imported_module(imported: str, name: str) -> str:
    """Return the module an import loads: ``from fes_sim import sim`` loads fes_sim.sim."""
    if imported == 'fes_sim' and name and ((PACKAGE / name).is_dir()
                                           or (PACKAGE / f'{name}.py').is_file()):
        return f'fes_sim.{name}'
    return imported


def violations(source: str, module: str,
               layers: Mapping[str, Sequence[str]] = LAYERS) -> list[str]:
    """List what the imports of ``module`` (its ``source``) break of the rule, one line each."""
    found = []
    layer = layer_of(module)
    for line, imported, name in imports_of(source, module):
        where = f'{module}:{line}'
        if layer not in ROS_LAYERS and imported.split('.')[0] in ROS_PACKAGES:
            found.append(f'{where} imports {imported} outside fes_sim.ros and fes_sim.cli')
        target = imported_module(imported, name)
        target_layer = layer_of(target)
        if target_layer not in (None, 'fes_sim', layer):
            if layer not in layers:
                found.append(f'{where}: layer {layer!r} is not in the table LAYERS')
            elif target_layer not in layers[layer]:
                found.append(f'{where}: layer {layer} may not import {target_layer} '
                             f'({target}); it imports {", ".join(layers[layer]) or "none"}')
        if imported.startswith('fes_sim'):
            private_module = any(part.startswith('_') and not part.startswith('__')
                                 for part in imported.split('.'))
            private_name = name.startswith('_') and not name.startswith('__')
            if private_module or private_name:
                found.append(f'{where} imports the private {name or imported} of {imported}')
    return found


def cycle_in(layers: Mapping[str, Sequence[str]]) -> list[str]:
    """Return a cycle of the table (its layers, the first repeated at the end), [] if none."""
    state: dict[str, str] = {}                 # layer -> 'open' (on the path) or 'done'
    path: list[str] = []

    def visit(layer: str) -> list[str]:
        state[layer] = 'open'
        path.append(layer)
        for below in layers.get(layer, ()):
            if state.get(below) == 'open':
                return path[path.index(below):] + [below]
            if below not in state:
                cycle = visit(below)
                if cycle:
                    return cycle
        path.pop()
        state[layer] = 'done'
        return []

    for layer in layers:
        if layer not in state:
            cycle = visit(layer)
            if cycle:
                return cycle
    return []


def all_modules() -> list[Path]:
    """Every Python module of the fes_sim package."""
    return sorted(p for p in PACKAGE.rglob('*.py') if '__pycache__' not in p.parts)


def test_the_table_names_every_layer_of_the_package_and_no_other():
    assert {layer_of(module_name(p)) for p in all_modules()} == set(LAYERS)
    for layer, below in LAYERS.items():
        assert set(below) <= set(LAYERS) and layer not in below, layer


def test_the_table_has_no_cycle():
    assert cycle_in(LAYERS) == []


@pytest.mark.parametrize('layers, cycle', [
    ({'a': ('b',), 'b': ('a',)}, ['a', 'b', 'a']),
    ({'a': ('b',), 'b': ('c',), 'c': ('b',)}, ['b', 'c', 'b']),
    ({'a': ('b', 'c'), 'b': ('c',), 'c': ()}, []),
])
def test_a_cycle_in_a_table_is_found(layers, cycle):
    assert cycle_in(layers) == cycle


def test_an_upward_row_makes_the_table_a_cycle():
    cycle = cycle_in({**LAYERS, 'wire': ('cli',)})
    assert cycle[0] == cycle[-1] == 'wire' and 'cli' in cycle


@pytest.mark.parametrize('path', all_modules(), ids=lambda p: module_name(p))
def test_every_module_keeps_to_the_layer_rule(path):
    assert violations(path.read_text(encoding='utf-8'), module_name(path)) == []


def test_the_gymnasium_hook_imports_only_the_standard_library():
    # It runs at every interpreter start; Gymnasium itself only once it is imported.
    imported = {m.split('.')[0] for _, m, _ in imports_of(GYM_HOOK.read_text(), 'hook')}
    assert imported - {'gymnasium'} <= set(sys.stdlib_module_names)


@pytest.mark.parametrize('module, source, broken', [
    # rclpy and the message packages outside the ROS layer
    ('fes_sim.sim.engine', 'import rclpy\n', 'imports rclpy outside'),
    ('fes_sim.muscle.kernel', 'def f():\n    from rclpy.node import Node\n', 'rclpy.node'),
    ('fes_sim.wire.layout', 'from fes_sim_msgs.msg import MuscleStates\n', 'fes_sim_msgs.msg'),
    # upward
    ('fes_sim.muscle.kernel', 'from fes_sim.sim.engine import run\n',
     'layer muscle may not import sim (fes_sim.sim.engine)'),
    ('fes_sim.recording.reader', 'from fes_sim.ros.run_plan import layout\n',
     'layer recording may not import ros'),
    ('fes_sim.recording.reader', 'from ..ros import dds\n', 'may not import ros (fes_sim.ros)'),
    ('fes_sim.recording.provenance', 'from fes_sim import sim\n',
     'layer recording may not import sim (fes_sim.sim)'),
    ('fes_sim.ros.player', 'from fes_sim.cli.main import main\n',
     'layer ros may not import cli'),
    ('fes_sim.files', 'import fes_sim.exit_codes\n', 'layer files may not import exit_codes'),
    # sideways: siblings the table does not connect
    ('fes_sim.sweep.case', 'from fes_sim.identify import fit\n',
     'layer sweep may not import identify'),
    ('fes_sim.gym.env', 'def f():\n    from fes_sim.recording import Recording\n',
     'layer gym may not import recording'),
    ('fes_sim.recording.reader', 'from fes_sim.scenario import load\n',
     'layer recording may not import scenario'),
    # private names and modules
    ('fes_sim.sim.engine', 'from fes_sim.body.geometry import _matvec\n', 'private _matvec'),
    ('fes_sim.ros.nodes.body', 'from fes_sim.ros import _helpers\n', 'private _helpers'),
    ('fes_sim.cli.main', 'from fes_sim.ros._participant import declare\n',
     'fes_sim.ros._participant'),
])
def test_a_module_that_breaks_the_rule_is_named(module, source, broken):
    found = violations(source, module)
    assert len(found) == 1 and broken in found[0] and module in found[0], found


def test_a_layer_not_in_the_table_is_named():
    found = violations('from fes_sim.sim import engine\n', 'fes_sim.plugins.extra')
    assert found == ["fes_sim.plugins.extra:1: layer 'plugins' is not in the table LAYERS"]


@pytest.mark.parametrize('module, source', [
    ('fes_sim.ros.nodes.body', 'import rclpy\nfrom fes_sim_msgs.msg import MuscleStates\n'),
    ('fes_sim.cli.main', 'def f():\n    from rclpy.node import Node\n'),
    ('fes_sim.recording.reader', 'from fes_sim.wire import layout\nimport numpy\n'),
    ('fes_sim.recording.reader', 'from . import scan\nfrom .decode import topic_arrays\n'),
    ('fes_sim.sim.engine', 'from fes_sim.body.geometry import matvec\n'),
    ('fes_sim.sim.engine', 'from fes_sim import scenario\nimport fes_sim\n'),
    ('fes_sim.ros.player', 'from fes_sim.exit_codes import run_command\n'),
    ('fes_sim.cli.main', 'from fes_sim.ros import launcher\nfrom fes_sim.sweep import spec\n'),
    ('fes_sim', 'from fes_sim import numba_cache as _numba_cache\n'),
])
def test_imports_the_rule_allows_pass(module, source):
    assert violations(source, module) == []
