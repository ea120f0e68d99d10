r"""An FES cycling controller from outside the simulation: crank angle in, stimulation out.

It rides config/cycling_external.yaml (no internal protocol) as it would a
real trike: it reads the crank's angle and speed from ``joint_states`` (the
``crank`` joint: position rad, velocity rad/s), stimulates each muscle inside
its window of the shipped crank-angle pattern (the EMA team's, as
config/cycling.yaml sets it: windows, ramps, phase advance, pulse width,
frequency) and sets the intensity at the windows' plateau with a PI law on
the cadence, to hold a target cadence. In one terminal, then another (both
after ``source scripts/env.sh``, which also keeps DDS on this host):

    fes-sim run config/cycling_external.yaml --output ride.mcap \
        --set muscles.wait_for_publishers=[cycling_controller] \
        --set recorder.wait_for_publishers=[cycling_controller]
    python examples/cycling_controller.py --ros-args -p target_rpm:=45.0

The run waits until it sees this node's publisher on ``fes/stimulation``;
this node exits by itself when ``fes/run_state`` says that the run is over.
The law itself (:class:`CadenceLaw`) is plain Python: it takes the crank
state and simulated time and returns the command.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
import sys
from typing import Optional

from fes_sim_msgs.msg import RunState, Stimulation
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from fes_sim import scenario as scenarios
from fes_sim.stimulation.crank_angle import CrankPattern

REPO = Path(__file__).resolve().parents[1]
# The shipped crank-angle pattern: its windows, ramps, phase advance, pulse width and
# frequency, and its calibrated intensity (0.0437 A: 50 rpm on the trike, docs/cycling.md).
PATTERN_SCENARIO = REPO / 'config' / 'cycling.yaml'
CRANK_JOINT = 'crank'
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
# The PI law on the intensity (chosen by us for config/cycling_external.yaml's ergometer;
# docs/cycling.md has the run it gives): A per rpm of cadence error, A per rpm s of its
# integral; the intensity stays within [0, INTENSITY_MAX_A] (the integral is held there:
# anti-windup).
TARGET_RPM = 45.0
KP_A_PER_RPM = 2.0e-3
KI_A_PER_RPM_S = 2.0e-3
INTENSITY_MAX_A = 0.08
# One command per 5 ms of simulated time (200 Hz): the crank turns 1.5 deg in 5 ms at
# 50 rpm, a fraction of the windows' 10 deg ramps.
PERIOD_S = 0.005

# The run's state is latched (transient local): subscribe the same way to get the
# current state even if this node starts late.
RUN_STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass
class CadenceLaw:
    """The crank-angle windows, with a PI law on their plateau intensity to hold a cadence.

    pattern: the windows (:class:`fes_sim.stimulation.crank_angle.CrankPattern`);
    feedforward_a: the intensity (A) at zero error (the pattern's own).
    """

    pattern: CrankPattern
    target_rpm: float = TARGET_RPM
    kp: float = KP_A_PER_RPM
    ki: float = KI_A_PER_RPM_S
    feedforward_a: float = 0.0
    intensity_max_a: float = INTENSITY_MAX_A
    integral: float = 0.0
    _last_t: Optional[float] = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ('target_rpm', 'kp', 'ki', 'feedforward_a', 'intensity_max_a'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                raise ValueError(f'cycling controller: {name} must be a finite number >= 0, '
                                 f'got {value!r}')

    def intensity(self, t: float, cadence_rpm: float) -> float:
        """Return the current (A) at the windows' plateau at time ``t`` (s) and a cadence (rpm)."""
        error = self.target_rpm - cadence_rpm
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        candidate = self.integral + error * dt
        amp = self.feedforward_a + self.kp * error + self.ki * candidate
        if 0.0 < amp < self.intensity_max_a:
            self.integral = candidate        # no windup while saturated
        return min(max(amp, 0.0), self.intensity_max_a)

    def command(self, t: float, theta: float, omega: float
                ) -> tuple[list[str], list[float], list[float], list[float]]:
        """Return (channels, pulse widths s, intensities A, frequencies Hz) at the crank state.

        theta (rad), omega (rad/s): the crank; each window's ramp scales the
        intensity; outside its window a channel is off.
        """
        amp = self.intensity(t, omega * RPM_PER_RAD_S)
        channels, pw, current, freq = [], [], [], []
        for w in self.pattern.windows:
            f = self.pattern.factor(w.channel, theta, omega)
            channels.append(w.channel)
            pw.append(w.pulse_width if f > 0.0 else 0.0)
            current.append(amp * f)
            freq.append(w.frequency if f > 0.0 else 0.0)
        return channels, pw, current, freq


def shipped_law(target_rpm: float = TARGET_RPM) -> CadenceLaw:
    """Return the law on the shipped pattern (config/cycling.yaml), its intensity feedforward."""
    pattern = scenarios.load(PATTERN_SCENARIO).crank_pattern
    feedforward = max(w.intensity for w in pattern.windows)
    return CadenceLaw(pattern, target_rpm=target_rpm, feedforward_a=feedforward)


class CyclingController(Node):
    """Crank state in (joint_states), stimulation out (fes/stimulation), until the run ends."""

    def __init__(self) -> None:
        super().__init__('cycling_controller')     # the name wait_for_publishers gives
        target = self.declare_parameter('target_rpm', TARGET_RPM).value
        if isinstance(target, bool) or not isinstance(target, (int, float)):
            raise ValueError(f'target_rpm must be a number (rpm), got {target!r}')
        self.law = shipped_law(float(target))
        self.done = False
        self._running = False
        self._next_t = 0.0
        self._publisher = None
        self.create_subscription(JointState, 'joint_states', self._on_joint_state, 10)
        self.create_subscription(RunState, 'fes/run_state', self._on_run_state, RUN_STATE_QOS)
        self.get_logger().info(f'holding {self.law.target_rpm:g} rpm on '
                               f'{len(self.law.pattern.windows)} channels')

    def _on_run_state(self, msg: RunState) -> None:
        self._running = msg.state == RunState.RUNNING
        if msg.state in (RunState.FINISHED, RunState.FAILED):
            self.get_logger().info(f'the run is {msg.state} {msg.message}'.strip())
            self.done = True

    def _on_joint_state(self, msg: JointState) -> None:
        if self._publisher is None:
            # The run starts once it sees this publisher: created when a joint state has
            # come in, so that this node hears the run from its first step.
            self._publisher = self.create_publisher(Stimulation, 'fes/stimulation', 10)
        # Time the commands by the stamps (simulated time), never by the wall clock.
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        # A state past t = 0 says that the ride runs, even before fes/run_state does
        # (on a loaded machine this node may hear the coordinator seconds late).
        if self.done or not (self._running or t > 0.0) or t < self._next_t:
            return
        self._next_t = t + PERIOD_S
        try:
            crank = msg.name.index(CRANK_JOINT)
        except ValueError:
            self.get_logger().error("joint_states has no 'crank' joint: not a ride")
            self.done = True
            return
        channels, pw, amp, freq = self.law.command(t, msg.position[crank], msg.velocity[crank])
        command = Stimulation()
        command.header.stamp = msg.header.stamp
        command.header.frame_id = self.get_name()
        command.channel = channels
        command.pulse_width = pw
        command.intensity = amp
        command.frequency = freq
        self._publisher.publish(command)


def main() -> int:
    """Run the node until the run is over (or Ctrl-C); 2 on a bad parameter."""
    rclpy.init()
    try:
        node = CyclingController()
    except ValueError as err:      # a bad parameter: one line naming it
        print(f'cycling_controller: error: {err}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
