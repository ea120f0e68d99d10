"""The rule the package tree states, checked on the imports of every module of fes_sim.

- Nothing outside ``fes_sim/ros/`` and ``fes_sim/cli/`` imports rclpy or a
  rosidl message package (those need a sourced ROS 2 and belong to the ROS
  layer); the old-path re-export modules under ``fes_sim/nodes/`` point
  into ``fes_sim/ros/`` and count as part of it.
- ``fes_sim/recording/`` never imports ``fes_sim/ros/`` (nor ``fes_sim/cli/``).
- No module imports another module's ``_private`` name (nor a ``_private`` module).

Static imports only (``import`` and ``from ... import``, at any depth of a
function); the one ``importlib`` call of :mod:`fes_sim.recording.replay_plan`
loads the generated message module of a recorded type, never rclpy.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / 'fes_sim'

# Top-level packages of the ROS layer: rclpy itself and the rosidl-generated
# packages (message modules, and rcl_interfaces for parameter descriptors).
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'rosgraph_msgs',
                'builtin_interfaces', 'std_msgs', 'sensor_msgs', 'geometry_msgs',
                'tf2_msgs', 'diagnostic_msgs', 'fes_sim_msgs'}
ROS_LAYERS = ('fes_sim.ros', 'fes_sim.cli', 'fes_sim.nodes')


def module_name(path: Path) -> str:
    """Return the dotted name of the module at ``path`` under fes_sim/."""
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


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


def within(module: str, layer: str) -> bool:
    """Whether ``module`` is ``layer`` or inside it."""
    return module == layer or module.startswith(layer + '.')


def violations(source: str, module: str) -> list[str]:
    """List what the imports of ``module`` (its ``source``) break of the rule, one line each."""
    found = []
    in_ros_layer = any(within(module, layer) for layer in ROS_LAYERS)
    for line, imported, name in imports_of(source, module):
        where = f'{module}:{line}'
        if not in_ros_layer and imported.split('.')[0] in ROS_PACKAGES:
            found.append(f'{where} imports {imported} outside fes_sim.ros and fes_sim.cli')
        targets = [imported] + ([f'{imported}.{name}'] if name else [])
        if within(module, 'fes_sim.recording') and any(
                within(t, 'fes_sim.ros') or within(t, 'fes_sim.cli') for t in targets):
            found.append(f'{where}: fes_sim.recording imports {targets[-1]}')
        if imported.startswith('fes_sim'):
            private_module = any(part.startswith('_') and not part.startswith('__')
                                 for part in imported.split('.'))
            private_name = name.startswith('_') and not name.startswith('__')
            if private_module or private_name:
                found.append(f'{where} imports the private {name or imported} of {imported}')
    return found


def all_modules() -> list[Path]:
    """Every Python module of the fes_sim package."""
    return sorted(p for p in PACKAGE.rglob('*.py') if '__pycache__' not in p.parts)


def test_the_package_has_modules_in_every_layer():
    names = {module_name(p) for p in all_modules()}
    for layer in ('fes_sim.muscle', 'fes_sim.body', 'fes_sim.stimulation', 'fes_sim.scenario',
                  'fes_sim.sim', 'fes_sim.wire', 'fes_sim.recording', 'fes_sim.ros',
                  'fes_sim.ros.nodes', 'fes_sim.cli'):
        assert layer in names


@pytest.mark.parametrize('path', all_modules(), ids=lambda p: module_name(p))
def test_every_module_keeps_to_the_layer_rule(path):
    assert violations(path.read_text(encoding='utf-8'), module_name(path)) == []


@pytest.mark.parametrize('module, source, broken', [
    ('fes_sim.sim.engine', 'import rclpy\n', 'imports rclpy outside'),
    ('fes_sim.muscle.kernel', 'def f():\n    from rclpy.node import Node\n', 'rclpy.node'),
    ('fes_sim.wire.layout', 'from fes_sim_msgs.msg import MuscleStates\n', 'fes_sim_msgs.msg'),
    ('fes_sim.recording.reader', 'from fes_sim.ros import common\n', 'fes_sim.ros.common'),
    ('fes_sim.recording.reader', 'from fes_sim.ros.run_plan import layout\n', 'run_plan'),
    ('fes_sim.recording.reader', 'from ..ros import dds\n', 'fes_sim.ros.dds'),
    ('fes_sim.sim.engine', 'from fes_sim.body.geometry import _matvec\n', 'private _matvec'),
    ('fes_sim.ros.nodes.body', 'from fes_sim.ros import _helpers\n', 'private _helpers'),
    ('fes_sim.cli.main', 'from fes_sim.ros._common import declare\n', 'fes_sim.ros._common'),
])
def test_a_module_that_breaks_the_rule_is_named(module, source, broken):
    found = violations(source, module)
    assert len(found) == 1 and broken in found[0] and module in found[0]


@pytest.mark.parametrize('module, source', [
    ('fes_sim.ros.nodes.body', 'import rclpy\nfrom fes_sim_msgs.msg import MuscleStates\n'),
    ('fes_sim.cli.main', 'def f():\n    from rclpy.node import Node\n'),
    ('fes_sim.recording.reader', 'from fes_sim.wire import layout\nimport numpy\n'),
    ('fes_sim.sim.engine', 'from fes_sim.body.geometry import matvec\n'),
    ('fes_sim.nodes.body', 'from fes_sim.ros.nodes.body import main\n'),
])
def test_imports_the_rule_allows_pass(module, source):
    assert violations(source, module) == []
