r"""A minimal FES controller: copy this file to write your own.

It drives the right knee of config/external_control.yaml towards 0.3 rad: the
angle error, damped by the knee's velocity, sets the pulse width of the
hamstrings (knee too straight) or of the quadriceps (knee too bent). Against
gravity this law settles short of the target (about 0.15 rad); an integral
term removes that (fes_sim/stimulation/pid.py, the PID of ``fes-sim run
--controller``). In one terminal, then another (both after ``source
scripts/env.sh``, which also keeps DDS on this host):

    fes-sim run config/external_control.yaml --output run.mcap \
        --set muscles.wait_for_publishers=[my_controller] \
        --set recorder.wait_for_publishers=[my_controller]
    python examples/my_controller.py

The run waits (``--startup-timeout``, 10 s by default once its nodes are up)
until it sees this node's publisher on ``fes/stimulation``; this node exits
by itself when ``fes/run_state`` says that the run is over.
"""

from fes_sim_msgs.msg import RunState, Stimulation
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

JOINT = 'right_knee'
TARGET_RAD = 0.3
KP_S_PER_RAD = 1e-3           # pulse width (s) per rad of angle error
KD_S_PER_RAD_S = 6e-4         # pulse width (s) per rad/s of knee velocity (damping)
PULSE_WIDTH_MAX_S = 450e-6    # the muscles clamp what exceeds their own limit
INTENSITY_A = 0.08
FREQUENCY_HZ = 40.0
PERIOD_S = 0.02               # one command per 20 ms of simulated time (50 Hz)

# The run's state is latched (transient local): subscribe the same way to get the
# current state even if this node starts late.
RUN_STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


class MyController(Node):
    """The knee controller: joint states in, stimulation out, until the run ends."""

    def __init__(self) -> None:
        super().__init__('my_controller')     # the name wait_for_publishers gives
        self.done = False
        self._running = False
        self._next_t = 0.0
        self._publisher = None
        # joint_states and fes/stimulation are reliable and volatile: the default
        # profile (reliable, volatile, keep the last 10) matches both.
        self.create_subscription(JointState, 'joint_states', self._on_joint_state, 10)
        self.create_subscription(RunState, 'fes/run_state', self._on_run_state, RUN_STATE_QOS)

    def _on_run_state(self, msg: RunState) -> None:
        # Command only while the simulation runs: before that the recorder may not
        # hear this node yet, and while paused no time passes.
        self._running = msg.state == RunState.RUNNING
        if msg.state in (RunState.FINISHED, RunState.FAILED):
            self.get_logger().info(f'the run is {msg.state} {msg.message}'.strip())
            self.done = True

    def _on_joint_state(self, msg: JointState) -> None:
        if self._publisher is None:
            # The run starts once it sees this publisher: created now, when a joint
            # state has come in, this node is sure to hear the run from its first step.
            self._publisher = self.create_publisher(Stimulation, 'fes/stimulation', 10)
        # Stamps are simulated time (s); the run may go faster or slower than the
        # wall clock, so time the commands by the stamps, never by a wall-clock timer.
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        # A state past t = 0 says that the run runs, even before fes/run_state does
        # (on a loaded machine this node may hear the coordinator seconds late).
        if self.done or not (self._running or t > 0.0) or t < self._next_t:
            return
        self._next_t = t + PERIOD_S
        joint = msg.name.index(JOINT)
        error = TARGET_RAD - msg.position[joint]
        u = KP_S_PER_RAD * error - KD_S_PER_RAD_S * msg.velocity[joint]
        u = min(max(u, -PULSE_WIDTH_MAX_S), PULSE_WIDTH_MAX_S)
        command = Stimulation()
        # Free-running, the muscles apply a command from their next step on: stamp it
        # with the simulated time of the joint state it answers; frame_id: who sent it.
        command.header.stamp = msg.header.stamp
        command.header.frame_id = self.get_name()
        command.channel = ['right_hamstrings', 'right_quadriceps']
        command.pulse_width = [max(u, 0.0), max(-u, 0.0)]
        command.intensity = [INTENSITY_A, INTENSITY_A]
        command.frequency = [FREQUENCY_HZ if u > 0.0 else 0.0, FREQUENCY_HZ if u < 0.0 else 0.0]
        self._publisher.publish(command)


def main() -> None:
    """Run the node until the run is over (or Ctrl-C)."""
    rclpy.init()
    node = MyController()
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
