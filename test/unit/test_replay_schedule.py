"""Replay without ROS: which message goes out at which wall time, QoS choice, bad input.

The wall clock is a fake that only moves when play() waits or a publish
takes time, so every publication time is exact.
"""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fes_sim import cli
from fes_sim.recording import McapWriter, offered_qos_profiles_yaml, QosProfile, RawMessage
from fes_sim.recording import Recording
from fes_sim.recording.replay_plan import (adapt_qos, Event, EventKind, flow_controlled_qos,
                                           FLOW_WINDOW, parse_offered_qos, plan_replay, play,
                                           progress_line, ReplayPlan, ReplayStats, schedule)
from fes_sim.recording.schema import CLOCK_QOS
from recording_samples import clock, stimulation, TOPICS, write_sample

MS = 1_000_000


class FakeWall:
    """A wall clock (s) and a stop flag; wait() advances the clock, stop_after() sets the flag."""

    def __init__(self, start: float = 100.0) -> None:
        self.t = start
        self._set = False
        self.waits: list = []

    def now(self) -> float:
        return self.t

    def is_set(self) -> bool:
        return self._set

    def set(self) -> None:  # noqa: A003 (threading.Event interface)
        self._set = True

    def wait(self, timeout: float) -> bool:
        self.waits.append(timeout)
        self.t += timeout
        return self._set


def messages(log_times_ms, topic='/a'):
    return [RawMessage(topic, int(t * MS), int(t * MS), b'\x00\x01\x00\x00' + bytes([i]))
            for i, t in enumerate(log_times_ms)]


def test_schedule_ticks_before_the_first_message_of_each_log_time():
    msgs = messages([10, 10, 12, 15])
    events = list(schedule(msgs, rate=1.0))
    assert [(e.kind, e.log_time_ns // MS) for e in events] == [
        (EventKind.CLOCK, 10), (EventKind.MESSAGE, 10), (EventKind.MESSAGE, 10),
        (EventKind.CLOCK, 12), (EventKind.MESSAGE, 12),
        (EventKind.CLOCK, 15), (EventKind.MESSAGE, 15)]
    assert [e.payload for e in events if e.kind is EventKind.MESSAGE] == [m.payload for m in msgs]
    assert all(e.topic == '/clock' and e.payload == b'' for e in events
               if e.kind is EventKind.CLOCK)


@pytest.mark.parametrize('rate, offsets', [
    (1.0, [0.0, 0.002, 0.005]), (2.0, [0.0, 0.001, 0.0025]), (0.5, [0.0, 0.004, 0.010]),
    (0.0, [0.0, 0.0, 0.0])])
def test_schedule_offsets_are_log_time_over_rate(rate, offsets):
    events = [e for e in schedule(messages([10, 12, 15]), rate) if e.kind is EventKind.MESSAGE]
    assert [e.offset_s for e in events] == pytest.approx(offsets, abs=1e-12)


def test_schedule_start_and_tick_only_topics():
    msgs = sorted(messages([0, 1, 2], '/clock') + messages([1, 3], '/b'),
                  key=lambda m: m.log_time_ns)
    events = list(schedule(msgs, 1.0, start_ns=-MS, tick_topics={'/clock'}))
    assert [(e.kind.value, e.topic, e.log_time_ns // MS) for e in events] == [
        ('clock', '/clock', 0), ('clock', '/clock', 1), ('message', '/b', 1),
        ('clock', '/clock', 2), ('clock', '/clock', 3), ('message', '/b', 3)]
    assert events[0].offset_s == pytest.approx(0.001)


def test_schedule_rejects_a_negative_rate():
    with pytest.raises(ValueError, match='--rate must be >= 0'):
        list(schedule(messages([0]), -1.0))


def run_play(events, wall, publish_cost_s=0.0, **kwargs):
    sent = []

    def publish(event):
        sent.append((wall.t, event))
        wall.t += publish_cost_s
    stats = play(lambda: iter(events), publish, wall, now=wall.now, **kwargs)
    return sent, stats


def test_play_publishes_each_event_when_due():
    events = list(schedule(messages([10, 10, 12, 15, 40]), rate=0.5))
    wall = FakeWall(100.0)
    sent, stats = run_play(events, wall)
    assert [t for t, _ in sent] == pytest.approx([100.0 + e.offset_s for e in events])
    assert [e for _, e in sent] == events
    assert (stats.messages, stats.ticks, stats.passes, stats.stopped) == (5, 4, 1, False)
    assert stats.max_lag_s == pytest.approx(0.0, abs=1e-12)
    assert stats.wall_s == pytest.approx(0.060)
    assert stats.last_log_time_ns == 40 * MS


def test_play_at_rate_zero_never_waits():
    wall = FakeWall()
    sent, stats = run_play(list(schedule(messages(range(0, 1000, 7)), 0.0)), wall)
    assert wall.waits == [] and len(sent) == stats.messages + stats.ticks == 2 * 143


def test_play_catches_up_late_events_without_dropping_them():
    # Each publication takes 3 ms; messages are due every 1 ms.
    events = list(schedule(messages(range(10)), rate=1.0, tick_topics={'/a'}))
    wall = FakeWall(0.0)
    sent, stats = run_play(events, wall, publish_cost_s=0.003)
    assert len(sent) == 10 and wall.waits == []
    assert [t for t, _ in sent] == pytest.approx([0.003 * k for k in range(10)])
    assert stats.max_lag_s == pytest.approx(0.018)


def test_play_stops_within_one_wait():
    events = list(schedule(messages(range(0, 100, 10)), rate=1.0))
    wall = FakeWall(0.0)
    sent = []

    def publish(event):
        sent.append(event)
        if len(sent) == 5:
            wall.set()
    stats = play(lambda: iter(events), publish, wall, now=wall.now, loop=True)
    assert len(sent) == 5 and stats.stopped and stats.passes == 0


def test_play_loops_each_pass_anchored_where_it_starts():
    events = list(schedule(messages([0, 5, 20]), rate=1.0))
    wall = FakeWall(0.0)
    sent = []
    passes = []

    def passes_factory():
        passes.append(wall.t)
        if len(passes) == 3:
            wall.set()
        return iter(events)

    def publish(event):
        sent.append((wall.t, event.log_time_ns))
    stats = play(passes_factory, publish, wall, now=wall.now, loop=True)
    assert stats.passes == 2 and stats.stopped
    assert passes == pytest.approx([0.0, 0.020, 0.040])
    assert [t for t, _ in sent] == pytest.approx([0, 0, 0.005, 0.005, 0.020, 0.020,
                                                  0.020, 0.020, 0.025, 0.025, 0.040, 0.040])


def test_play_loop_of_an_empty_pass_ends():
    wall = FakeWall()
    stats = play(lambda: iter(()), lambda e: None, wall, now=wall.now, loop=True)
    assert stats.passes == 1 and not stats.stopped


def test_progress_every_interval_of_wall_time():
    events = list(schedule(messages(range(0, 12_000, 100)), rate=1.0, tick_topics={'/a'}))
    wall = FakeWall(0.0)
    reports = []
    play(lambda: iter(events), lambda e: None, wall, now=wall.now,
         progress=lambda s: reports.append((wall.t, s.ticks)), progress_every_s=5.0)
    assert reports == [(pytest.approx(5.0), 51), (pytest.approx(10.0), 101)]


# -- plan: the recording's topics, QoS and bad input


@pytest.fixture(scope='module')
def sample(tmp_path_factory):
    path = tmp_path_factory.mktemp('replay') / 'run.mcap'
    payloads, log_times, _ = write_sample(path, n_steps=60)
    return path, payloads, log_times


def test_plan_adapts_recorded_qos_and_reads_clock_as_ticks(sample):
    path, payloads, _ = sample
    with Recording.open(path) as rec:
        plan = plan_replay(rec, None, rate=2.0)
    assert plan.warnings == () and plan.complete
    topics = {t.name: t for t in plan.topics}
    assert sorted(topics) == ['/joint_states', '/muscle_states', '/stimulation']
    assert plan.tick_topics == ('/clock',)
    assert topics['/joint_states'].qos == QosProfile()
    assert topics['/muscle_states'].qos == QosProfile(depth=5)
    assert topics['/stimulation'].qos == QosProfile(durability='transient_local', depth=1)
    assert topics['/joint_states'].message_class.__name__ == 'JointState'
    assert plan.message_count == sum(len(payloads[t]) for t in topics)
    assert (plan.start_ns, plan.end_ns) == (0, 59 * MS)
    assert plan.wall_duration_s == pytest.approx(0.0295)


def test_plan_at_rate_zero_keeps_a_window_of_the_reliable_volatile_topics_and_clock(sample):
    path, _, _ = sample
    with Recording.open(path) as rec:
        paced, unpaced = plan_replay(rec, None, rate=1.0), plan_replay(rec, None, rate=0)
    assert not paced.flow_controlled and unpaced.flow_controlled
    assert paced.clock_qos == QosProfile(depth=1)
    assert unpaced.clock_qos == QosProfile(depth=FLOW_WINDOW)
    topics = {t.name: t.qos for t in unpaced.topics}
    assert topics['/joint_states'] == QosProfile(depth=FLOW_WINDOW)
    assert topics['/muscle_states'] == QosProfile(depth=FLOW_WINDOW)
    # Latched: a late subscriber gets the recorded depth, as from the recorded publisher.
    assert topics['/stimulation'] == QosProfile(durability='transient_local', depth=1)
    assert flow_controlled_qos(QosProfile(reliability='best_effort')) == \
        QosProfile(reliability='best_effort')
    assert flow_controlled_qos(QosProfile(history='keep_all')) == QosProfile(depth=FLOW_WINDOW)
    # The publishers that wait for acknowledgements (and get short heartbeats).
    assert paced.flow_topics == []
    assert unpaced.flow_topics == ['/joint_states', '/muscle_states', '/stimulation', '/clock']


def test_plan_named_topics_with_or_without_slash(sample):
    path, _, _ = sample
    with Recording.open(path) as rec:
        plan = plan_replay(rec, ['stimulation', '/stimulation', '/clock'], rate=0)
    assert [t.name for t in plan.topics] == ['/stimulation']
    assert plan.read_topics == ['/stimulation', '/clock'] and plan.wall_duration_s == 0.0


@pytest.mark.parametrize('topics, rate, match', [
    (['/nope'], 1.0, r"no topic '/nope'; topics: \['/clock', '/joint_states'"),
    (None, -0.5, '--rate must be >= 0'),
    (None, float('nan'), '--rate must be >= 0')])
def test_plan_bad_input(sample, topics, rate, match):
    path, _, _ = sample
    with Recording.open(path) as rec, pytest.raises(ValueError, match=match):
        plan_replay(rec, topics, rate)


def test_plan_robot_description_is_latched_and_unknown_types_skipped(tmp_path):
    path = tmp_path / 'rd.mcap'
    with McapWriter(path) as writer:
        # Recorded volatile (a default publisher): replayed latched all the same.
        writer.add_topic('/robot_description', 'std_msgs/msg/String')
        writer.add_topic('/other', 'not_a_pkg/msg/Thing', schema_text='int32 x\n',
                         type_description_hash='RIHS01_' + '0' * 64)
        writer.write('/robot_description', b'\x00\x01\x00\x00\x02\x00\x00\x00a\x00', 5)
        writer.write('/other', b'\x00\x01\x00\x00\x07\x00\x00\x00', 6)
    with Recording.open(path) as rec:
        plan = plan_replay(rec)
        assert [t.name for t in plan.topics] == ['/robot_description']
        assert plan.topics[0].qos == QosProfile(durability='transient_local', depth=10)
        assert plan.tick_topics == () and (plan.start_ns, plan.end_ns) == (5, 5)
        assert len(plan.warnings) == 1 and 'not_a_pkg/msg/Thing is not installed' \
            in plan.warnings[0]
        with pytest.raises(ValueError, match='cannot replay /other: .* not installed'):
            plan_replay(rec, ['/other'])


def test_plan_of_a_cut_file_warns(tmp_path):
    path = tmp_path / 'cut.mcap'
    _, log_times, writer = write_sample(path, n_steps=100, flush_interval_ms=20.0, close=False)
    with Recording.open(path) as rec:
        plan = plan_replay(rec)
        assert not plan.complete and 'not finalised' in plan.warnings[-1]
        assert 0 < plan.end_ns < log_times['/joint_states'][-1]
    writer.close()


def test_parse_offered_qos_round_trip_and_legacy():
    profiles = [QosProfile(depth=7), CLOCK_QOS,
                QosProfile(durability='transient_local', deadline=(1, 5), history='keep_all')]
    assert parse_offered_qos(offered_qos_profiles_yaml(profiles)) == profiles
    assert parse_offered_qos('') == []
    legacy = ('- history: 1\n  depth: 3\n  reliability: 2\n  durability: 1\n'
              '  deadline:\n    sec: 0\n    nsec: 0\n')
    assert parse_offered_qos(legacy) == [QosProfile(
        history='keep_last', depth=3, reliability='best_effort', durability='transient_local',
        deadline=(0, 0))]
    for bad in ('- reliability: sometimes\n', '{a: 1}', '- [1, 2]\n', ': : :'):
        with pytest.raises(ValueError, match='offered_qos_profiles'):
            parse_offered_qos(bad)


@pytest.mark.parametrize('offers, expected', [
    ([], QosProfile()),
    ([QosProfile(depth=3), QosProfile(reliability='best_effort', depth=8)],
     QosProfile(reliability='best_effort', depth=8)),
    ([QosProfile(durability='transient_local'), QosProfile()], QosProfile()),
    ([QosProfile(durability='transient_local', depth=1, deadline=(0, 10_000_000))],
     QosProfile(durability='transient_local', depth=1)),
    ([QosProfile(history='keep_all', depth=0)], QosProfile(history='keep_all', depth=1)),
    ([QosProfile(reliability='system_default', durability='system_default')], QosProfile())])
def test_adapt_qos_like_ros2_bag_play(offers, expected):
    assert adapt_qos(offers, '/x') == expected


def test_adapt_qos_latches_robot_description_in_any_namespace():
    latched = QosProfile(durability='transient_local', depth=1)
    assert adapt_qos([], '/robot_description') == latched
    assert adapt_qos([CLOCK_QOS], '/human/robot_description') == latched
    assert adapt_qos([], '/robot_description_semantic') == QosProfile()


def test_progress_line():
    plan = ReplayPlan(Path('x'), (), (), 2.0, True, 0, 10 * 10**9, True, ())
    stats = ReplayStats(passes=1, messages=1234, last_log_time_ns=2_500_000_000, lag_s=0.0015)
    assert progress_line(stats, plan) == ('t = 2.50 s of 10.00 s (25 %), 1234 messages, pass 2, '
                                          '1.5 ms late')
    unpaced = replace(plan, rate=0.0, loop=False)
    assert progress_line(ReplayStats(), unpaced) == 't = 0.00 s of 10.00 s (0 %), 0 messages'


# -- streaming reader: log-time order across chunks


def test_iter_raw_messages_merges_chunks_in_log_time_order(tmp_path):
    path = tmp_path / 'order.mcap'
    # Out-of-order log times across small chunks, ties between topics.
    times = [5, 1, 9, 3, 3, 7, 0, 9, 2, 8, 6, 4]
    written = []
    with McapWriter(path, compression='none', chunk_size=64) as writer:
        writer.add_topic('/clock', TOPICS['/clock'], CLOCK_QOS)
        writer.add_topic('/stimulation', TOPICS['/stimulation'])
        rng = np.random.default_rng(3)
        for k, t in enumerate(times):
            topic, data = (('/clock', clock(t * MS)) if k % 2 else
                           ('/stimulation', stimulation(t * MS, ('a',), rng)))
            writer.write(topic, data, t * MS)
            written.append((t * MS, k, topic, data))
    with Recording.open(path) as rec:
        assert len(rec._scan.chunks) > 3
        got = [(m.log_time_ns, m.topic, m.payload) for m in rec.iter_raw_messages()]
        only = [m.payload for m in rec.iter_raw_messages(['stimulation'])]
        assert only == rec.raw_messages('/stimulation').payloads
    assert got == [(t, topic, data) for t, _, topic, data in sorted(written)]


def test_iter_raw_messages_equals_raw_messages_per_topic(sample):
    path, payloads, log_times = sample
    with Recording.open(path) as rec:
        got = list(rec.iter_raw_messages())
    assert [m.log_time_ns for m in got] == sorted(m.log_time_ns for m in got)
    for topic in TOPICS:
        assert [m.payload for m in got if m.topic == topic] == payloads[topic]
        assert [m.log_time_ns for m in got if m.topic == topic] == log_times[topic]


def test_clock_ticks_of_a_sample_are_its_log_times(sample):
    path, _, log_times = sample
    with Recording.open(path) as rec:
        plan = plan_replay(rec, ['/stimulation'], rate=1.0)
        events = list(schedule(rec.iter_raw_messages(plan.read_topics), plan.rate,
                               plan.start_ns, plan.tick_topics))
    ticks = [e.log_time_ns for e in events if e.kind is EventKind.CLOCK]
    assert ticks == log_times['/clock']
    sent = [e for e in events if e.kind is EventKind.MESSAGE]
    assert [e.log_time_ns for e in sent] == log_times['/stimulation']
    assert all(isinstance(e, Event) and e.offset_s == e.log_time_ns * 1e-9 for e in sent)


# -- command line: bad input, before anything touches ROS


@pytest.mark.parametrize('make, args, message', [
    (lambda p: p.write_bytes(b'not an mcap file'), [], 'not an MCAP file'),
    (lambda p: p.write_bytes(b''), [], 'empty file'),
    (lambda p: None, [], 'no such file'),
    (lambda p: write_sample(p, n_steps=5), ['--topics', '/joint_states', '/nope'],
     "no topic '/nope'"),
    (lambda p: write_sample(p, n_steps=5), ['--rate', '-1'], '--rate must be >= 0'),
    (lambda p: write_sample(p, n_steps=5), ['--delay', '-1'], '--delay must be >= 0'),
])
def test_play_bad_input_exit_2_one_line(tmp_path, capsys, make, args, message):
    path = tmp_path / 'in.mcap'
    make(path)
    assert cli.main(['play', str(path), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith('fes-sim play: error: ') and message in err
    assert err.count('\n') == 1 and 'Traceback' not in err


def test_play_bad_usage_exit_2(capsys):
    assert cli.main(['play', '--rate', 'fast']) == 2
    assert 'usage: fes-sim play' in capsys.readouterr().err
