"""A controller as a new user writes one, run as a process of its own by test_external_controller.

    python test/system/outside_controller.py NAME [--late]

Node NAME publishes fes_sim_msgs/Stimulation on ``fes/stimulation`` (default
QoS: reliable, volatile, depth 10; the publisher is created at the start, or
with ``--late`` when the first joint state comes in, as
examples/my_controller.py does) and, once it sees the first
``joint_states``, sends a command every 20 ms of wall time, stamped with the
latest joint state, numbered by its pulse width (command n: n us on the
right quadriceps, 1 <= n). It stops sending when ``fes/run_state`` says the
run is over, no joint state came for 2 s, or none at all for MAX_WAIT_S,
then prints one line per command on stdout: ``n stamp_s running``, the
number, the simulated time (s) of the latest joint state when it went out,
and 1 if ``fes/run_state`` had said ``running`` by then (else 0), and exits.
"""

import sys
import time

from fes_sim_msgs.msg import RunState, Stimulation
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

PERIOD_S = 0.02
QUIET_S = 2.0
MAX_WAIT_S = 120.0
PULSE_WIDTH_STEP_S = 1e-6


def main() -> int:
    name, late = sys.argv[1], '--late' in sys.argv[2:]
    rclpy.init()
    node = rclpy.create_node(name)
    publishers = [] if late else [node.create_publisher(Stimulation, 'fes/stimulation', 10)]
    latest = {}
    over = []
    running = []

    def on_joint_state(msg: JointState) -> None:
        latest['stamp'] = msg.header.stamp
        latest['wall'] = time.monotonic()

    def on_run_state(msg: RunState) -> None:
        if msg.state == RunState.RUNNING:
            running.append(True)
        if msg.state in (RunState.FINISHED, RunState.FAILED):
            over.append(msg.state)

    node.create_subscription(JointState, 'joint_states', on_joint_state, 10)
    node.create_subscription(RunState, 'fes/run_state', on_run_state,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    sent = []

    def send() -> None:
        if over or time.monotonic() - latest['wall'] > QUIET_S:
            return
        n = len(sent) + 1
        command = Stimulation()
        command.header.stamp = latest['stamp']
        command.header.frame_id = name
        command.channel = ['right_quadriceps']
        command.pulse_width = [n * PULSE_WIDTH_STEP_S]
        command.intensity = [0.02]
        command.frequency = [30.0]
        publishers[0].publish(command)
        sent.append((n, latest['stamp'].sec + latest['stamp'].nanosec * 1e-9, int(bool(running))))

    timer = None
    deadline = time.monotonic() + MAX_WAIT_S
    try:
        while rclpy.ok() and (latest or time.monotonic() < deadline):
            rclpy.spin_once(node, timeout_sec=0.005)
            if timer is None and latest:
                if not publishers:
                    publishers.append(node.create_publisher(Stimulation, 'fes/stimulation', 10))
                timer = node.create_timer(PERIOD_S, send)
                send()
            if over or (latest and time.monotonic() - latest['wall'] > QUIET_S):
                break
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    for n, stamp, was_running in sent:
        print(n, f'{stamp:.6f}', was_running)
    return 0


if __name__ == '__main__':
    sys.exit(main())
