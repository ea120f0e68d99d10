"""What a user got wrong on the command line is refused before anything starts.

Each case runs ``fes-sim`` in this process (``cli.main``): a refusal is exit
2 and one line on stderr naming the option or setting as typed, and no node
has started (a run that started would take seconds and print its start line).
"""

from pathlib import Path

import pytest

from fes_sim import cli

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / 'config'
SWING_UP = CONFIG / 'swing_up.yaml'
EXTERNAL = CONFIG / 'external_control.yaml'


def refused(capsys, *argv) -> str:
    """Return the one-line error of a command that must be refused with exit 2."""
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert 'Traceback' not in err and 'co-simulation' not in out
    return lines[0]


@pytest.mark.parametrize('command', ['run', 'params'])
@pytest.mark.parametrize('setting, expected', [
    ('controller.targt=0.4',
     "--set controller.targt: node 'controller' has no parameter 'targt'; "
     "did you mean 'target'?"),
    ('muscles.wait_for_publisher=[x]',
     "--set muscles.wait_for_publisher: node 'muscles' has no parameter "
     "'wait_for_publisher'; did you mean 'wait_for_publishers'?"),
    ('controller.target=abc',
     "--set controller.target: parameter 'target' of node 'controller' is a double "
     "(a number), got 'abc'"),
    ('controller.exit_on_done=3', "parameter 'exit_on_done' of node 'controller' is a bool"),
    ('muscles.wait_for_publishers=[1, 2]', 'is a string array'),
    ('controler.target=0.4',
     "--set controler.target: no node 'controler' in this run; did you mean 'controller'?"),
], ids=['misspelt-parameter', 'singular-for-plural', 'text-for-a-number', 'number-for-a-bool',
        'numbers-for-names', 'misspelt-node'])
def test_a_set_the_node_would_not_take_is_refused_before_start(
        capsys, tmp_path, command, setting, expected):
    extra = ['-o', tmp_path / 'params.yaml'] if command == 'params' else []
    line = refused(capsys, command, EXTERNAL, '--controller', '--set', setting, *extra)
    assert expected in line
    assert not (tmp_path / 'params.yaml').exists()


def test_a_refused_parameter_lists_the_nodes_parameters(capsys):
    line = refused(capsys, 'run', SWING_UP, '--set', 'body.tfrate=10')
    assert line.endswith('its parameters: publish_robot_description, scenario, tf_rate')


def test_a_set_of_the_declared_type_is_accepted(tmp_path, capsys):
    out = tmp_path / 'params.yaml'
    code = cli.main(['params', str(EXTERNAL), '--controller', '-o', str(out),
                     '--set', 'controller.target=0.4', '--set', 'body.tf_rate=10',
                     '--set', 'muscles.wait_for_publishers=[controller]'])
    assert code == 0, capsys.readouterr().err
    assert 'target: 0.4' in out.read_text()


@pytest.mark.parametrize('kind, good, bad', [
    ('double', [1, 0.5], [True, 'x', None, [1.0]]),
    ('integer', [3], [3.5, False, '3']),
    ('bool', [True, False], [0, 'true']),
    ('string', ['x'], [1, ['x']]),
    ('string array', [['a', 'b'], 'a'], [[1], 1.0]),
])
def test_value_fits_the_declared_ros_type(kind, good, bad):
    from fes_sim.ros.run_plan import ParameterType, value_fits
    kind = ParameterType(kind)
    assert all(value_fits(kind, v) for v in good)
    assert not any(value_fits(kind, v) for v in bad)


def test_every_node_module_of_a_run_has_its_parameters_listed():
    from fes_sim import scenario
    from fes_sim.ros import launcher
    from fes_sim.ros.run_plan import NODE_PARAMETERS
    for path in sorted(CONFIG.glob('*.yaml')):
        if path.name in ('muscles.yaml', 'lower_limb.yaml'):   # muscle geometry, not scenarios
            continue
        if path.name.startswith('sweep_'):                     # sweep files, not scenarios
            continue
        if path.name.startswith('cycling'):                    # rides: the engine only
            continue
        specs = launcher.build_specs(scenario.load(path), output='x.mcap', controller=True)
        for spec in specs:
            declared = NODE_PARAMETERS[spec.module]
            assert set(spec.parameters) <= set(declared), (spec.name, path.name)


def test_a_misspelt_scenario_file_gets_the_existing_one_suggested(capsys):
    line = refused(capsys, 'run', CONFIG / 'swing_up.yml')
    assert line.endswith(f'did you mean {CONFIG / "swing_up.yaml"}?')
    line = refused(capsys, 'simulate', CONFIG / 'swingup.yaml')
    assert line.endswith(f'did you mean {CONFIG / "swing_up.yaml"}?')


def test_a_recording_not_named_mcap_is_refused(tmp_path, capsys):
    line = refused(capsys, 'run', SWING_UP, '--output', tmp_path / 'x.txt')
    assert line.startswith(f'fes-sim run: error: --output {tmp_path / "x.txt"}: a recording '
                           'is an MCAP file, name it *.mcap')
    assert not (tmp_path / 'x.txt').exists()


@pytest.mark.parametrize('option, value', [('--height', '-1'), ('--mass', '0'),
                                           ('--height', 'nan')])
def test_urdf_names_the_option_typed(capsys, option, value):
    line = refused(capsys, 'urdf', option, value)
    assert line.startswith(f'fes-sim urdf: error: {option}: must be positive and finite')
    assert 'height_m' not in line and 'mass_kg' not in line


@pytest.mark.parametrize('option, value, message', [
    ('--realtime-factor', 'nan', '--realtime-factor: must be >= 0, got nan'),
    ('--timeout', '0', '--timeout: must be >= 0.01 s, got 0.0'),
    ('--muscle-nodes', '0', '--muscle-nodes: must be >= 1, got 0'),
    ('--muscle-nodes', '5', '--muscle-nodes: need 1 to 4 (one muscle at least each), got 5'),
])
def test_a_run_option_out_of_range_is_refused_naming_it(capsys, option, value, message):
    assert refused(capsys, 'run', SWING_UP, option, value).endswith(message)


@pytest.mark.parametrize('plot, message', [
    ('/proc/fig.png', '--plot /proc/fig.png: cannot write in /proc'),
    ('fig.txt', '--plot fig.txt: a figure is one of .png, .svg, .pdf')])
def test_simulate_refuses_a_figure_it_could_not_write_before_running(capsys, plot, message):
    line = refused(capsys, 'simulate', SWING_UP, '--plot', plot)
    assert line.startswith(f'fes-sim simulate: error: {message}')
    assert 'simulated' not in line


def test_a_refused_run_leaves_no_bag_directory(tmp_path, capsys):
    bag = tmp_path / 'bag'
    refused(capsys, 'run', EXTERNAL, '--bag-dir', bag, '--set', 'controller.target=0.4')
    assert not bag.exists()


def test_a_ride_refuses_the_built_in_pid_controller_naming_the_cycling_one(capsys):
    line = refused(capsys, 'run', CONFIG / 'cycling_external.yaml', '--controller',
                   '--duration', '0.01')
    assert line.startswith('fes-sim run: error: --controller: the built-in PID controller '
                           'holds a joint angle; a ride (cycling_external) takes an outside '
                           'controller such as examples/cycling_controller.py'), line
