"""Loading a long recording into arrays: fes_sim's reader against mcap-ros2-support's decoder.

Generates a synthetic recording (default 10 min of simulated time at 1 kHz:
sensor_msgs/JointState of the 36 Human 36 joints and fes_sim_msgs/MuscleStates
of 4 muscles, every message serialized by rclpy.serialization), written with
fes_sim.recording.McapWriter. Then loads both topics into (n_msgs, n) float64
arrays two ways and prints the median wall time of each and their ratio:

- fes_sim.recording.Recording (vectorised CDR decoding, no rclpy);
- mcap's reader with mcap_ros2.decoder.DecoderFactory, one decoded message
  object per message copied into preallocated arrays.

Run from the repository root in the project environment (source
scripts/env.sh): python bench/bench_analysis.py [--minutes M] [--repeats N]
[--ros2-repeats N] [--file PATH] [--keep]
"""

import argparse
from pathlib import Path
import statistics
import sys
import tempfile
import time

import numpy as np

MUSCLES = ('right_quadriceps', 'right_hamstrings', 'left_quadriceps', 'left_hamstrings')
RATE_HZ = 1000


def generate(path: Path, minutes: float) -> int:
    """Write the synthetic recording to ``path``; return its message count.

    Messages are filled into preallocated CDR layouts (fes_sim.wire.messages, checked
    once against rclpy.serialization.serialize_message, as the nodes publish
    them), with the signals computed a block of steps at a time.
    """
    from fes_sim_msgs.msg import MuscleStates
    from sensor_msgs.msg import JointState

    from fes_sim.body.urdf import JOINT_NAMES
    from fes_sim.recording import McapWriter
    from fes_sim.ros.fast_io import fixed_layout
    from fes_sim.ros.topics import MUSCLE_FIELDS
    from fes_sim.wire.messages import MODEL_STATE_FIELDS, model_state_constants

    n = int(round(minutes * 60 * RATE_HZ))
    nj, nm = len(JOINT_NAMES), len(MUSCLES)
    joints = fixed_layout(JointState, '', JOINT_NAMES,
                          [('position', nj), ('velocity', nj), ('effort', nj)])
    # No model states: the DEMAR signals and fatigue of four muscles.
    muscles = fixed_layout(MuscleStates, '', MUSCLES, [(f, nm) for f in MUSCLE_FIELDS],
                           tail=MODEL_STATE_FIELDS, tail_constants=model_state_constants([]))
    if joints is None or muscles is None:
        raise RuntimeError('bench_analysis: CDR layout differs from the serializer')
    joint_views = [joints.view(f) for f in ('position', 'velocity', 'effort')]
    muscle_views = [muscles.view(f) for f in MUSCLE_FIELDS]
    phase_j = np.linspace(0.0, np.pi, nj)
    phase_m = np.linspace(0.0, np.pi, nm)
    block = 10000
    with McapWriter(path) as writer:
        writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        writer.add_topic('/muscle_states', 'fes_sim_msgs/msg/MuscleStates')
        for first in range(0, n, block):
            t = (np.arange(first, min(n, first + block)) / RATE_HZ)[:, None]
            s = np.sin(2.0 * np.pi * 0.8 * t + phase_j)
            joint_values = (0.5 * s, 2.5 * np.cos(2.0 * np.pi * 0.8 * t + phase_j),
                            20.0 * s * s)
            m = 0.5 + 0.5 * np.sin(2.0 * np.pi * 2.0 * t + phase_m)
            muscle_values = (100.0 * m - 10.0, m, 1e4 * m, 500.0 * m, 0.05 * m, 0.01 * m,
                             0.492 + 0.005 * m, 500.0 * m, 1.0 - 0.1 * m)
            for row in range(t.shape[0]):
                k = first + row
                t_ns = k * 1_000_000
                stamp = divmod(t_ns, 1_000_000_000)
                joints.set_stamp(*stamp)
                for view, values in zip(joint_views, joint_values):
                    view[:] = values[row]
                writer.write('/joint_states', bytes(joints.template), t_ns)
                muscles.set_stamp(*stamp)
                for view, values in zip(muscle_views, muscle_values):
                    view[:] = values[row]
                writer.write('/muscle_states', bytes(muscles.template), t_ns)
        return writer.message_count


def load_fes_sim(path: Path) -> dict:
    """Both topics into arrays with fes_sim's reader."""
    from fes_sim.recording import Recording

    with Recording.open(path) as rec:
        decoded = rec.decode(['/joint_states', '/muscle_states'])
    js, ms = decoded['/joint_states'], decoded['/muscle_states']
    return {'joint_stamp_ns': js.stamp_ns, 'position': js.position, 'velocity': js.velocity,
            'effort': js.effort, 'muscle_stamp_ns': ms.stamp_ns, 'k_c': ms.k_c, 'f_c': ms.f_c,
            'eps_c': ms.eps_c, 'force': ms.force}


def load_mcap_ros2(path: Path) -> dict:
    """Both topics into arrays with mcap + mcap_ros2's decoder, message by message."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        by_topic = {c.topic: counts.get(c.id, 0) for c in summary.channels.values()}
        n_j, n_m = by_topic['/joint_states'], by_topic['/muscle_states']
        out = {'joint_stamp_ns': np.empty(n_j, np.int64), 'position': np.empty((n_j, 36)),
               'velocity': np.empty((n_j, 36)), 'effort': np.empty((n_j, 36)),
               'muscle_stamp_ns': np.empty(n_m, np.int64), 'k_c': np.empty((n_m, 4)),
               'f_c': np.empty((n_m, 4)), 'eps_c': np.empty((n_m, 4)),
               'force': np.empty((n_m, 4))}
        i = j = 0
        for _, channel, _, msg in reader.iter_decoded_messages(
                topics=['/joint_states', '/muscle_states']):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if channel.topic == '/joint_states':
                out['joint_stamp_ns'][i] = stamp
                out['position'][i] = msg.position
                out['velocity'][i] = msg.velocity
                out['effort'][i] = msg.effort
                i += 1
            else:
                out['muscle_stamp_ns'][j] = stamp
                out['k_c'][j] = msg.k_c
                out['f_c'][j] = msg.f_c
                out['eps_c'][j] = msg.eps_c
                out['force'][j] = msg.force
                j += 1
    return out


def timed(function, path: Path, repeats: int) -> tuple[float, dict]:
    times = []
    result: dict = {}
    for _ in range(repeats):
        start = time.perf_counter()
        result = function(path)
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def measure(minutes: float = 10.0, repeats: int = 5, ros2_repeats: int = 3,
            path: 'Path | None' = None, keep: bool = False, say=print) -> dict:
    """Load times (s) of fes_sim's reader and of mcap_ros2's decoder on one recording."""
    tmp = None
    if path is None:
        tmp = tempfile.TemporaryDirectory(prefix='bench_analysis_')
        path = Path(tmp.name) / 'synthetic.mcap'
    try:
        if not path.exists():
            start = time.perf_counter()
            count = generate(path, minutes)
            say(f'generated {path}: {count} messages, {path.stat().st_size / 1e6:.1f} MB, '
                f'in {time.perf_counter() - start:.1f} s')
        else:
            say(f'using {path} ({path.stat().st_size / 1e6:.1f} MB)')
        ours, ours_result = timed(load_fes_sim, path, repeats)
        say(f'fes_sim.recording reader : {ours:8.3f} s (median of {repeats})')
        theirs, theirs_result = timed(load_mcap_ros2, path, ros2_repeats)
        say(f'mcap_ros2 decoder        : {theirs:8.3f} s (median of {ros2_repeats})')
        for key, value in theirs_result.items():
            if not np.array_equal(value, ours_result[key]):
                raise RuntimeError(f'bench_analysis: the readers differ in {key}')
        n = ours_result['position'].shape[0] + ours_result['k_c'].shape[0]
        say(f'same arrays; {n} messages; ratio {theirs / ours:.1f}x '
            f'({n / ours / 1e6:.2f} M msg/s against {n / theirs / 1e6:.3f} M msg/s)')
        return {'minutes': minutes, 'messages': n, 'size_mb': path.stat().st_size / 1e6,
                'fes_sim_s': ours, 'mcap_ros2_s': theirs, 'ratio': theirs / ours}
    finally:
        if tmp is not None and keep:
            kept = Path.cwd() / 'bench_analysis.mcap'
            path.replace(kept)
            say(f'kept {kept}')
        if tmp is not None:
            tmp.cleanup()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0,
                        help='simulated minutes at 1 kHz (default 10)')
    parser.add_argument('--repeats', type=int, default=5, help="repeats of fes_sim's reader")
    parser.add_argument('--ros2-repeats', type=int, default=3,
                        help="repeats of mcap-ros2's decoder (slow)")
    parser.add_argument('--file', type=Path,
                        help='use (or, if missing, create) this recording')
    parser.add_argument('--keep', action='store_true', help='keep the generated recording')
    args = parser.parse_args()
    try:
        measure(args.minutes, args.repeats, args.ros2_repeats, args.file, args.keep)
    except RuntimeError as err:
        print(err, file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
