"""A run in one process builds the node classes the run plan's modules name.

Its clean-up is told the exit code the run is about to end with (the one its
watchdog ends the process with should it hang).
"""

import pytest

from fes_sim.files import config_dir
from fes_sim.recording.run_nodes import NodeSpec
from fes_sim.ros import process
from fes_sim.ros.node_parameters import NODE_TABLES
from fes_sim.ros.process import RunNode
from fes_sim.ros.run_plan import layout, live_spec
from fes_sim.ros.single_process import node_class, run_single_process
from fes_sim.scenario import load


def test_every_node_of_a_run_plan_is_built_from_its_module():
    specs = layout(load(config_dir() / 'swing_up.yaml'), controller=True, recorder='run.mcap')
    specs.append(live_spec('127.0.0.1', 0))
    assert {s.module for s in specs} == set(NODE_TABLES)
    for spec in specs:
        cls = node_class(spec)
        assert issubclass(cls, RunNode) and cls.__module__ == spec.module


@pytest.mark.parametrize('module, why', [('fes_sim.ros.nodes.nothing', 'no module'),
                                         ('fes_sim.ros.qos', 'names no node class')])
def test_a_module_without_a_node_class_is_refused_naming_the_node(module, why):
    with pytest.raises(ValueError, match=f"node 'x': .*{why}"):
        node_class(NodeSpec('x', module, 'x'))


@pytest.mark.parametrize('checked', [False, True])
def test_a_node_refused_while_building_tells_the_clean_up_exit_code_2(monkeypatch, checked):
    told = []
    real_clean_up = process.clean_up

    def clean_up(*args, exit_code, **kwargs):
        told.append(exit_code)
        real_clean_up(*args, exit_code=exit_code, **kwargs)
    monkeypatch.setattr(process, 'clean_up', clean_up)
    with pytest.raises(ValueError, match="node 'x'"):
        run_single_process(config_dir() / 'swing_up.yaml',
                           [NodeSpec('x', 'fes_sim.ros.nodes.nothing', 'x')],
                           recording_checked=checked)
    assert told == [2]
