"""Each node declares exactly the parameters, of the types, that ``--set`` is checked against.

fes_sim.ros.run_plan.NODE_PARAMETERS lets ``fes-sim run --set`` refuse a
setting before any process starts (without rclpy); this checks it against
what every node really declares, built in process with a private context.
"""

from pathlib import Path

import pytest
import rclpy
from rclpy.parameter import Parameter

from fes_sim.ros.run_plan import NODE_PARAMETERS, ParameterType

CONFIG = Path(__file__).resolve().parents[2] / 'config'
ROS_TYPES = {Parameter.Type.BOOL: ParameterType.BOOL,
             Parameter.Type.INTEGER: ParameterType.INTEGER,
             Parameter.Type.DOUBLE: ParameterType.DOUBLE,
             Parameter.Type.STRING: ParameterType.STRING,
             Parameter.Type.STRING_ARRAY: ParameterType.STRING_ARRAY}


def _node_class(module: str):
    import importlib
    classes = {'coordinator': 'CoordinatorNode', 'stimulator': 'StimulatorNode',
               'muscles': 'MuscleNode', 'body': 'BodyNode', 'controller': 'ControllerNode',
               'recorder': 'RecorderNode'}
    return getattr(importlib.import_module(module), classes[module.rsplit('.', 1)[1]])


@pytest.mark.parametrize('module', sorted(NODE_PARAMETERS))
def test_node_declares_the_listed_parameters_with_their_types(module, tmp_path):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = bare = None
    try:
        bare = rclpy.create_node('bare', context=context)
        overrides = [Parameter('scenario', value=str(CONFIG / 'external_control.yaml'))]
        if module.endswith('recorder'):
            overrides.append(Parameter('output', value=str(tmp_path / 'run.mcap')))
        node = _node_class(module)(module.rsplit('.', 1)[1], context=context,
                                   parameter_overrides=overrides)
        rclpy_own = set(bare.list_parameters([], 0).names)
        declared = {name: ROS_TYPES[node.get_parameter(name).type_]
                    for name in node.list_parameters([], 0).names if name not in rclpy_own}
        assert declared == NODE_PARAMETERS[module]
    finally:
        for n in (node, bare):
            if n is not None:
                n.destroy_node()
        rclpy.try_shutdown(context=context)
