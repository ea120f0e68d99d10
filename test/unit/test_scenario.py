"""The scenario loader accepts the shipped files and names the key of every malformed one."""

import copy

import pytest

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.stimulation.protocols import expand, Schedule

BASE = scenario.read_yaml(config_dir() / 'swing_up.yaml')


def modified(path: str, value=None, delete: bool = False) -> dict:
    data = copy.deepcopy(BASE)
    keys = path.split('.')
    node = data
    for key in keys[:-1]:
        node = node[int(key)] if isinstance(node, list) else node[key]
    last = int(keys[-1]) if isinstance(node, list) else keys[-1]
    if delete:
        del node[last]
    else:
        node[last] = value
    return data


@pytest.mark.parametrize('name', ['swing_up', 'pendulum', 'isometric', 'fatigue'])
def test_shipped_scenarios_load(name):
    s = scenario.load(config_dir() / f'{name}.yaml')
    assert s.name == name
    assert s.n_steps == round(s.duration_s / s.step_s)


@pytest.mark.parametrize('data, message', [
    (modified('duration', delete=True), "missing key 'duration'"),
    (modified('duraton', 2.0), "unknown key 'duraton' (did you mean 'duration'?)"),
    (modified('duration', 'long'), 'scenario.duration'),
    (modified('duration', -1.0), 'scenario.duration'),
    (modified('step', 0.5), 'scenario.step'),
    (modified('name', ''), 'scenario.name'),
    (modified('body.posture', 'lying'), 'posture'),
    (modified('body.free_joints', ['right_kneee']), 'right_kneee'),
    (modified('body.passive.damping_n_m_s_per_rad', -1.0), 'damping_n_m_s_per_rad'),
    (modified('body.bogus', 1), 'bogus'),
    (modified('muscles', []), 'scenario.muscles'),
    (modified('muscles.right_quadriceps.variant', 'newest'), 'right_quadriceps'),
    (modified('muscles.right_quadriceps.u_m', 5.0), 'u_m'),
    (modified('muscles.right_quads', {'type': 'quadriceps'}), 'right_quads'),
    (modified('stimulation.0.frequency', 1000.0), 'frequency'),
    (modified('stimulation.0.pulse_width', 'wide'), 'pulse_width'),
    (modified('stimulation.0.burst', delete=False, value=-0.03), 'burst'),
    (modified('stimulation.0.type', 'zap'), 'type'),
    (modified('stimulation.0.first', ['right_hamstring']), 'right_hamstring'),
    (modified('stimulation.0.speed', 3), "unknown key 'speed'"),
    (modified('geometry', 'nowhere.yaml'), 'nowhere.yaml'),
    # Muscle models (fes_sim.muscle.models): every key, range and unit.
    (modified('muscles.right_quadriceps.u_p', 3.0),
     'right_quadriceps.u_p: a demar parameter goes under params'),
    (modified('muscles.right_quadriceps.modle', 'ding2003'),
     "unknown key 'modle' (did you mean 'model'?)"),
    (modified('muscles.right_quadriceps.model', 'ding2004'),
     "muscle model 'ding2004' unknown (did you mean 'ding2007'?)"),
    (modified('muscles.right_quadriceps.fatigue', 'yes'),
     'right_quadriceps.fatigue: must be true or false'),
    (modified('muscles.right_quadriceps.params', {'u_p': -3.0}),
     'u_p (demar) must be > 0 1/s, got -3.0 1/s'),
    (modified('muscles.right_quadriceps.params', {'u_pp': 3.0}),
     "demar has no parameter 'u_pp' (did you mean 'u_p'?)"),
    (modified('muscles.right_quadriceps.params', {'variant': 'new'}),
     "params.variant: 'variant' is set at the muscle level"),
    (modified('muscles.right_quadriceps.params', [1.0]), 'right_quadriceps.params: must be'),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'ding2003',
                                           'params': {'a_rets': 3000.0}}),
     "ding2003 has no parameter 'a_rets' (did you mean 'a_rest'?)"),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'ding2003',
                                           'params': {'tau_c': 0.0}}),
     'tau_c (ding2003) must be > 0 s, got 0.0 s'),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'ding2003',
                                           'params': {'alpha_a': 0.4}}),
     'alpha_a (ding2003) must be <= 0 1/s^2'),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'ding2003',
                                           'params': {'km_rest': float('nan')}}),
     'km_rest (ding2003) must be a finite number (1)'),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'ding2003',
                                           'variant': 'new'}),
     'only the demar model has variants'),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'ding2007',
                                           'params': {'a_rest': 3000.0}}),
     "ding2007 has no parameter 'a_rest': A's rested value is a_scale"),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'hmed2018',
                                           'params': {'i_s': -0.01}}),
     'i_s (hmed2018) must be >= 0 A'),
    (modified('muscles.right_quadriceps', {'type': 'triceps', 'model': 'hmed2018'}),
     "muscle type 'triceps' unknown"),
    (modified('muscles.right_quadriceps', {'type': 'quadriceps', 'model': 'ding2003',
                                           'params': {'l0': 0.5}}),
     'model L0 = 0.5 m differs from the geometry'),
    (modified('stimulation.0.pulse_width', 6e-4), 'pulse_width 0.0006 s for'),
])
def test_malformed_scenarios_name_the_key(data, message):
    with pytest.raises(ValueError) as err:
        scenario.from_mapping(data)
    assert message in str(err.value)


def test_muscle_models_and_their_params_are_read_by_name():
    data = modified('muscles.right_quadriceps', {
        'type': 'quadriceps', 'model': 'ding2003', 'fatigue': True,
        'params': {'a_rest': 3009.0, 'km_rest': 0.103, 'tau1_rest': 0.050957, 'tau2': 0.060,
                   'tau_c': 0.020, 'r0_km': 1.04, 'tau_fat': 127.0, 'alpha_a': -0.4,
                   'alpha_km': 1.9e-5, 'alpha_tau1': 2.1e-5}})
    data['muscles']['left_quadriceps'] = {'type': 'quadriceps', 'model': 'hmed2018',
                                          'params': {'i_s': 0.05, 'b_s': 30.0}}
    data['muscles']['right_hamstrings'] = {'type': 'hamstrings', 'variant': 'original',
                                           'params': {'f_m': 800.0, 'u_p': 14.0, 'u_m': -6.0}}
    s = scenario.from_mapping(data)
    p = dict(zip(s.muscle_names, s.muscle_params))
    assert p['right_quadriceps'].family == 'ding2003' and p['right_quadriceps'].fatigue
    assert p['left_quadriceps'].family == 'hmed2018' and not p['left_quadriceps'].fatigue
    assert (p['left_quadriceps'].i_s, p['left_quadriceps'].b_s) == (0.05, 30.0)
    h = p['right_hamstrings']
    assert (h.family, h.variant.name, h.f_m, h.u_p, h.u_m, h.l_c0) == \
        ('demar', 'ORIGINAL', 800.0, 14.0, -6.0, 0.107)
    assert p['left_hamstrings'].family == 'demar' and not p['left_hamstrings'].fatigue


def test_trains_block_expands_to_bickel_protocol_and_checks_its_keys():
    block = {'type': 'trains', 'channels': ['right_quadriceps'], 'start': 0.5,
             'pulses_per_train': 6, 'pulse_interval': 0.07, 'train_period': 1.0, 'count': 3,
             'pulse_width': 2e-4, 'intensity': 0.05}
    events = expand([block])
    assert [e.time for e in events] == pytest.approx([0.5, 0.885, 1.5, 1.885, 2.5, 2.885])
    assert [e.frequency for e in events] == pytest.approx([1 / 0.07, 0.0] * 3)
    assert {(e.pulse_width, e.intensity) for e in events if e.frequency} == {(2e-4, 0.05)}
    for key, value, message in (('count', 0, 'count: must be a whole number >= 1'),
                                ('count', 2.5, 'count: must be a whole number'),
                                ('pulses_per_train', True, 'pulses_per_train'),
                                ('pulse_interval', 0.0, 'pulse_interval: must be > 0 s'),
                                ('train_period', 0.3, 'train_period: must be longer than a '
                                                      'train, 0.385 s'),
                                ('pulse_rate', 3.0, "unknown key 'pulse_rate'")):
        with pytest.raises(ValueError, match=message):
            expand([{**block, key: value}])
    with pytest.raises(ValueError, match="missing key 'count'"):
        expand([{k: v for k, v in block.items() if k != 'count'}])


def test_malformed_yaml_and_unreadable_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nduration: [1.0\n')
    with pytest.raises(ValueError, match='malformed YAML at line'):
        scenario.load(bad)
    with pytest.raises(ValueError, match='cannot read'):
        scenario.load(tmp_path / 'missing.yaml')
    not_mapping = tmp_path / 'list.yaml'
    not_mapping.write_text('- 1\n- 2\n')
    with pytest.raises(ValueError, match='must be a mapping'):
        scenario.load(not_mapping)


def test_swing_up_protocol_alternates_30_ms_bursts():
    s = scenario.load(config_dir() / 'swing_up.yaml')
    schedule = Schedule(s.stimulation)
    on = {}
    for k in range(0, 400):
        for e in schedule.due(k * s.step_s):
            on[e.channel] = e.frequency > 0.0
        if k in (100, 129):      # 0.100-0.129 s: hamstrings on
            assert on['right_hamstrings'] and not on['right_quadriceps']
        if k in (130, 159):      # 0.130-0.159 s: quadriceps on
            assert on['right_quadriceps'] and not on['right_hamstrings']


def test_protocol_blocks_expand():
    events = expand([{'type': 'train', 'channels': ['a'], 'start': 0.5, 'duration': 1.0,
                      'pulse_width': 1e-4, 'intensity': 0.05, 'frequency': 20.0},
                     {'type': 'ramp', 'channels': 'b', 'start': 0.0, 'duration': 0.1,
                      'pulse_width_start': 0.0, 'pulse_width_end': 3e-4, 'intensity': 0.05,
                      'frequency': 30.0}])
    a = [e for e in events if e.channel == 'a']
    assert [(e.time, e.frequency) for e in a] == [(0.5, 20.0), (1.5, 0.0)]
    b = [e for e in events if e.channel == 'b']
    assert b[0].pulse_width == 0.0 and b[-2].pulse_width == pytest.approx(3e-4)
    assert b[-1].frequency == 0.0


@pytest.mark.parametrize('name', ['swing_up.yaml', 'isometric.yaml'])
def test_stimulator_skipping_ahead_hands_out_what_stepping_does(name):
    """StimulatorCore.advance(until=...) jumps over steps with nothing due.

    It hands out the same settings at the same steps as one step at a time
    (ramps and bursts off the grid too).
    """
    from dataclasses import replace
    from fes_sim.sim.lockstep.cores import StimulatorCore
    s = scenario.load(config_dir() / name)
    blocks = [{'type': 'ramp', 'channels': [s.muscle_names[0]], 'start': 0.0123456,
               'duration': 0.05, 'pulse_width_start': 0.0, 'pulse_width_end': 3e-4,
               'intensity': 0.05, 'frequency': 30.0, 'update': 0.0031}]
    for protocol in (s.stimulation, tuple(expand(blocks))):
        stepped = StimulatorCore(replace(s, stimulation=protocol))
        skipping = StimulatorCore(replace(s, stimulation=protocol))
        by_step = {0: stepped.output} if stepped.output.channels else {}
        while stepped.k < 700:
            out = stepped.advance()
            if out.channels:
                by_step[stepped.k] = out
        got = {0: skipping.output} if skipping.output.channels else {}
        while skipping.k < 700:
            out = skipping.advance(until=700)
            assert out.channels or skipping.k == 700
            if out.channels:
                got[skipping.k] = out
        assert got == by_step and len(got) >= 2


def test_parameter_file_of_a_free_running_controller_run_has_no_yaml_aliases(tmp_path):
    """Every node that waits for the controller gets its own list.

    YAML would write a shared one as an alias (&id001 / *id001), which rcl's
    parameter parser refuses.
    """
    import yaml
    from fes_sim.ros.run_plan import layout, write_parameter_file
    s = scenario.load(config_dir() / 'external_control.yaml')
    specs = layout(s, muscle_nodes=2, controller=True, recorder=str(tmp_path / 'run.mcap'))
    path = write_parameter_file(tmp_path / 'params.yaml', str(config_dir() / 'x.yaml'), specs)
    text = path.read_text()
    assert '&id' not in text and '*id' not in text
    waiting = {name: node['ros__parameters'].get('wait_for_publishers')
               for name, node in yaml.safe_load(text).items()}
    assert [n for n, w in waiting.items() if w == [s.external.source]] == \
        ['/**/muscles_1', '/**/muscles_2', '/**/recorder']
