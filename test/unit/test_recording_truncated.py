"""Files a killed writer leaves behind, and files that are not MCAP at all (no rclpy)."""
from pathlib import Path
import shutil
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import breakup_chunk, StreamReader
import pytest

from fes_sim import cli
from fes_sim.recording import McapWriter, Recording
import recording_samples as samples


def chunk_indexes(path):
    with open(path, 'rb') as stream:
        return make_reader(stream).get_summary().chunk_indexes


def messages_in_first_chunks(path, n_chunks):
    """Message count per topic in the first ``n_chunks`` chunks, read by mcap's own reader."""
    counts = dict.fromkeys(samples.TOPICS, 0)
    channels = {}
    seen = 0
    with open(path, 'rb') as stream:
        for record in StreamReader(stream, emit_chunks=True).records:
            if not isinstance(record, Chunk):
                continue
            if seen == n_chunks:
                break
            seen += 1
            for inner in breakup_chunk(record):
                if isinstance(inner, Channel):
                    channels[inner.id] = inner.topic
                elif isinstance(inner, Message):
                    counts[channels[inner.channel_id]] += 1
    return counts


def test_flush_policy_bounds_chunks_in_log_time(tmp_path):
    path = tmp_path / 'full.mcap'
    samples.write_sample(path, n_steps=2500, chunk_size=10**9, flush_interval_ms=500.0)
    chunks = chunk_indexes(path)
    assert len(chunks) == 5
    for chunk in chunks:
        assert chunk.message_end_time - chunk.message_start_time <= 500_000_000


@pytest.mark.parametrize('where', [0.5, 0.02, 0.98])
def test_cut_mid_chunk_reads_up_to_the_last_complete_chunk(tmp_path, where):
    full = tmp_path / 'full.mcap'
    payloads, _, _ = samples.write_sample(full, n_steps=600, chunk_size=40 * 1024)
    chunks = chunk_indexes(full)
    assert len(chunks) >= 4
    cut_chunk = chunks[2]
    cut_at = cut_chunk.chunk_start_offset + int(cut_chunk.chunk_length * where)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[:cut_at])
    expected = messages_in_first_chunks(full, 2)
    with Recording.open(cut) as rec:
        assert not rec.complete
        assert {t: i.count for t, i in rec.topics.items()} == expected
        decoded = rec.decode()
        raw = rec.raw_messages('/joint_states').payloads
    assert len(decoded['/joint_states']) == expected['/joint_states'] > 0
    assert raw == payloads['/joint_states'][:len(raw)]


def test_killed_writer_loses_at_most_the_flush_interval(tmp_path):
    path = tmp_path / 'live.mcap'
    _, log_times, writer = samples.write_sample(path, n_steps=2500, chunk_size=10**9,
                                                close=False)
    # What the operating system holds now is what a SIGKILL would leave.
    snapshot = tmp_path / 'killed.mcap'
    shutil.copyfile(path, snapshot)
    writer.close()
    with Recording.open(snapshot) as rec:
        assert not rec.complete
        last = rec.clock().log_time_ns[-1]
        assert len(rec.muscle_states()) == rec.topics['/muscle_states'].count
    lost_ns = log_times['/clock'][-1] - last
    assert 0 < lost_ns <= 1_000_000_000
    with Recording.open(path) as rec:
        assert rec.complete and rec.topics['/clock'].count == 2500


def test_cut_before_the_first_chunk_has_no_topics(tmp_path):
    full = tmp_path / 'full.mcap'
    samples.write_sample(full, n_steps=50)
    first = chunk_indexes(full)[0]
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[:first.chunk_start_offset + 20])
    with Recording.open(cut) as rec:
        assert rec.topics == {} and rec.message_count == 0 and not rec.complete
    assert cli.main(['info', str(cut)]) == 2    # summarised, with a warning: it is cut


def test_cut_in_the_magic_is_not_mcap(tmp_path):
    full = tmp_path / 'full.mcap'
    with McapWriter(full):
        pass
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[:5])
    with pytest.raises(ValueError, match='not an MCAP file'):
        Recording.open(cut)


@pytest.mark.parametrize('content, message', [
    (b'col_a,col_b\n1,2\n', 'not an MCAP file'), (b'', 'empty file'),
    (None, 'no such file')])
def test_not_mcap_is_a_clear_error(tmp_path, content, message):
    path = tmp_path / 'run.mcap'
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ValueError, match=message):
        Recording.open(path)
    empty_dir = tmp_path / 'bag'
    empty_dir.mkdir()
    with pytest.raises(ValueError, match='a directory with 0 .mcap files'):
        Recording.open(empty_dir)


@pytest.mark.parametrize('command, extra', [
    ('info', []), ('plot', []), ('export', ['-o', 'out.csv'])])
def test_tools_exit_2_without_traceback_on_non_mcap(tmp_path, capsys, command, extra):
    path = tmp_path / 'notes.mcap'
    path.write_text('just text\n')
    extra = [str(tmp_path / e) if e.endswith('.csv') else e for e in extra]
    assert cli.main([command, str(path), *extra]) == 2
    err = capsys.readouterr().err
    assert 'not an MCAP file' in err and 'Traceback' not in err
    assert err.count('\n') == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ['notes.mcap']


@pytest.mark.parametrize('command', ['info', 'plot', 'export'])
def test_tools_exit_2_on_bad_usage(command, capsys):
    assert cli.main([command]) == 2
    assert 'usage:' in capsys.readouterr().err


def test_a_file_process_whose_parent_is_killed_leaves_a_readable_partial_file(tmp_path):
    """background='process': the child keeps what it was sent when its parent dies."""
    path = tmp_path / 'orphan.mcap'
    script = (f'import os, sys\nsys.path.insert(0, {str(Path(__file__).parent)!r})\n'
              'import recording_samples as s\n'
              f'_, log_times, w = s.write_sample({str(path)!r}, n_steps=2500, chunk_size=10**9, '
              "close=False, background='process')\n"
              'w.hand_over(wait=True)\n'             # everything queued is in the pipe
              'os._exit(0)\n')
    subprocess.run([sys.executable, '-c', script], check=True, timeout=60)
    deadline = time.monotonic() + 30
    while True:                                      # the orphaned child finishes on its own
        try:
            with Recording.open(path) as rec:
                if rec.topics.get('/clock') is not None and rec.topics['/clock'].count > 1000:
                    break
        except ValueError:
            pass
        assert time.monotonic() < deadline, 'the file process left no readable file'
        time.sleep(0.1)
    with Recording.open(path) as rec:
        assert not rec.complete
        assert len(rec.muscle_states()) == rec.topics['/muscle_states'].count > 1000


def test_a_file_process_that_fails_says_why(tmp_path):
    writer = McapWriter(tmp_path / 'gone.mcap', background='process')
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    writer._remote._child.kill()                     # the child dies (as on a full disk)
    writer._remote._child.wait()
    writer.write('/clock', b'\x00\x01\x00\x00' + bytes(8), 0)
    with pytest.raises((ValueError, OSError), match='file process'):
        for _ in range(100):
            writer.flush()
            time.sleep(0.01)
        writer.close()


def test_a_failed_file_process_never_raises_in_an_appender_but_in_the_next_write(tmp_path):
    """A publisher's tap hands batches over: the child's failure waits for a checked call."""
    from fes_sim.recording.file_process import BATCH_FRAMES
    writer = McapWriter(tmp_path / 'gone.mcap', background='process')
    writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    append = writer.appender('/clock')
    writer._remote._child.kill()                     # the child dies (as on a full disk)
    writer._remote._child.wait()
    for k in range(4 * BATCH_FRAMES):                # batches handed over: none raises
        append(b'\x00\x01\x00\x00' + bytes(8), k)
    assert writer._remote.error
    with pytest.raises(ValueError, match='the file process failed'):
        writer.write('/clock', b'\x00\x01\x00\x00' + bytes(8), 0)
    with pytest.raises(OSError):
        writer.close()


def test_a_bad_background_is_refused(tmp_path):
    with pytest.raises(ValueError, match="background: must be False, True or 'process'"):
        McapWriter(tmp_path / 'x.mcap', background='thread')
