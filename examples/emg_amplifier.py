"""An EMG amplifier's driver node, played from a CSV file: fes_sim_msgs/Emg on a topic.

    python examples/emg_amplifier.py [--csv config/voluntary_emg.csv] [--topic emg]
        [--block 40] [--lead 0.25] [--subscribers 1] [--resume] [--frame NAME] [--bad]

It publishes the CSV's columns (one per muscle, named after it; ``time`` in
s, uniformly sampled) as a real amplifier's driver would, in blocks of
``--block`` samples per muscle (40 at 2 kHz: 50 messages per second), each
stamped with the time of its first sample and numbered by ``first_sample``.
A file has no clock of its own, so it keeps ``--lead`` s of simulated time
ahead of the simulation: on each ``joint_states`` stamped t it sends every
block that starts at or before t + lead (a live amplifier sends each block
as it is sampled instead). It waits until ``--subscribers`` subscriptions
have matched its publisher (the muscle nodes that take the topic, and the
recorder) before it sends anything, and with ``--resume`` then calls
``fes/resume`` (for a run started paused, ``--set coordinator.start_paused=true``,
so that no step is made before its first blocks are in). It exits when
``fes/run_state`` says the run is over, or 120 s without a joint state,
printing how many messages it sent.

QoS: reliable, volatile, keep last 256 (the muscles' subscription, EMG_QOS).

``--bad`` also sends, before the sixth block, four messages the muscles must
reject whole (docs/emg.md): the fifth block again (out of order), the sixth
with one sample NaN, the sixth at half the sampling rate, and a block of a
muscle no scenario drives (``right_vasti``). None of them changes a sample
the muscles take: the good sixth block follows.
"""

import argparse
from pathlib import Path
import sys
import time

from fes_sim_msgs.msg import Emg, RunState
import numpy as np
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

REPO = Path(__file__).resolve().parents[1]
QUIET_S = 120.0


def read_csv(path: Path) -> tuple[np.ndarray, dict]:
    """(time s, {column: samples}) of a CSV with a header row; '#' lines are comments."""
    rows = [line for line in path.read_text().splitlines()
            if line.strip() and not line.startswith('#')]
    header = [h.strip() for h in rows[0].split(',')]
    data = np.array([[float(c) for c in row.split(',')] for row in rows[1:]])
    return data[:, 0], {name: data[:, j] for j, name in enumerate(header) if j > 0}


def main(argv: 'list[str] | None' = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--csv', type=Path, default=REPO / 'config' / 'voluntary_emg.csv')
    parser.add_argument('--topic', default='emg')
    parser.add_argument('--block', type=int, default=40, help='samples per muscle and message')
    parser.add_argument('--lead', type=float, default=0.25,
                        help='s of simulated time sent ahead of the joint states')
    parser.add_argument('--subscribers', type=int, default=1)
    parser.add_argument('--resume', action='store_true', help='call fes/resume when ready')
    parser.add_argument('--frame', default='emg_amplifier', help='header.frame_id')
    parser.add_argument('--bad', action='store_true', help='also send four bad messages')
    args = parser.parse_args(argv)
    t, columns = read_csv(args.csv)
    rate = round(1.0 / float(np.median(np.diff(t))), 6)
    names = list(columns)
    blocks = []
    for first in range(0, t.size, args.block):
        last = min(first + args.block, t.size)
        blocks.append((float(t[first]), first, last - first,
                       np.concatenate([columns[m][first:last] for m in names]).tolist()))

    rclpy.init()
    node = rclpy.create_node('emg_amplifier')
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=256,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    publisher = node.create_publisher(Emg, args.topic, qos)
    state = {'sent': 0, 'latest': None, 'wall': time.monotonic(), 'over': False,
             'ready': False, 'bad': 0}

    def message(stamp: float, first: int, n: int, samples: list, muscles: list = names,
                rate_hz: float = rate) -> Emg:
        msg = Emg()
        msg.header.stamp.sec = int(stamp)
        msg.header.stamp.nanosec = int(round((stamp - int(stamp)) * 1e9))
        msg.header.frame_id = args.frame
        msg.name = muscles
        msg.sampling_rate = rate_hz
        msg.first_sample = first
        msg.samples_per_muscle = n
        msg.samples = samples
        return msg

    def send_bad() -> None:
        stamp, first, n, samples = blocks[5]
        publisher.publish(message(*blocks[4]))                              # out of order
        publisher.publish(message(stamp, first, n, [float('nan')] + samples[1:]))
        publisher.publish(message(stamp, first, n, samples, rate_hz=rate / 2))
        publisher.publish(message(stamp, first, n, samples[:n], ['right_vasti']))
        state['bad'] = 4

    def send_until(t_until: float) -> None:
        while state['sent'] < len(blocks) and blocks[state['sent']][0] <= t_until + 1e-9:
            if args.bad and state['sent'] == 5:
                send_bad()
            publisher.publish(message(*blocks[state['sent']]))
            state['sent'] += 1

    def on_joint_state(msg: JointState) -> None:
        state['latest'] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        state['wall'] = time.monotonic()
        if state['ready']:
            send_until(state['latest'] + args.lead)

    def on_run_state(msg: RunState) -> None:
        if msg.state in (RunState.FINISHED, RunState.FAILED):
            state['over'] = True

    node.create_subscription(JointState, 'joint_states', on_joint_state, 10)
    node.create_subscription(RunState, 'fes/run_state', on_run_state,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    resume = node.create_client(Trigger, 'fes/resume') if args.resume else None
    while not state['over'] and time.monotonic() - state['wall'] < QUIET_S:
        rclpy.spin_once(node, timeout_sec=0.05)
        if not state['ready'] and publisher.get_subscription_count() >= args.subscribers:
            state['ready'] = True
            send_until((state['latest'] or 0.0) + args.lead)
            if resume is not None:
                resume.wait_for_service(timeout_sec=10.0)
                future = resume.call_async(Trigger.Request())
                rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
    print(f'sent {state["sent"]} of {len(blocks)} blocks, {state["bad"]} bad', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
