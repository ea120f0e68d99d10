"""EMG from a recording: ``voluntary: {recording: RUN.mcap, topic: NAME}``, engine and co-sim."""

import copy

import numpy as np
import pytest
import yaml

from fes_sim import scenario
from fes_sim.files import config_dir
from fes_sim.recording import McapWriter, Recording
from fes_sim.sim import engine
from fes_sim.wire.layout import encode_message
from fes_sim.wire.messages import EMG_FIELDS, EMG_TYPE
from test_emg_stream import emg_blocks, MUSCLES, RATE_HZ  # noqa: I100, I201

EMG_SCHEMA = '\n'.join(['std_msgs/Header header', 'string[] name', 'float64 sampling_rate',
                        'uint64 first_sample', 'uint32 samples_per_muscle',
                        'float64[] samples']) + '\n' + '=' * 80 + \
    '\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n'
DURATION_S = 0.9


def write_emg_recording(path, blocks, topic='/emg'):
    """Write a recording of Emg messages only: (stamp s, first, n, samples, names) each."""
    writer = McapWriter(path)
    writer.add_topic(topic, EMG_TYPE, schema_text=EMG_SCHEMA,
                     type_description_hash='RIHS01_' + '0' * 64)
    for stamp, first, n, samples, names in blocks:
        sec = int(stamp)
        values = {'header.stamp.sec': sec, 'header.stamp.nanosec': int(round((stamp - sec) * 1e9)),
                  'header.frame_id': 'amp', 'name': tuple(names), 'sampling_rate': RATE_HZ,
                  'first_sample': first, 'samples_per_muscle': n, 'samples': samples}
        writer.write(topic, encode_message(values, EMG_FIELDS), int(round(stamp * 1e9)))
    writer.close()


def from_recording(tmp_path, path, muscles=MUSCLES, mvc=0.2647):
    """config/voluntary.yaml with ``muscles`` driven by the recording's ``emg`` topic."""
    data = copy.deepcopy(scenario.read_yaml(config_dir() / 'voluntary.yaml'))
    for m in muscles:
        block = data['muscles'][m]['voluntary']
        block.pop('file')
        block.update({'recording': str(path), 'topic': 'emg'})
        if mvc is None:
            block.pop('mvc')
    target = tmp_path / 'from_recording.yaml'
    target.write_text(yaml.safe_dump(data, sort_keys=False))
    return target


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp('emg') / 'amp.mcap'
    write_emg_recording(path, [(*b, MUSCLES) for b in emg_blocks()])
    return path


def test_the_recorder_reads_every_emg_block_back(recorded):
    with Recording.open(recorded) as rec:
        messages = rec.emg('emg')
    blocks = list(emg_blocks())
    assert len(messages) == len(blocks)
    for msg, (stamp, first, n, samples) in zip(messages, blocks):
        assert msg['name'] == MUSCLES and msg['first_sample'] == first
        assert msg['samples_per_muscle'] == n and np.array_equal(msg['samples'], samples)
        assert msg['stamp_s'] == pytest.approx(stamp, abs=1e-12)


def test_emg_from_a_recording_gives_the_engine_run_of_the_file(tmp_path, recorded):
    reference = engine.run(scenario.load(config_dir() / 'voluntary.yaml'), duration_s=DURATION_S)
    sc = scenario.load(from_recording(tmp_path, recorded))
    drive = sc.voluntary[0]
    assert drive.recording == recorded and drive.recording_topic == 'emg'
    assert drive.topic is None and drive.rate_hz == RATE_HZ and drive.mvc == 0.2647
    result = engine.run(sc, duration_s=DURATION_S)
    for signal, values in reference.muscle.items():
        assert np.array_equal(result.muscle[signal], values), signal
    assert reference.muscle['activation'][-1, 0] > 0.05


def test_without_mvc_a_recordings_emg_is_scaled_by_its_own_maximum(tmp_path, recorded):
    sc = scenario.load(from_recording(tmp_path, recorded, ('right_quadriceps',), mvc=None))
    assert sc.voluntary[0].excitation.max() == 1.0 and sc.voluntary[0].mvc > 0.0


def test_bad_blocks_of_a_recording_are_left_out_as_live(tmp_path):
    """A non-finite block and a repeat are rejected as the live muscles reject them."""
    blocks = [(*b, MUSCLES) for b in emg_blocks()][:30]
    bad = list(blocks[3])
    bad[3] = bad[3].copy()
    bad[3][5] = np.nan
    good_path, bad_path = tmp_path / 'good.mcap', tmp_path / 'bad.mcap'
    write_emg_recording(good_path, blocks)
    write_emg_recording(bad_path, blocks[:3] + [tuple(bad), blocks[2]] + blocks[3:])
    good = scenario.load(from_recording(tmp_path, good_path, ('right_quadriceps',)))
    worse = scenario.load(from_recording(tmp_path, bad_path, ('right_quadriceps',)))
    assert np.array_equal(good.voluntary[0].excitation, worse.voluntary[0].excitation)


@pytest.mark.parametrize('change, message', [
    ({'recording': 'missing.mcap'}, r"voluntary\.recording: 'missing.mcap' not found"),
    ({'topic': 'elsewhere'}, r"voluntary\.recording: .*no topic 'elsewhere'"),
    ({'recording': None}, r'voluntary\.recording: must be a file name'),
])
def test_a_bad_recording_source_is_refused_naming_the_key(tmp_path, recorded, change,
                                                          message):
    path = from_recording(tmp_path, recorded, ('right_quadriceps',))
    data = yaml.safe_load(path.read_text())
    data['muscles']['right_quadriceps']['voluntary'].update(change)
    with pytest.raises(ValueError, match=message):
        scenario.from_mapping(data, tmp_path)
    del data['muscles']['right_quadriceps']['voluntary']['topic']
    with pytest.raises(ValueError, match=r'recording: give the topic of its EMG too'):
        scenario.from_mapping(data, tmp_path)


def test_a_recording_without_the_muscle_is_refused(tmp_path):
    path = tmp_path / 'other.mcap'
    write_emg_recording(path, [(0.0, 0, 2, np.zeros(2), ('left_quadriceps',))])
    with pytest.raises(ValueError, match=r"no EMG of 'right_quadriceps' on emg"):
        scenario.load(from_recording(tmp_path, path, ('right_quadriceps',)))


def test_export_writes_an_emg_topic_one_row_per_sample_and_muscle(tmp_path, recorded, capsys):
    from fes_sim import cli
    import pandas
    out = tmp_path / 'emg.csv'
    assert cli.main(['export', str(recorded), '-o', str(out)]) == 0
    assert 'wrote' in capsys.readouterr().out
    table = pandas.read_csv(out)
    blocks = list(emg_blocks())
    assert list(table.columns) == ['t', 'log_time_ns', 'message', 'muscle', 'sample', 'value']
    assert len(table) == sum(b[2] for b in blocks) * len(MUSCLES)
    quads = table[table.muscle == 'left_quadriceps']
    expected = np.concatenate([b[3][2 * b[2]:3 * b[2]] for b in blocks])
    np.testing.assert_array_equal(quads.value.to_numpy(), expected)
    np.testing.assert_allclose(quads.t.to_numpy(), quads['sample'].to_numpy() / RATE_HZ,
                               atol=1e-9)
