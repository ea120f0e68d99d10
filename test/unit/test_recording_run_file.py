"""The recorder's file: refused before it is made, the count check stored in it, closed once."""

from pathlib import Path

import pytest

from fes_sim.recording import QosProfile, Recording
from fes_sim.recording.provenance import read_count_check
from fes_sim.recording.run_file import close_recording, open_recording, store_count_check
from fes_sim.wire.messages import clock_layout

SWING_UP = Path(__file__).resolve().parents[2] / 'config' / 'swing_up.yaml'


def open_file(output: Path, compression: str = 'none'):
    return open_recording(str(output), compression, 1024, 1.0, str(SWING_UP), 'swing_up',
                          'the swing-up', '')


def test_the_file_is_refused_for_a_bad_compression_or_a_missing_directory(tmp_path):
    with pytest.raises(ValueError, match="compression: 'gzip' is not one of"):
        open_file(tmp_path / 'run.mcap', 'gzip')
    with pytest.raises(ValueError, match='directory of .* does not exist'):
        open_file(tmp_path / 'no' / 'run.mcap')
    assert not (tmp_path / 'run.mcap').exists()


def test_the_scenario_is_stored_in_the_file(tmp_path):
    open_file(tmp_path / 'run.mcap').close()
    with Recording.open(tmp_path / 'run.mcap') as rec:
        assert rec.attachments['scenario.yaml'].data == SWING_UP.read_bytes()
        assert rec.metadata['scenario']['name'] == 'swing_up'


def test_the_count_check_is_stored_in_the_file(tmp_path):
    writer = open_file(tmp_path / 'run.mcap')
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', QosProfile())
    writer.write('/clock', clock_layout().pack((0, 0)), 0)
    check, problems = store_count_check(writer, {'coordinator': {'/clock': 2}},
                                        ['coordinator', 'body'], {})
    writer.close()
    assert check['status'] != 'ok'
    assert problems == ['/clock: 1 messages recorded, 2 published',
                        "node 'body' did not report its published counts"]
    with Recording.open(tmp_path / 'run.mcap') as rec:
        assert read_count_check(rec)['status'] == check['status']


def test_closing_the_file_once_says_what_it_wrote(tmp_path):
    writer = open_file(tmp_path / 'run.mcap')
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', QosProfile())
    writer.write('/clock', clock_layout().pack((0, 0)), 0)
    line = close_recording(writer, bag_metadata=True, check={'status': 'ok'})
    assert line == f'wrote 1 messages to {writer.path}; counts ok'
    assert writer.closed and (tmp_path / 'metadata.yaml').is_file()
    assert close_recording(writer, bag_metadata=True, check=None) == ''
