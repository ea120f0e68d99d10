"""The figure-5 plot: stimulation shading per group of muscles, a controller's target line."""

import numpy as np

from fes_sim.cli.figures import figure5, stimulated_groups
from fes_sim.cli.plot import controller_targets
from fes_sim.recording import McapWriter, Recording
from fes_sim.recording.provenance import nodes_json, RUN_FORMAT, RUN_METADATA
from fes_sim.recording.run_nodes import NodeSpec

ON_A = np.array([0.0, 100.0, 100.0, 0.0, 0.0, 0.0])
ON_B = np.array([0.0, 0.0, 0.0, 100.0, 100.0, 0.0])


def test_muscles_stimulated_together_share_one_group():
    groups = stimulated_groups({'right_q': ON_A, 'right_h': ON_B, 'left_q': ON_A,
                                'left_h': ON_B, 'idle': np.zeros(6)})
    assert [names for names, _ in groups] == [('right_q', 'left_q'), ('right_h', 'left_h')]
    assert groups[0][1].tolist() == [False, True, True, False, False, False]


def _figure(path, targets=None):
    t = np.linspace(0.0, 0.5, 6)
    signals = {'k_c': np.ones(6), 'f_c': np.ones(6), 'eps_c': np.zeros(6)}
    return figure5(path, t, {'right_knee': 0.1 * t}, {'right_knee': 0.0 * t}, t,
                   {'right_q': signals, 'right_h': signals},
                   stimulation={'right_q': ON_A, 'right_h': ON_B}, targets=targets)


def test_the_legend_has_one_entry_per_group_and_the_target(tmp_path):
    _figure(tmp_path / 'fig.svg', targets={'right_knee': 0.3})
    svg = (tmp_path / 'fig.svg').read_text()
    # matplotlib's SVG keeps each text as a comment beside its glyphs.
    assert '<!-- right_q stimulated -->' in svg and '<!-- right_h stimulated -->' in svg
    assert '<!-- right_knee target -->' in svg
    _figure(tmp_path / 'plain.svg')
    assert 'target -->' not in (tmp_path / 'plain.svg').read_text()


def _recording(path, nodes):
    with McapWriter(path) as writer:
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        writer.write('/clock', b'\x00\x01\x00\x00' + bytes(8), 0)
        if nodes is not None:
            writer.add_metadata(RUN_METADATA, {'format': RUN_FORMAT, 'nodes': nodes_json(nodes)})


def test_controller_targets_come_from_the_recorded_node_parameters(tmp_path):
    nodes = [NodeSpec('body', 'fes_sim.ros.nodes.body', 'body', {}),
             NodeSpec('pid_controller', 'fes_sim.ros.nodes.controller', 'pid_controller',
                      {'target': 0.4})]
    _recording(tmp_path / 'set.mcap', nodes)
    with Recording.open(tmp_path / 'set.mcap') as rec:
        assert controller_targets(rec) == {'right_knee': 0.4}
    _recording(tmp_path / 'default.mcap', nodes[:1] + [
        NodeSpec('c', 'fes_sim.ros.nodes.controller', 'pid_controller', {'joint': 'left_knee'})])
    with Recording.open(tmp_path / 'default.mcap') as rec:
        assert controller_targets(rec) == {'left_knee': 0.3}
    _recording(tmp_path / 'none.mcap', None)
    with Recording.open(tmp_path / 'none.mcap') as rec:
        assert controller_targets(rec) == {}


def test_the_panels_follow_the_families_in_the_figure():
    from fes_sim.cli.figures import (COMMON_PANELS, DING_PANELS, MUSCLE_PANELS, panels_for,
                                     VOLUNTARY_PANELS)
    t = np.zeros(3)
    demar = {k: t for k in ('force', 'fatigue', 'k_c', 'f_c', 'eps_c', 'phi')}
    ding = {k: t for k in ('force', 'fatigue', 'k_c', 'f_c', 'eps_c', 'c_n', 'a', 'km', 'tau1')}
    assert panels_for({'q': demar}) == COMMON_PANELS + MUSCLE_PANELS
    assert panels_for({'q': ding}) == COMMON_PANELS + DING_PANELS
    assert panels_for({'q': demar, 'h': ding}) == COMMON_PANELS + MUSCLE_PANELS + DING_PANELS
    # A recording from before fatigue: force and DEMAR's panels.
    old = {k: t for k in ('force', 'k_c', 'f_c', 'eps_c')}
    assert panels_for({'q': old}) == COMMON_PANELS[:1] + MUSCLE_PANELS
    # A muscle with a voluntary drive: its activation after force and fatigue.
    assert panels_for({'q': {**demar, 'activation': t}, 'h': demar}) == \
        COMMON_PANELS + VOLUNTARY_PANELS + MUSCLE_PANELS


def test_the_engines_figure_has_the_panels_of_its_families(tmp_path):
    from fes_sim import scenario
    from fes_sim.cli.figures import figure5_from_result
    from fes_sim.files import config_dir
    from fes_sim.sim import engine
    ding = engine.run(scenario.load(config_dir() / 'fatigue.yaml'), duration_s=0.05)
    titles = figure5_from_result(ding, tmp_path / 'ding.png')
    assert 'Ding CN, normalised Ca2+-troponin complex' in titles
    assert 'fatigue: fraction of the rested maximal force left' in titles
    assert 'active stiffness k_c' not in titles      # DEMAR's, not a Ding muscle's
    demar = engine.run(scenario.load(config_dir() / 'swing_up.yaml'), duration_s=0.05)
    titles = figure5_from_result(demar, tmp_path / 'demar.png')
    assert 'active stiffness k_c' in titles and 'Ding CN, normalised Ca2+-troponin complex' \
        not in titles
    assert 'voluntary activation a from EMG' not in titles   # no voluntary drive
    will = engine.run(scenario.load(config_dir() / 'voluntary.yaml'), duration_s=0.05)
    assert 'voluntary activation a from EMG' in figure5_from_result(will, tmp_path / 'v.png')
