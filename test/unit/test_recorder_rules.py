"""The recorder's rules without ROS: log times, matched publishers, the end-of-run count wait."""

import struct

from fes_sim.sim.lockstep.recorder_rules import CountWait, LogTimes, PublisherMatch, Rule
from fes_sim.sim.lockstep.step_time import StepTime
from fes_sim.wire.messages import clock_layout, encode_stamped, STEP_ACK_FIELDS, wrench_layout

MS = 1_000_000      # ns


def stamped(sender: str, step_ms: int, kind: int = 1) -> bytes:
    """Return a header-first message from ``sender`` stamped step_ms ms (a StepAck's bytes)."""
    return encode_stamped(STEP_ACK_FIELDS, sender, 0, step_ms * MS, (0, step_ms, kind, ''))


def tf_bytes(sender: str, step_ms: int) -> bytes:
    """Return a TFMessage whose one transform is stamped step_ms ms (count, header)."""
    data = stamped(sender, step_ms)
    return data[:4] + struct.pack('<I', 1) + data[4:]


def clock(sec: int, nanosec: int) -> bytes:
    """Return a rosgraph_msgs/Clock's bytes."""
    return clock_layout().pack((sec, nanosec))


def times(recorded_k: int = 0) -> LogTimes:
    return LogTimes(StepTime(1e-3), 128, lambda: recorded_k, ['controller'], 'body')


def test_stamps_of_this_run_are_log_times_and_the_body_sets_the_run_time():
    log = times()
    assert log.log_time(Rule.JOINT_STATE, '/joint_states', stamped('body', 5)) == \
        (5 * MS, (5, 'body'))
    assert log.sim_k == 5
    # Another sender's joint state is recorded at its stamp but moves nothing.
    assert log.log_time(Rule.JOINT_STATE, '/joint_states', stamped('other', 9)) == \
        (9 * MS, (9, 'other'))
    assert log.sim_k == 5 and log.senders['/joint_states'] == {'body', 'other'}


def test_a_stamp_off_the_grid_or_out_of_reach_is_logged_at_arrival():
    log = times()
    log.log_time(Rule.JOINT_STATE, '/joint_states', stamped('body', 7))
    off_grid = encode_stamped(STEP_ACK_FIELDS, 'muscles', 0, 7 * MS + 400_000, (0, 0, 1, ''))
    assert log.log_time(Rule.STAMPED, '/fes/muscle_states', off_grid) == (7 * MS, None)
    assert log.log_time(Rule.STAMPED, '/fes/muscle_states', stamped('m', 7 + 129)) == \
        (7 * MS, None)
    assert log.log_time(Rule.STAMPED, '/fes/muscle_states', stamped('m', 7 + 128))[1] == \
        (135, 'm')
    assert log.log_time(Rule.STAMPED, '/fes/muscle_states', b'\0\1\0\0') == (7 * MS, None)


def test_only_a_lockstep_source_names_a_step():
    log = times()
    assert log.log_time(Rule.LOCKSTEP, '/fes/stimulation', stamped('controller', 3)) == \
        (3 * MS, (3, 'controller'))
    assert log.log_time(Rule.LOCKSTEP, '/fes/stimulation', stamped('free', 3)) == (0, None)


def test_start_up_repeats_of_a_t0_output_are_written_once():
    log = times()
    first = stamped('body', 0)
    assert log.log_time(Rule.JOINT_STATE, '/joint_states', first) == (0, (0, 'body'))
    assert log.log_time(Rule.JOINT_STATE, '/joint_states', first) == (None, (0, 'body'))
    assert log.log_time(Rule.TF, '/tf', tf_bytes('world', 0)) == (0, None)
    assert log.log_time(Rule.TF, '/tf', tf_bytes('world', 0)) == (None, None)
    assert log.log_time(Rule.TF, '/tf', tf_bytes('world', 2)) == (2 * MS, None)


def test_a_sensor_wrench_is_logged_at_its_stamp_and_its_frame_is_no_sender():
    log = times()
    wrench = wrench_layout('right_foot')
    first = wrench.pack((0, 0, 0.0, 0.0, 358.0, 0.0, 0.0, 0.0))
    topic = '/fes/contact/right_foot'
    assert log.log_time(Rule.SENSOR, topic, first) == (0, None)
    assert log.log_time(Rule.SENSOR, topic, first) == (None, None)      # a start-up repeat
    assert log.log_time(Rule.SENSOR, topic, wrench.pack((0, 4 * MS, *[1.0] * 6))) == \
        (4 * MS, None)
    assert topic not in log.senders          # the count check asks the body, not 'right_foot'
    assert log.log_time(Rule.SENSOR, topic, b'\0\1') == (0, None)


def test_clock_reports_and_latched_topics():
    log = times(recorded_k=4)
    assert log.log_time(Rule.CLOCK, '/clock', clock(0, 3 * MS)) == (3 * MS, None)
    assert log.log_time(Rule.CLOCK, '/clock', b'\0\1') == (0, None)
    report = stamped('muscles', 2)
    assert log.log_time(Rule.REPORT, '/diagnostics', report) == (2 * MS, None)
    assert log.log_time(Rule.REPORT, '/diagnostics', report) == (2 * MS, None)   # no repeats
    assert log.log_time(Rule.REPORT, '/diagnostics', b'') == (0, None)
    assert log.log_time(Rule.LATCHED, '/robot_description', b'anything') == (0, None)


def test_clock_and_tf_stamps_of_either_byte_order_are_log_times():
    log = times(recorded_k=4)
    big_endian_clock = b'\0\0\0\0' + struct.pack('>iI', 0, 2 * MS)
    assert log.log_time(Rule.CLOCK, '/clock', big_endian_clock) == (2 * MS, None)
    little = tf_bytes('world', 3)
    big_endian_tf = b'\0\0\0\0' + struct.pack('>IiII', 1, 0, 3 * MS, 6) + b'world\0'
    assert log.log_time(Rule.TF, '/tf', little) == (3 * MS, None)
    assert log.log_time(Rule.TF, '/tf', big_endian_tf) == (3 * MS, None)
    # No transform, or not a TFMessage: logged at arrival.
    empty = b'\0\1\0\0' + struct.pack('<I', 0)
    assert log.log_time(Rule.TF, '/tf', empty) == (0, None)
    assert log.log_time(Rule.TF, '/tf', little[:12]) == (0, None)
    assert log.log_time(Rule.TF, '/tf', b'') == (0, None)


def match(**options) -> PublisherMatch:
    return PublisherMatch({'body', 'muscles', 'coordinator'}, 'coordinator', ['ctl'],
                          clock='/clock', run_state='/fes/run_state',
                          diagnostics='/diagnostics', muscle_states='/fes/muscle_states',
                          stimulation='/fes/stimulation', **options)


def test_every_run_publisher_the_graph_shows_must_be_matched():
    rule = match()
    assert rule.matched([('/joint_states', 1, ['body', 'foreign'])], {})
    assert not rule.matched([('/joint_states', 0, ['body'])], {})


def test_the_publishers_every_run_has_must_be_in_the_graph():
    rule = match()
    assert not rule.matched([('/clock', 0, [])], {})
    assert rule.matched([('/clock', 1, ['coordinator'])], {})
    senders = {'/fes/muscle_states': {'muscles'}}
    assert not rule.matched([('/diagnostics', 0, [])], senders)
    assert rule.matched([('/diagnostics', 0, [])], {})
    assert not rule.matched([('/fes/stimulation', 0, [])], {})
    assert rule.matched([('/fes/stimulation', 1, ['ctl'])], {})
    # Shown is not enough: the subscription must have matched the controller's publisher.
    assert not rule.matched([('/fes/stimulation', 0, ['ctl'])], {})
    assert not rule.matched([('/fes/stimulation', 1, ['ctl', 'ctl'])], {})
    assert not rule.matched([('/fes/stimulation', 1, ['ctl', 'body'])], {})
    assert rule.matched([('/fes/stimulation', 1, ['ctl', 'foreign'])], {})


def test_the_count_check_waits_for_every_report_then_for_the_messages():
    wait = CountWait(['muscles', 'body'], report_wait_s=2.5, count_wait_s=1.0)
    assert not wait.due(0.0, {})          # no DONE permit yet
    wait.done_since = 10.0
    assert not wait.due(11.0, {})
    assert wait.due(12.5, {})             # a report never came: checked anyway
    wait = CountWait(['muscles'], report_wait_s=2.5, count_wait_s=1.0)
    wait.done_since = 10.0
    wait.reports['muscles'] = {'/diagnostics': 2}
    assert not wait.due(10.5, {'/diagnostics': 1})
    assert wait.due(10.6, {'/diagnostics': 2})
    assert not wait.due(11.4, {'/diagnostics': 1}) and wait.due(11.5, {'/diagnostics': 1})


def test_emg_blocks_are_logged_at_their_arrival_every_one():
    """Ahead of the run, on the grid, repeated: each at the run's time when it came."""
    log = times()
    block = stamped('emg_amplifier', 2)
    assert log.log_time(Rule.ARRIVAL, '/emg', stamped('emg_amplifier', 250)) == (0, None)
    assert log.log_time(Rule.ARRIVAL, '/emg', block) == (0, None)
    assert log.log_time(Rule.ARRIVAL, '/emg', block) == (0, None)          # kept, a repeat
    log.log_time(Rule.JOINT_STATE, '/joint_states', stamped('body', 7))
    assert log.log_time(Rule.ARRIVAL, '/emg', block) == (7 * MS, None)
    assert log.log_time(Rule.ARRIVAL, '/emg', b'') == (7 * MS, None)


def test_a_publisher_that_says_its_step_gets_the_log_times_its_bytes_would_give():
    """LogTimes.stamped_by: the same log times, run time and senders as log_time, unread."""
    read, told = times(), times()
    for log in (read, told):
        assert log.log_time(Rule.JOINT_STATE, '/joint_states', stamped('body', 0))[0] == 0
        assert log.log_time(Rule.STAMPED, '/muscle_states', stamped('muscles', 0))[0] == 0
    body = told.stamped_by(Rule.JOINT_STATE, '/joint_states', 'body')
    muscles = told.stamped_by(Rule.STAMPED, '/muscle_states', 'muscles')
    for k in (1, 2, 7):
        assert body(k) == read.log_time(Rule.JOINT_STATE, '/joint_states',
                                        stamped('body', k))[0] == k * MS
        assert muscles(k) == read.log_time(Rule.STAMPED, '/muscle_states',
                                           stamped('muscles', k))[0] == k * MS
        assert told.sim_k == read.sim_k == k
    assert told.senders == read.senders
    # A later t_0 output (a reset) is no start-up repeat of the first.
    assert told.log_time(Rule.JOINT_STATE, '/joint_states', stamped('body', 0))[0] == 0
