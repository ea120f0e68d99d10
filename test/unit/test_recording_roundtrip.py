"""Writer -> file -> readers: payloads, schemas, channel metadata, bulk decoding (no rclpy)."""
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
import yaml

from fes_sim.recording import McapWriter, Recording
from fes_sim.recording.schema import offered_qos_profiles_yaml, QosProfile, type_hash
from fes_sim.wire.fields import JOINT_SIGNALS, MUSCLE_SIGNALS, STIMULATION_SIGNALS
from fes_sim.wire.layout import encode_message
from fes_sim.wire.messages import MESSAGE_FIELDS
import recording_samples as samples


@pytest.fixture(scope='module')
def sample(tmp_path_factory):
    path = tmp_path_factory.mktemp('rec') / 'sample.mcap'
    payloads, log_times, _ = samples.write_sample(path, empty_velocity_every=7)
    return path, payloads, log_times


def ros2_messages(path: Path):
    """(topic, log_time, publish_time, data, decoded) for every message, by mcap + mcap_ros2."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [(channel.topic, message.log_time, message.publish_time, message.data, decoded)
                for _, channel, message, decoded in reader.iter_decoded_messages()]


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_payloads_round_trip_bit_identical(tmp_path, compression):
    path = tmp_path / f'{compression}.mcap'
    payloads, log_times, writer = samples.write_sample(path, n_steps=120,
                                                       compression=compression)
    assert writer.counts == {t: len(p) for t, p in payloads.items()}
    theirs = ros2_messages(path)
    with Recording.open(path) as rec:
        assert rec.complete
        for topic, expected in payloads.items():
            raw = rec.raw_messages(topic)
            assert raw.payloads == expected
            assert raw.log_time_ns.tolist() == log_times[topic]
            assert [m[3] for m in theirs if m[0] == topic] == expected


def test_a_background_writer_writes_the_same_records_and_counts_at_once(tmp_path):
    """In the writer's thread or its process: the same messages, chunks and summary as in line."""
    files = {}
    for background in (False, True, 'process'):
        path = tmp_path / f'background_{background}.mcap'
        payloads, _, writer = samples.write_sample(path, n_steps=300, close=False,
                                                   background=background)
        # Counted when given, before the thread has written them.
        assert writer.counts == {t: len(p) for t, p in payloads.items()}
        assert writer.bag_metadata()['message_count'] == sum(map(len, payloads.values()))
        writer.close()
        files[background] = path
    records = {b: [m[:4] for m in ros2_messages(p)] for b, p in files.items()}
    assert records[True] == records[False] == records['process'] and len(records[True]) > 900
    for background in (True, 'process'):
        with open(files[False], 'rb') as a, open(files[background], 'rb') as b:
            line, other = make_reader(a).get_summary(), make_reader(b).get_summary()
            assert line.statistics.chunk_count == other.statistics.chunk_count > 3
            assert line.statistics.channel_message_counts == \
                other.statistics.channel_message_counts
        with Recording.open(files[background]) as rec:
            assert rec.complete


def test_file_is_rosbag2_style(sample):
    path, payloads, _ = sample
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        schemas = summary.schemas
        assert summary.statistics.message_count == sum(len(p) for p in payloads.values())
        assert summary.statistics.chunk_count > 3
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            type_name = schemas[channel.schema_id].name
            assert type_name == samples.TOPICS[channel.topic]
            assert schemas[channel.schema_id].encoding == 'ros2msg'
            assert channel.metadata['topic_type_hash'] == type_hash(type_name)
            assert channel.metadata['offered_qos_profiles'].startswith('- history: keep_last')
        clock = next(c for c in summary.channels.values() if c.topic == '/clock')
        assert yaml.safe_load(clock.metadata['offered_qos_profiles'])[0]['reliability'] == \
            'best_effort'
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    bag = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
    assert bag['version'] == 9 and bag['storage_identifier'] == 'mcap'
    assert bag['ros_distro'] == 'jazzy'
    assert bag['message_count'] == sum(len(p) for p in payloads.values())
    assert bag['relative_file_paths'] == [path.name]
    assert bag['duration']['nanoseconds'] == (len(payloads['/clock']) - 1) * 1_000_000
    by_topic = {t['topic_metadata']['name']: t for t in bag['topics_with_message_count']}
    assert {t: v['message_count'] for t, v in by_topic.items()} == \
        {t: len(p) for t, p in payloads.items()}
    stim_qos = by_topic['/stimulation']['topic_metadata']['offered_qos_profiles']
    assert stim_qos == [QosProfile(durability='transient_local', depth=1).as_dict()]
    assert metadata['scenario'] == {'name': 'sample_swing', 'description': 'synthetic test data'}


def test_every_message_decodes_with_mcap_ros2_and_matches_bulk_decoder(sample):
    path, payloads, _ = sample
    theirs = ros2_messages(path)
    with Recording.open(path) as rec:
        decoded = rec.decode()
    js, ms = decoded['/joint_states'], decoded['/muscle_states']
    st, ck = decoded['/stimulation'], decoded['/clock']
    counters = dict.fromkeys(samples.TOPICS, 0)
    for topic, log_time, publish_time, _, msg in theirs:
        i = counters[topic]
        counters[topic] += 1
        if topic == '/clock':
            assert ck.clock_ns[i] == msg.clock.sec * 10**9 + msg.clock.nanosec
            assert ck.log_time_ns[i] == log_time and ck.publish_time_ns[i] == publish_time
            continue
        target = {'/joint_states': js, '/muscle_states': ms, '/stimulation': st}[topic]
        assert target.stamp_ns[i] == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert target.log_time_ns[i] == log_time
        assert target.publish_time_ns[i] == publish_time
        if topic == '/joint_states':
            assert js.names == tuple(msg.name) and js.frame_id == msg.header.frame_id
            for signal in JOINT_SIGNALS:
                values = list(getattr(msg, signal))
                if values:
                    assert js.__dict__[signal][i].tolist() == values
                else:
                    assert np.isnan(js.__dict__[signal][i]).all()
        elif topic == '/muscle_states':
            assert ms.names == tuple(msg.name)
            for signal in MUSCLE_SIGNALS:
                assert ms.signal(signal)[i].tolist() == list(getattr(msg, signal))
        else:
            assert st.channels[i] == tuple(msg.channel)
            for signal in STIMULATION_SIGNALS:
                assert getattr(st, signal)[i].tolist() == list(getattr(msg, signal))
    assert counters == {t: len(p) for t, p in payloads.items()}
    assert np.isnan(js.velocity[::7]).all() and not np.isnan(js.velocity[1::7]).any()


def test_index_and_chunk_walk_agree(sample):
    path = sample[0]
    with Recording.open(path) as by_index, Recording.open(path, use_index=False) as by_walk:
        assert by_index.topics == by_walk.topics
        a, b = by_index.decode(), by_walk.decode()
    for topic in a:
        for name, value in vars(a[topic]).items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(value, vars(b[topic])[name], equal_nan=True), (topic, name)


def test_stimulation_tidy_table_and_held_setting(sample):
    path, payloads, _ = sample
    with Recording.open(path) as rec:
        st = rec.stimulation()
        table = rec.columns('stimulation')
    n_rows = sum(len(c) for c in st.channels)
    assert all(len(v) == n_rows for v in table.values())
    assert table['channel'][:3].tolist() == [samples.MUSCLES[0], samples.MUSCLES[0],
                                             samples.MUSCLES[1]]
    assert table['frequency'][0] == st.frequency[0][0]
    # The first setting of right_hamstrings is at 10 ms and holds until 20 ms.
    held = st.held('right_hamstrings', np.array([0.005, 0.010, 0.015, 0.020]))
    assert held[0] == 0.0
    assert held[1] == held[2] == st.frequency[1][1]
    assert held[3] == st.frequency[2][1]


def test_non_monotonic_log_times_come_back_sorted(tmp_path):
    rng = np.random.default_rng(3)
    path = tmp_path / 'shuffled.mcap'
    times = [5, 1, 3, 3, 2]
    with McapWriter(path) as writer:
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        for k, t in enumerate(times):
            writer.write('/clock', samples.clock(k), t)
    del rng
    with Recording.open(path) as rec:
        clock = rec.clock()
    assert clock.log_time_ns.tolist() == [1, 2, 3, 3, 5]
    # Stable: of the two at 3 ns, the one written first (k = 2) comes first.
    assert clock.clock_ns.tolist() == [1, 4, 2, 3, 0]


def test_layout_changes_decode_message_by_message(tmp_path):
    rng = np.random.default_rng(1)
    path = tmp_path / 'frames.mcap'
    with McapWriter(path, chunk_size=4096) as writer:
        writer.add_topic('joint_states', 'sensor_msgs/msg/JointState')
        for k in range(60):
            frame = 'world' if k % 3 == 0 else ('base' if k % 3 == 1 else '')
            writer.write('joint_states', samples.joint_state(k * 1000, rng, frame_id=frame),
                         k * 1000)
    theirs = ros2_messages(path)
    with Recording.open(path) as rec:
        js = rec.joint_states()
    assert js.frame_id == 'world'
    assert [list(m[4].position) for m in theirs] == js.position.tolist()


def test_changing_names_give_the_union_of_columns_with_nan_elsewhere(tmp_path):
    """Names that change read back as one row per message, one column per name.

    As from several muscle nodes, or a JointState whose joints change: NaN
    where a message does not name a column.
    """
    rng = np.random.default_rng(2)
    path = tmp_path / 'names.mcap'
    with McapWriter(path) as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(20):
            names = ('a', 'b') if k < 10 else ('a', 'c')
            writer.write('/joint_states', samples.joint_state(k, rng, names=names), k)
    theirs = ros2_messages(path)
    with Recording.open(path) as rec:
        js = rec.joint_states()
        assert len(rec.raw_messages('/joint_states').payloads) == 20
    assert js.names == ('a', 'b', 'c')
    assert js.position.shape == (20, 3)
    for k, message in enumerate(theirs):
        for name, value in zip(message[4].name, message[4].position):
            assert js.position[k, js.index(name)] == value
    assert np.isnan(js.position[:10, 2]).all() and np.isnan(js.position[10:, 1]).all()
    assert not np.isnan(js.position[:, 0]).any()


def test_malformed_payload_names_topic_and_field(tmp_path):
    path = tmp_path / 'bad.mcap'
    good = samples.muscle_states(0, np.random.default_rng(0))
    with McapWriter(path) as writer:
        writer.add_topic('/muscle_states', 'fes_sim_msgs/msg/MuscleStates')
        writer.write('/muscle_states', good[:60], 0)
    with Recording.open(path) as rec:
        with pytest.raises(ValueError, match=r'/muscle_states message 0: field .*truncated'):
            rec.muscle_states()


def test_topic_lookup(sample):
    with Recording.open(sample[0]) as rec:
        assert rec.topic('joint_states').name == '/joint_states'
        assert rec.find_topic('sensor_msgs/msg/JointState') == '/joint_states'
        assert rec.scenario_name == 'sample_swing'
        assert rec.attachments['scenario.yaml'].data.decode() == samples.SCENARIO_TEXT
        with pytest.raises(ValueError, match=r"no topic '/nope'; topics: \["):
            rec.topic('/nope')
        with pytest.raises(ValueError, match='is rosgraph_msgs/msg/Clock, not'):
            rec.joint_states('/clock')


def test_writer_rejects_bad_input(tmp_path):
    with McapWriter(tmp_path / 'w.mcap') as writer:
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        assert writer.add_topic('/clock', 'rosgraph_msgs/Clock') == 1
        with pytest.raises(ValueError, match="topic '/clock' is already registered"):
            writer.add_topic('/clock', 'std_msgs/msg/Header')
        with pytest.raises(ValueError, match="topic '/other' is not registered"):
            writer.write('/other', samples.clock(0), 0)
        with pytest.raises(ValueError, match='CDR little-endian header'):
            writer.write('/clock', b'\x01\x00\x00\x00abcd', 0)
        with pytest.raises(ValueError, match='times must be >= 0'):
            writer.write('/clock', samples.clock(0), -1)
        with pytest.raises(ValueError, match='no share/nope_msgs/msg/X.msg'):
            writer.add_topic('/x', 'nope_msgs/msg/X')
        with pytest.raises(ValueError, match='use set_custom_data'):
            writer.add_metadata('rosbag2', {})
    with pytest.raises(ValueError, match='already closed'):
        writer.write('/clock', samples.clock(0), 0)
    writer.close()
    with pytest.raises(ValueError, match="compression: 'gzip'"):
        McapWriter(tmp_path / 'x.mcap', compression='gzip')


def test_channel_metadata_qos_string(tmp_path):
    path = tmp_path / 'qos.mcap'
    profiles = [QosProfile(), QosProfile(reliability='best_effort', depth=1)]
    with McapWriter(path) as writer:
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', profiles)
    with Recording.open(path) as rec:
        info = rec.topic('/clock')
        assert info.offered_qos_profiles == offered_qos_profiles_yaml(profiles)
        assert info.count == 0 and rec.start_ns is None and rec.duration_s == 0.0
        assert rec.decode()['/clock'].clock_ns.shape == (0,)


def test_unchunked_file_as_rosbag2_fastwrite_writes_it(tmp_path):
    from mcap.writer import Writer

    from fes_sim.recording.schema import ros2msg_schema

    path = tmp_path / 'fastwrite.mcap'
    payloads = [samples.clock(k * 7) for k in range(30)]
    with open(path, 'wb') as stream:
        writer = Writer(stream, use_chunking=False)
        writer.start(profile='ros2')
        schema_id = writer.register_schema('rosgraph_msgs/msg/Clock', 'ros2msg',
                                           ros2msg_schema('rosgraph_msgs/msg/Clock').encode())
        channel_id = writer.register_channel('/clock', 'cdr', schema_id)
        for k, data in enumerate(payloads):
            writer.add_message(channel_id, log_time=k, data=data, publish_time=k)
        writer.finish()
    with Recording.open(path) as rec:
        assert rec.raw_messages('/clock').payloads == payloads
        assert rec.clock().clock_ns.tolist() == [k * 7 for k in range(30)]


def test_corrupt_chunk_is_detected(tmp_path):
    path = tmp_path / 'plain.mcap'
    samples.write_sample(path, n_steps=20, compression='none')
    with open(path, 'rb') as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0]
    data = bytearray(path.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length - 40] ^= 0xFF
    path.write_bytes(bytes(data))
    with Recording.open(path) as rec:
        with pytest.raises(ValueError, match='CRC mismatch'):
            rec.decode()


def test_reading_and_analysis_never_import_rclpy(sample):
    import subprocess
    import sys

    code = ('import sys\n'
            'from fes_sim.recording import Recording\n'
            'from fes_sim import cli\n'
            f'rec = Recording.open({str(sample[0])!r})\n'
            'rec.decode()\n'
            'rec.to_frames()\n'
            "assert cli.main(['info', rec.path.as_posix()]) == 0\n"
            "print(sorted(m for m in ('rclpy', 'matplotlib') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.splitlines()[-1] == '[]'


def test_a_stimulation_message_the_muscles_reject_is_kept_and_changes_nothing(tmp_path):
    """Arrays of other lengths than the channels are recorded and read back as sent.

    The table pads the missing settings with NaN; held() skips the message.
    """
    fields = MESSAGE_FIELDS['fes_sim_msgs/msg/Stimulation']
    sent = [(0, ['a'], [1e-4], [0.05], [40.0]),
            (1, ['a', 'b'], [2e-4], [0.05, 0.05], [50.0, 50.0]),     # one pulse width short
            (2, ['a'], [3e-4], [0.05], [60.0])]
    path = tmp_path / 'bad.mcap'
    with McapWriter(path) as writer:
        writer.add_topic('/fes/stimulation', 'fes_sim_msgs/msg/Stimulation')
        for k, channels, pw, i, f in sent:
            values = {'header.stamp.sec': 0, 'header.stamp.nanosec': k * 10**6,
                      'header.frame_id': 'controller', 'channel': channels,
                      'pulse_width': np.array(pw), 'intensity': np.array(i),
                      'frequency': np.array(f)}
            writer.write('/fes/stimulation', encode_message(values, fields), k * 10**6)
    with Recording.open(path) as rec:
        st = rec.stimulation()
    assert st.channels == (('a',), ('a', 'b'), ('a',))
    assert [p.tolist() for p in st.pulse_width] == [[1e-4], [2e-4], [3e-4]]
    table = st.table()
    assert table['channel'].tolist() == ['a', 'a', 'b', 'a']
    assert np.array_equal(table['pulse_width'], [1e-4, 2e-4, np.nan, 3e-4], equal_nan=True)
    assert st.held('a', np.array([0.0, 1e-3, 2e-3])).tolist() == [40.0, 40.0, 60.0]


@pytest.mark.parametrize('background', [False, True, 'process'])
def test_an_appender_writes_what_write_writes(tmp_path, background):
    """McapWriter.appender: write() without its checks, the same records and counts."""
    clock = MESSAGE_FIELDS['rosgraph_msgs/msg/Clock']
    names = [field for field, _ in clock]
    payloads = [encode_message(dict(zip(names, (k // 1000, k % 1000 * 10**6))), clock)
                for k in range(500)]
    files = {}
    for how in ('write', 'appender'):
        path = tmp_path / f'{how}.mcap'
        with McapWriter(path, background=background) as writer:
            writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
            append = writer.appender('/clock')
            for k, data in enumerate(payloads):
                if how == 'write':
                    writer.write('/clock', data, k * 10**6)
                else:
                    append(data, k * 10**6)
            assert writer.counts == {'/clock': 500}
        files[how] = [m[:4] for m in ros2_messages(path)]
    assert files['write'] == files['appender'] and len(files['write']) == 500
    with McapWriter(tmp_path / 'x.mcap') as writer:
        with pytest.raises(ValueError, match="topic '/nowhere' is not registered"):
            writer.appender('/nowhere')
