"""Replay of a long recording: streaming read, throughput to a subscriber, pacing.

Generates a synthetic recording (default 60 s of simulated time at 1 kHz:
JointState of 36 joints, MuscleStates of 4 muscles, Clock, Stimulation every
10 ms; test/unit/recording_samples.py), then prints:

- reading every message in log-time order: Recording.iter_raw_messages
  (streaming, chunk by chunk) against Recording.raw_messages of every topic
  merged, wall time and peak Python memory (tracemalloc) of each, and ratios;
- fes-sim play at rate 0 (as fast as possible, flow controlled: the player
  waits for the subscriber's acknowledgements) to a plain rclpy subscriber in
  another process (reliable, depth 1000, messages deserialized, its own
  SingleThreadedExecutor): events/s until the last is acknowledged, and
  messages received; again without the latched /stimulation (depth 1: a
  round trip per message), the volatile topics alone;
- the same at --paced-rate (default 1) over the first --paced-seconds: how
  late events went out (median, 99th percentile, max), messages received.

Run from the repository root in the project environment (source
scripts/env.sh): python bench/bench_replay.py [--seconds S] [--paced-seconds S]
"""

import argparse
import heapq
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tracemalloc

REPO_ROOT = Path(__file__).resolve().parents[1]
# Loopback-only DDS unless the caller chose otherwise (fes_sim.ros.dds).
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE',
                      str(REPO_ROOT / 'config' / 'fastdds_localhost.xml'))
os.environ.setdefault('ROS_DOMAIN_ID', '178')
sys.path.insert(0, str(REPO_ROOT / 'test' / 'unit'))
sys.path.insert(0, str(REPO_ROOT))

SUBSCRIBER = r"""
import sys, threading, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from fes_sim.recording.reader import Recording
from fes_sim.recording.replay_plan import message_class
rclpy.init()
from rclpy.executors import SingleThreadedExecutor
node = rclpy.create_node('bench_replay_subscriber')
executor = SingleThreadedExecutor()
executor.add_node(node)
counts = {}
# A plain rclpy subscriber: reliable, depth 1000, messages deserialized.
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
with Recording.open(sys.argv[1]) as rec:
    for info in rec.topics.values():
        counts[info.name] = 0
        def on_message(data, name=info.name):
            counts[name] += 1
        node.create_subscription(message_class(info.type), info.name, on_message, qos)
# The player says when it is done (a line on stdin): then until 1 s without a message.
done = threading.Event()
threading.Thread(target=lambda: (sys.stdin.readline(), done.set()), daemon=True).start()
print('ready', flush=True)
last, last_total = time.monotonic(), 0
while not done.is_set() or time.monotonic() - last < 1.0:
    executor.spin_once(timeout_sec=0.1)
    total = sum(counts.values())
    if total != last_total:
        last, last_total = time.monotonic(), total
print(sum(n for t, n in counts.items() if t != '/clock'), counts.get('/clock', 0), flush=True)
"""


def generate(path: Path, seconds: float) -> int:
    from recording_samples import write_sample
    payloads, _, _ = write_sample(path, n_steps=int(round(seconds * 1000)),
                                  chunk_size=768 * 1024)
    return sum(len(p) for p in payloads.values())


def read_streaming(path: Path) -> int:
    from fes_sim.recording import Recording
    with Recording.open(path) as rec:
        return sum(1 for _ in rec.iter_raw_messages())


def read_all(path: Path) -> int:
    from fes_sim.recording import Recording
    with Recording.open(path) as rec:
        per_topic = [rec.raw_messages(t) for t in rec.topics]
        merged = heapq.merge(*[zip(r.log_time_ns.tolist(), r.payloads) for r in per_topic],
                             key=lambda item: item[0])
        return sum(1 for _ in merged)


def measured(function, path: Path) -> tuple:
    """Return (result, wall s, peak traced memory in bytes); timed without tracemalloc."""
    start = time.perf_counter()
    n = function(path)
    wall = time.perf_counter() - start
    tracemalloc.start()
    function(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return n, wall, peak


def replay(path: Path, rate: float, seconds: float = 0.0, topics: list = None) -> tuple:
    """Play to a subscriber process; return (events, messages, wall s, lags, received).

    received: (messages, /clock ticks) the subscriber counted. topics: those to
    play (default all).
    """
    import rclpy
    from fes_sim.recording import Recording
    from fes_sim.recording.replay_plan import FLOW_HEARTBEAT_S, plan_replay, play, schedule
    from fes_sim.ros.dds import writer_heartbeats
    from fes_sim.ros.player import Player
    child = subprocess.Popen([sys.executable, '-c', SUBSCRIBER, str(path)], cwd=REPO_ROOT,
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == 'ready'
    context = rclpy.Context()
    lags = []
    try:
        with Recording.open(path) as rec:
            plan = plan_replay(rec, topics, rate)
            # As fes-sim play does (fes_sim.ros.player.ros_replay).
            with writer_heartbeats(plan.flow_topics, FLOW_HEARTBEAT_S):
                rclpy.init(context=context)
                player = Player(plan, context=context)
            stop = threading.Event()
            assert player.wait_for_subscribers(30.0), 'the subscriber did not match within 30 s'
            time.sleep(0.5)
            limit = plan.start_ns + int(seconds * 1e9) if seconds else None

            def passes():
                events = schedule(rec.iter_raw_messages(plan.read_topics), plan.rate,
                                  plan.start_ns, plan.tick_topics)
                for event in events:
                    if limit is not None and event.log_time_ns > limit:
                        return
                    yield event
            anchors = []

            def now():
                t = time.monotonic()
                if len(anchors) < 2:
                    anchors.append(t)  # play()'s start, then its pass anchor
                return t

            # What Player.run sends with: at rate 0 flow controlled (it waits for
            # the subscriber's acknowledgements), else the publisher itself.
            send = player.sender(stop)

            def publish(event):
                lags.append(time.monotonic() - anchors[1] - event.offset_s)
                send(event)
            start = time.perf_counter()
            stats = play(passes, publish, stop, now=now)
            # At rate 0 the replay ends when everything is acknowledged: timed with it.
            acked = player.flush(None if plan.flow_controlled else 5.0, stop)
            wall = time.perf_counter() - start
            assert acked or not plan.flow_controlled
            player.destroy()
        received = tuple(int(v) for v in child.communicate('done\n', timeout=60)[0].split())
    finally:
        if child.poll() is None:
            child.kill()
        rclpy.try_shutdown(context=context)
    return stats.messages + stats.ticks, stats.messages, wall, lags, received


def measure(seconds: float = 60.0, paced_seconds: float = 10.0, paced_rate: float = 1.0,
            say=print) -> dict:
    """Measure reading and replay figures of one synthetic recording (module docstring)."""
    figures: dict = {'seconds': seconds}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'run.mcap'
        n = generate(path, seconds)
        say(f'{path.stat().st_size / 1e6:.1f} MB, {n} messages, {seconds:g} s at 1 kHz')
        n1, wall1, peak1 = measured(read_streaming, path)
        n2, wall2, peak2 = measured(read_all, path)
        assert n1 == n2 == n
        say(f'read in log-time order: iter_raw_messages {wall1:.2f} s '
            f'({n / wall1 / 1e3:.0f}k msg/s), peak {peak1 / 1e6:.1f} MB; raw_messages + '
            f'merge {wall2:.2f} s, peak {peak2 / 1e6:.1f} MB: memory ratio '
            f'{peak2 / peak1:.0f}x, time ratio {wall2 / wall1:.2f}')
        figures['read'] = {'messages': n, 'streaming_s': wall1, 'streaming_peak_mb': peak1 / 1e6,
                           'all_s': wall2, 'all_peak_mb': peak2 / 1e6,
                           'memory_ratio': peak2 / peak1, 'time_ratio': wall2 / wall1}
        events, messages, wall, _, received = replay(path, 0.0)
        say(f'rate 0: {events} events ({messages} messages + /clock) in {wall:.2f} s, '
            f'{events / wall / 1e3:.1f}k events/s, {seconds / wall:.1f}x real time; '
            f'subscriber got {received[0]} of {messages} messages, {received[1]} of '
            f'{events - messages} ticks')
        figures['rate_0'] = {'events': events, 'wall_s': wall, 'events_per_s': events / wall,
                             'rtf': seconds / wall, 'received': received[0],
                             'messages': messages}
        # The latched /stimulation (depth 1) waits a round trip per message: the
        # volatile topics alone.
        events, messages, wall, _, received = replay(path, 0.0,
                                                     topics=['/joint_states', '/muscle_states'])
        say(f'rate 0, volatile topics only: {events} events in {wall:.2f} s, '
            f'{events / wall / 1e3:.1f}k events/s, {seconds / wall:.1f}x real time; '
            f'subscriber got {received[0]} of {messages} messages, {received[1]} of '
            f'{events - messages} ticks')
        figures['rate_0_volatile'] = {'events': events, 'wall_s': wall,
                                      'events_per_s': events / wall, 'rtf': seconds / wall,
                                      'received': received[0], 'messages': messages}
        events, messages, wall, lags, received = replay(path, paced_rate, paced_seconds)
        lags_ms = sorted(lag * 1e3 for lag in lags)
        p99 = lags_ms[int(0.99 * (len(lags_ms) - 1))]
        say(f'rate {paced_rate:g}: {paced_seconds:g} s in {wall:.3f} s wall; '
            f'late by median {statistics.median(lags_ms):.3f} ms, p99 '
            f'{p99:.3f} ms, max {lags_ms[-1]:.3f} ms; '
            f'subscriber got {received[0]} of {messages} messages, {received[1]} of '
            f'{events - messages} ticks')
        figures['paced'] = {'rate': paced_rate, 'seconds': paced_seconds, 'wall_s': wall,
                            'late_median_ms': statistics.median(lags_ms), 'late_p99_ms': p99,
                            'late_max_ms': lags_ms[-1], 'received': received[0],
                            'messages': messages}
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=60.0, help='simulated s to record')
    parser.add_argument('--paced-seconds', type=float, default=10.0,
                        help='s of the recording to replay paced')
    parser.add_argument('--paced-rate', type=float, default=1.0, help='rate of the paced replay')
    args = parser.parse_args()
    measure(args.seconds, args.paced_seconds, args.paced_rate)
    return 0


if __name__ == '__main__':
    sys.exit(main())
