"""What a recording keeps of its run: the message-count check and the stored node list (no ROS)."""

import json

import pytest

from fes_sim.recording import McapWriter, Recording
from fes_sim.recording.provenance import (count_check, COUNTS_METADATA, counts_record,
                                          describe_check, nodes_from_json, nodes_json,
                                          read_count_check, recorded_run)
from fes_sim.recording.run_check import check_recording
from fes_sim.sim.run_nodes import NodeSpec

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


def test_node_list_round_trips_and_names_only_fes_sim_nodes():
    specs = [NodeSpec('coordinator', 'fes_sim.ros.nodes.coordinator', 'coordinator',
                      {'duration': 0.2, 'participants': ['body']})]
    assert nodes_from_json(nodes_json(specs)) == specs
    bad = json.dumps([{'name': 'x', 'module': 'os', 'executable': 'x', 'parameters': {}}])
    with pytest.raises(ValueError, match="module 'os' is not a fes_sim node"):
        nodes_from_json(bad)
    with pytest.raises(ValueError, match='not a list of nodes'):
        nodes_from_json('{"name": 1}')


def test_recorded_run_names_what_is_missing(tmp_path):
    path = tmp_path / 'run.mcap'
    write_recording(path)
    with Recording.open(path) as rec, pytest.raises(ValueError, match='no scenario.yaml'):
        recorded_run(rec)
