"""What a recording keeps of its run: the message-count check and the stored node list (no ROS)."""

import json
from pathlib import Path

import numpy as np
import pytest

from fes_sim import cli
from fes_sim.cli.plot import controller_targets
from fes_sim.identify.data import recorded_scenario
from fes_sim.recording import McapWriter, Recording
from fes_sim.recording.provenance import (attach_run, check_runnable, count_check,
                                          COUNTS_METADATA, counts_record, describe_check,
                                          nodes_from_json, nodes_json, read_count_check,
                                          recorded_run, RUN_FORMAT, RUN_METADATA,
                                          stored_geometry_name)
from fes_sim.recording.run_check import check_recording
from fes_sim.recording.run_nodes import NodeSpec
from fes_sim.scenario import load
from fes_sim.sim.engine import run
import recording_samples as samples

SWING_UP = Path(__file__).resolve().parents[2] / 'config' / 'swing_up.yaml'
MS = 1_000_000      # ns
REPORTS = {'body': {'/joint_states': 3, '/robot_description': 1},
           'muscles': {'/fes/muscle_states': 3, '/diagnostics': 0},
           'coordinator': {'/clock': 2}}
SOURCES = {'/joint_states': ['body'], '/fes/muscle_states': ['muscles']}
EXPECTED = ['body', 'muscles', 'coordinator']
RECORDED = {'/joint_states': 3, '/fes/muscle_states': 3, '/clock': 2, '/diagnostics': 0,
            '/robot_description': 1}


def test_equal_counts_are_ok():
    check = count_check(RECORDED, REPORTS, SOURCES, EXPECTED)
    assert check['status'] == 'ok' and describe_check(check) == []
    assert check['topics']['/joint_states'] == {'recorded': 3, 'published': 3,
                                                'unreported_sources': []}


def test_a_lost_message_is_a_mismatch_naming_the_topic():
    check = count_check({**RECORDED, '/clock': 1}, REPORTS, SOURCES, EXPECTED)
    assert check['status'] == 'mismatch' and check['mismatched'] == ['/clock']
    assert describe_check(check) == ['/clock: 1 messages recorded, 2 published']


def test_a_publisher_that_does_not_report_leaves_its_topic_unchecked():
    recorded = {**RECORDED, '/fes/stimulation': 5}
    sources = {**SOURCES, '/fes/stimulation': ['stimulator', 'pid_controller']}
    reports = {**REPORTS, 'stimulator': {'/fes/stimulation': 4}}
    check = count_check(recorded, reports, sources, EXPECTED + ['stimulator'])
    assert check['status'] == 'unchecked' and check['unchecked'] == ['/fes/stimulation']
    assert check['topics']['/fes/stimulation']['published'] is None
    assert 'pid_controller did not report' in describe_check(check)[0]


def test_a_missing_report_is_named():
    reports = {k: v for k, v in REPORTS.items() if k != 'coordinator'}
    check = count_check(RECORDED, reports, SOURCES, EXPECTED)
    assert check['status'] == 'unchecked' and check['missing_reports'] == ['coordinator']
    assert "node 'coordinator' did not report" in describe_check(check)[-1]


def write_recording(path, check=None):
    with McapWriter(path) as writer:
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        writer.write('/clock', b'\x00\x01\x00\x00' + bytes(8), 0)
        if check is not None:
            writer.add_metadata(COUNTS_METADATA, counts_record(check))


@pytest.mark.parametrize('recorded_clock, code', [(2, 0), (1, 1)])
def test_the_launcher_fails_a_run_whose_recording_lost_messages(tmp_path, capsys,
                                                                recorded_clock, code):
    path = tmp_path / 'run.mcap'
    write_recording(path, count_check({**RECORDED, '/clock': recorded_clock}, REPORTS,
                                      SOURCES, EXPECTED))
    summary = tmp_path / 'summary.json'
    summary.write_text(json.dumps({'status': 'finished'}))
    assert check_recording(path, str(summary)) == code
    recording = json.loads(summary.read_text())['recording']
    assert recording['counts'] == ('ok' if code == 0 else 'mismatch')
    assert ('1 messages recorded, 2 published' in capsys.readouterr().err) == (code == 1)
    with Recording.open(path) as rec:
        assert read_count_check(rec)['status'] == recording['counts']


def test_a_recording_without_counts_fails_the_run(tmp_path, capsys):
    path = tmp_path / 'run.mcap'
    write_recording(path)
    assert check_recording(path) == 1
    assert 'the recorder did not finish' in capsys.readouterr().err


def test_node_list_round_trips_and_only_fes_sim_nodes_run():
    specs = [NodeSpec('coordinator', 'fes_sim.ros.nodes.coordinator', 'coordinator',
                      {'duration': 0.2, 'participants': ['body']})]
    assert nodes_from_json(nodes_json(specs)) == specs
    check_runnable(specs)
    other = nodes_from_json(json.dumps([{'name': 'x', 'module': 'os', 'executable': 'x',
                                         'parameters': {}}]))
    with pytest.raises(ValueError, match="node 'x': module 'os' is not a fes_sim node"):
        check_runnable(other, 'run.mcap')
    with pytest.raises(ValueError, match='not a list of nodes'):
        nodes_from_json('{"name": 1}')
    with pytest.raises(ValueError, match='no nodes'):
        nodes_from_json('[]')


# The node list of an older fes_sim's recording, whose nodes were the modules
# fes_sim.nodes.NAME; a PID controller among them.
OLDER_NODES = [
    NodeSpec('coordinator', 'fes_sim.nodes.coordinator', 'coordinator',
             {'duration': 0.4, 'participants': ['body', 'muscles']}),
    NodeSpec('body', 'fes_sim.nodes.body', 'body', {}),
    NodeSpec('controller', 'fes_sim.nodes.controller', 'pid_controller',
             {'joint': 'right_knee', 'target': 0.5}),
]


def test_an_older_recording_whose_nodes_are_gone_reads_but_does_not_run(tmp_path, capsys):
    """What a user does with such a recording works; running its nodes again does not.

    Its messages, scenario, node parameters, count check, plot targets and the
    scenario that ``fes-sim identify`` fits read as from any recording: none of
    that runs a module the list names. ``fes-sim run --from`` would start the
    modules it names, which are not fes_sim's nodes: it refuses before anything
    starts, naming the node and the module, and says to run the scenario
    instead; ``fes-sim info`` says the same in place of offering the re-run.
    """
    path = tmp_path / 'older.mcap'
    writer = McapWriter(path)
    writer.add_scenario('swing_up', SWING_UP.read_text(), 'the swing-up')
    writer.add_topic('/joint_states', samples.TOPICS['/joint_states'])
    rng = np.random.default_rng(0)
    for k in range(50):
        writer.write('/joint_states', samples.joint_state(k * MS, rng), k * MS)
    writer.add_metadata(RUN_METADATA, {'format': RUN_FORMAT, 'nodes': nodes_json(OLDER_NODES)})
    writer.add_metadata(COUNTS_METADATA, counts_record(count_check(
        writer.counts, {'body': {'/joint_states': 50}}, {}, ['body'])))
    writer.close()
    with Recording.open(path) as rec:
        assert rec.joint_states().t.size == 50
        assert recorded_run(rec).nodes == tuple(OLDER_NODES)
        assert read_count_check(rec)['topics']['/joint_states']['published'] == 50
        assert controller_targets(rec) == {'right_knee': 0.5}
        assert recorded_scenario(rec).name == 'swing_up'
    assert cli.main(['info', str(path)]) == 0
    out = capsys.readouterr().out
    refusal = ("node 'coordinator': module 'fes_sim.nodes.coordinator' is not a fes_sim node "
               '(fes_sim.ros.nodes.*): not run; run its scenario (attachment scenario.yaml) '
               'with fes-sim run instead')
    assert 'scenario:    swing_up' in out and 're-run:      not possible: ' in out
    assert refusal in out and 'fes-sim run --from' not in out
    assert cli.main(['run', '--from', str(path)]) == 2
    err = capsys.readouterr().err
    assert refusal in err and str(path) in err and 'Traceback' not in err


def test_recorded_run_names_what_is_missing(tmp_path):
    path = tmp_path / 'run.mcap'
    write_recording(path)
    with Recording.open(path) as rec, pytest.raises(ValueError, match='no scenario.yaml'):
        recorded_run(rec)


def same_run(a, b, duration_s=0.15):
    """Whether two scenarios give the same muscle lengths and forces (a short run)."""
    ra, rb = run(a, duration_s=duration_s), run(b, duration_s=duration_s)
    assert ra.muscle['force'].max() > 0     # stimulated from 0.1 s
    return all(np.array_equal(ra.muscle[s], rb.muscle[s]) for s in ('length', 'force'))


@pytest.mark.parametrize('spec', ['absolute', '../up/geo.yaml'])
def test_a_geometry_file_outside_the_scenarios_directory_is_stored_inside(tmp_path, spec):
    """Stored under its base name; the scenario written back names that file and loads."""
    config = SWING_UP.parent
    elsewhere = tmp_path / 'up'
    elsewhere.mkdir()
    geometry = elsewhere / 'geo.yaml'
    geometry.write_text((config / 'lower_limb.yaml').read_text())
    scenario_dir = tmp_path / 'scenarios'
    scenario_dir.mkdir()
    named = str(geometry) if spec == 'absolute' else spec
    text = (config / 'knee_extension.yaml').read_text().replace(
        'geometry: lower_limb.yaml', f'geometry: {named}  # outside')
    assert f'geometry: {named}' in text
    scenario = scenario_dir / 'knee.yaml'
    scenario.write_text(text)
    assert stored_geometry_name(named) == 'geo.yaml'
    path = tmp_path / 'run.mcap'
    writer = McapWriter(path)
    attach_run(writer, str(scenario), 'knee', '', nodes_json(OLDER_NODES))
    writer.close()
    with Recording.open(path) as rec:
        assert sorted(rec.attachments) == ['geometry/geo.yaml', 'params.yaml', 'scenario.yaml']
        run_dir = tmp_path / 'rerun'
        written = recorded_run(rec).write_files(run_dir)
        assert (run_dir / 'geo.yaml').read_bytes() == geometry.read_bytes()
        assert 'geometry: "geo.yaml"  # outside' in written.read_text()
        geometry.unlink()           # the re-run needs the recording alone
        assert same_run(recorded_scenario(rec), load(config / 'knee_extension.yaml'))


def test_an_older_recording_with_an_absolute_geometry_name_reads_back(tmp_path):
    config = SWING_UP.parent
    text = (config / 'knee_extension.yaml').read_text().replace(
        'geometry: lower_limb.yaml', 'geometry: /gone/lower_limb.yaml')
    path = tmp_path / 'older.mcap'
    writer = McapWriter(path)
    writer.add_scenario('knee', text, '')
    writer.add_attachment('geometry//gone/lower_limb.yaml',
                          (config / 'lower_limb.yaml').read_bytes(), 'application/yaml')
    writer.add_metadata(RUN_METADATA, {'format': RUN_FORMAT, 'nodes': nodes_json(OLDER_NODES)})
    writer.close()
    with Recording.open(path) as rec:
        assert same_run(recorded_scenario(rec), load(config / 'knee_extension.yaml'))
