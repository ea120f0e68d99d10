"""The Foxglove layouts shipped in config/foxglove/: each is what its scenario builds today.

A layout plots joints and muscles by index into /joint_states and
/fes/muscle_states: the indices must be those of the scenario's free joints
(in the body's joint order) and stimulated muscles (in the scenario's order),
and the topics those a run serves.
"""

import json
import re

import pytest

from fes_sim.body.urdf import JOINT_NAMES
from fes_sim.cli.foxglove_layout import layout_json, main, stimulated_muscles
from fes_sim.files import config_dir
from fes_sim.scenario import load

CONFIG_DIR = config_dir()
SHIPPED = sorted((CONFIG_DIR / 'foxglove').glob('*.json'))
SERVED = ('/joint_states', '/fes/muscle_states', '/fes/stimulation', '/fes/run_state',
          '/robot_description', '/tf', '/tf_static', '/clock', '/diagnostics', '/fes/cycling')


def _values(node):
    """Every string under a 'value' or 'topicPath' key of a layout, and every topic key."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ('value', 'topicPath'):
                yield value
            elif key == 'topics':
                yield from value
            yield from _values(value)
    elif isinstance(node, list):
        for item in node:
            yield from _values(item)


def test_the_seed_scenarios_have_a_layout():
    assert [p.stem for p in SHIPPED] == ['cycling', 'external_control', 'kick', 'swing_up']


@pytest.mark.parametrize('path', SHIPPED, ids=lambda p: p.stem)
def test_a_shipped_layout_is_what_its_scenario_builds(path):
    scenario = load(CONFIG_DIR / f'{path.stem}.yaml')
    assert path.read_text(encoding='utf-8') == layout_json(scenario), \
        f'regenerate: python -m fes_sim.cli.foxglove_layout config/{path.stem}.yaml -o {path}'


@pytest.mark.parametrize('path', SHIPPED, ids=lambda p: p.stem)
def test_a_layout_plots_the_free_joints_and_stimulated_muscles_of_served_topics(path):
    scenario = load(CONFIG_DIR / f'{path.stem}.yaml')
    values = list(_values(json.loads(path.read_text(encoding='utf-8'))))
    assert all(v.split('.')[0] in SERVED for v in values), values
    joints = [JOINT_NAMES[int(i)] for v in values
              for i in re.findall(r'^/joint_states\.position\[(\d+)\]$', v)]
    muscles = [scenario.muscle_names[int(i)] for v in values
               for i in re.findall(r'^/fes/muscle_states\.force\[(\d+)\]$', v)]
    assert joints == list(scenario.body.free_joints)
    assert muscles == stimulated_muscles(scenario) and muscles
    assert '/robot_description' in values and '/fes/stimulation' in values


def test_the_swing_up_layout_plots_the_right_knee_and_the_four_muscles():
    scenario = load(CONFIG_DIR / 'swing_up.yaml')
    text = layout_json(scenario)
    assert '"/joint_states.position[3]"' in text and '"label": "right_knee"' in text
    assert stimulated_muscles(scenario) == list(scenario.muscle_names)


def test_the_command_writes_the_layout_and_refuses_a_bad_scenario(tmp_path, capsys):
    out = tmp_path / 'layout.json'
    assert main([str(CONFIG_DIR / 'swing_up.yaml'), '-o', str(out)]) == 0
    assert out.read_text(encoding='utf-8') == (CONFIG_DIR / 'foxglove' / 'swing_up.json'
                                               ).read_text(encoding='utf-8')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nduraton: 1\n', encoding='utf-8')
    assert main([str(bad), '-o', str(out)]) == 2
    assert 'error:' in capsys.readouterr().err


def test_a_ride_layout_plots_its_cadence_and_power():
    values = list(_values(json.loads((CONFIG_DIR / 'foxglove' / 'cycling.json').read_text(
        encoding='utf-8'))))
    assert {'/fes/cycling.cadence', '/fes/cycling.power'} <= set(values)
    swing_up = list(_values(json.loads(layout_json(load(CONFIG_DIR / 'swing_up.yaml')))))
    assert not [v for v in swing_up if v.startswith('/fes/cycling')]


def test_a_scenario_with_voluntary_drives_plots_their_activation():
    hybrid = json.loads(layout_json(load(CONFIG_DIR / 'hybrid.yaml')))
    values = list(_values(hybrid))
    activation = [v for v in values if v.startswith('/fes/muscle_states.activation')]
    assert activation == [f'/fes/muscle_states.activation[{i}]' for i in range(3)]
    assert not [v for v in _values(json.loads(layout_json(load(CONFIG_DIR / 'swing_up.yaml'))))
                if 'activation' in v]
