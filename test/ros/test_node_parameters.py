"""Each node declares exactly its table of fes_sim.ros.node_parameters, as the table says.

fes_sim.ros.run_plan.NODE_PARAMETERS (built from the same tables) lets
``fes-sim run --set`` refuse a setting before any process starts (without
rclpy); this checks the tables against what every node really declares,
built in process with a private context: the names and ROS types, the
descriptions, read-only, the ranges and the defaults.
"""

import importlib
from pathlib import Path

import pytest
import rclpy
from rclpy.parameter import Parameter

from fes_sim.ros.node_parameters import (COORDINATOR_PARAMETERS, FROM_SCENARIO, NODE_TABLES,
                                         Param, ParameterType, SCENARIO)
from fes_sim.ros.params import declare_all
from fes_sim.ros.qos import MAX_WINDOW
from fes_sim.ros.run_plan import NODE_PARAMETERS

CONFIG = Path(__file__).resolve().parents[2] / 'config'
ROS_TYPES = {Parameter.Type.BOOL: ParameterType.BOOL,
             Parameter.Type.INTEGER: ParameterType.INTEGER,
             Parameter.Type.DOUBLE: ParameterType.DOUBLE,
             Parameter.Type.STRING: ParameterType.STRING,
             Parameter.Type.STRING_ARRAY: ParameterType.STRING_ARRAY}


def _node(module, context, tmp_path):
    name = module.rsplit('.', 1)[1]
    overrides = [Parameter('scenario', value=str(CONFIG / 'external_control.yaml'))]
    if name == 'recorder':
        overrides.append(Parameter('output', value=str(tmp_path / 'run.mcap')))
    if name == 'live':
        overrides.append(Parameter('port', value=0))        # any free port
    node_class = importlib.import_module(module).NODE_CLASS
    return node_class(name, context=context, parameter_overrides=overrides)


def _declared(node, context):
    """Each parameter the node declared beyond rclpy's own: name -> (Parameter, descriptor)."""
    bare = rclpy.create_node('bare', context=context)
    try:
        rclpy_own = set(bare.list_parameters([], 0).names)
    finally:
        bare.destroy_node()
    return {name: (node.get_parameter(name), node.describe_parameter(name))
            for name in node.list_parameters([], 0).names if name not in rclpy_own}


def _range(param: Param, descriptor):
    """(from, to) of the descriptor's range of ``param``'s kind, or None without one."""
    ranges = descriptor.integer_range if param.kind is ParameterType.INTEGER \
        else descriptor.floating_point_range
    return (ranges[0].from_value, ranges[0].to_value) if ranges else None


@pytest.mark.parametrize('module', sorted(NODE_TABLES))
def test_node_declares_its_table_with_types_descriptions_ranges_and_defaults(
        module, context, tmp_path):
    node = _node(module, context, tmp_path)
    try:
        declared = _declared(node, context)
        assert {n: ROS_TYPES[p.type_] for n, (p, _) in declared.items()} == \
            NODE_PARAMETERS[module]
        for param in (SCENARIO, *NODE_TABLES[module]):
            value, descriptor = declared[param.name]
            assert descriptor.description == param.description, param.name
            assert descriptor.read_only, param.name
            if param.minimum is None and param.maximum is None:
                assert _range(param, descriptor) is None, param.name
            else:
                low, high = _range(param, descriptor)
                assert param.minimum is None or low == param.minimum, param.name
                assert param.maximum is None or high == param.maximum, param.name
            overridden = ('scenario', 'output', 'port')
            if param.default is not FROM_SCENARIO and param.name not in overridden:
                expected = param.default
                if param.kind is ParameterType.STRING_ARRAY:
                    # An empty string array is declared as [''] (rcl cannot type []).
                    expected = list(expected) or ['']
                assert value.value == expected, param.name
    finally:
        node.destroy_node()


def test_the_window_is_at_most_what_the_lockstep_qos_holds():
    window = next(p for p in COORDINATOR_PARAMETERS if p.name == 'window')
    assert window.default == window.maximum == MAX_WINDOW


def test_declare_all_takes_the_scenario_defaults_and_names_what_is_wrong(context):
    table = (Param('sources', ParameterType.STRING_ARRAY, FROM_SCENARIO, 'Sources.'),
             Param('rate', ParameterType.DOUBLE, 2.0, 'Rate (Hz).', minimum=1.0))
    node = rclpy.create_node('tables', context=context)
    try:
        values = declare_all(node, table, sources=['a', 'b'])
        assert (values.sources, values.rate) == (['a', 'b'], 2.0)
        assert node.describe_parameter('rate').floating_point_range[0].from_value == 1.0
        with pytest.raises(ValueError, match='parameter sources: its default comes from the '
                                             'scenario'):
            declare_all(node, table)
        with pytest.raises(ValueError, match='no parameter rates in the table'):
            declare_all(node, table, sources=[], rates=3.0)
    finally:
        node.destroy_node()


def test_a_value_out_of_the_tables_range_is_refused_naming_the_parameter(context):
    table = (Param('rate', ParameterType.DOUBLE, 2.0, 'Rate (Hz).', minimum=1.0),)
    node = rclpy.create_node('tables', context=context,
                             parameter_overrides=[Parameter('rate', value=0.5)])
    try:
        with pytest.raises(ValueError, match='parameter rate'):
            declare_all(node, table)
    finally:
        node.destroy_node()
