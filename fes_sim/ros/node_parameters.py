"""Every node's parameters, one table per node: name, ROS type, default, description, range.

No rclpy here. A node declares its table with
:func:`fes_sim.ros.params.declare_all`; the run plan checks ``fes-sim run
--set`` against the same tables (:data:`fes_sim.ros.run_plan.NODE_PARAMETERS`)
before any process starts, so what a node takes and what ``--set`` accepts
cannot drift apart. A default the node computes from its scenario (or its
name) is :data:`FROM_SCENARIO` in the table and given when the node declares it.
"""

from dataclasses import dataclass
from enum import Enum
from typing import Any, Optional

from fes_sim.recording.live_server import DEFAULT_HOST as LIVE_HOST
from fes_sim.recording.live_server import DEFAULT_PORT as LIVE_PORT
from fes_sim.recording.writer import DEFAULT_CHUNK_SIZE
from fes_sim.sim.lockstep.step_time import DEFAULT_WINDOW, STALL_TIMEOUT_S, STARTUP_TIMEOUT_S
from fes_sim.stimulation.pid import PidStimulationConfig


class ParameterType(Enum):
    """The ROS 2 type of a node parameter, as ``ros2 param describe`` names it."""

    BOOL = 'bool'
    INTEGER = 'integer'
    DOUBLE = 'double'
    STRING = 'string'
    STRING_ARRAY = 'string array'


def value_fits(kind: ParameterType, value: Any) -> bool:
    """Whether a (YAML-parsed) ``value`` is one a parameter of type ``kind`` takes.

    A double also takes an integer, as the nodes declare their doubles with
    dynamic typing; a string array also takes one string.
    """
    if kind is ParameterType.BOOL:
        return isinstance(value, bool)
    if kind is ParameterType.INTEGER:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is ParameterType.DOUBLE:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is ParameterType.STRING:
        return isinstance(value, str)
    return isinstance(value, str) or (
        isinstance(value, list) and all(isinstance(v, str) for v in value))


class _FromScenario:
    def __repr__(self) -> str:
        return 'FROM_SCENARIO'


# The default of a parameter that the node computes when it declares it (from
# its scenario, or its name): declare_all takes it as a keyword argument.
FROM_SCENARIO: Any = _FromScenario()


@dataclass(frozen=True)
class Param:
    """One parameter of a node, declared read-only with this description and range.

    default: a value of ``kind`` (a tuple for a string array), or
    :data:`FROM_SCENARIO`. minimum, maximum: the inclusive range of a number
    (None: unbounded).
    """

    name: str
    kind: ParameterType
    default: Any
    description: str
    minimum: Optional[float] = None
    maximum: Optional[float] = None

    def __post_init__(self) -> None:
        kind = ('an ' if self.kind is ParameterType.INTEGER else 'a ') + self.kind.value
        if self.default is not FROM_SCENARIO and not self.fits(self.default):
            raise ValueError(f'parameter {self.name}: default {self.default!r} is not {kind}')
        numeric = self.kind in (ParameterType.INTEGER, ParameterType.DOUBLE)
        if not numeric and (self.minimum is not None or self.maximum is not None):
            raise ValueError(f'parameter {self.name}: {kind} has no range')

    def fits(self, value: Any) -> bool:
        """Whether ``value`` (a tuple too, for a string array) is one this parameter takes."""
        return value_fits(self.kind, list(value) if isinstance(value, tuple) else value)


_B, _I, _D, _S, _SA = (ParameterType.BOOL, ParameterType.INTEGER, ParameterType.DOUBLE,
                       ParameterType.STRING, ParameterType.STRING_ARRAY)

# Declared by every node, first (fes_sim.ros.process.RunNode).
SCENARIO = Param('scenario', _S, '', 'Scenario: path to a scenario YAML file, or the YAML '
                 'text itself (read at start).')

COORDINATOR_PARAMETERS = (
    Param('participants', _SA, FROM_SCENARIO, 'Nodes that take part in the protocol (default '
          'from the scenario: stimulator if enabled, muscles, body).'),
    Param('external_participants', _SA, FROM_SCENARIO, 'Lockstep controllers that publish one '
          'Stimulation per step but no acknowledgements (default from the scenario).'),
    Param('realtime_factor', _D, 0.0, 'Simulated time per wall time; 0: as fast as possible.',
          minimum=0.0),
    Param('duration', _D, 0.0, "Simulated duration (s); 0: the scenario's.", minimum=0.0),
    Param('timeout', _D, STALL_TIMEOUT_S, 'A permitted participant silent this long ends the '
          'run (s, wall).', minimum=0.01),
    Param('startup_timeout', _D, STARTUP_TIMEOUT_S, 'Longest wait, once every participant is '
          'up (loaded and compiled), for all of them to be ready at t_0 (s, wall).',
          minimum=0.1),
    # At most the window the lockstep QoS depth holds (fes_sim.ros.qos.MAX_WINDOW).
    Param('window', _I, DEFAULT_WINDOW, 'Steps permitted ahead of the slowest participant.',
          minimum=1, maximum=DEFAULT_WINDOW),
    Param('start_paused', _B, False, 'Start paused (use fes/resume or fes/step).'),
    Param('progress', _B, False, 'Print progress (simulated time, real-time factor) on '
          'stderr.'),
    Param('summary_file', _S, '', 'Write a JSON summary of the run here at the end (empty: '
          'none).'),
)

STIMULATOR_PARAMETERS = (
    Param('enabled', _B, True, 'Run the protocol; false: this node publishes nothing and '
          'takes no part in the run.'),
    Param('body_node', _S, 'body', 'Node name of the body, whose crank on joint_states sets '
          "a ride's crank-angle windows (docs/cycling.md)."),
)

MUSCLES_PARAMETERS = (
    Param('muscles', _SA, FROM_SCENARIO, 'Muscles this node owns (default: all of the '
          'scenario).'),
    Param('stimulation_sources', _SA, FROM_SCENARIO, 'Nodes whose Stimulation is awaited at '
          'every step (default from the scenario: the stimulator if enabled, the external '
          'controller in lockstep mode).'),
    Param('free_running_timeout', _D, FROM_SCENARIO, 'A channel whose latest free-running '
          'command is older than this is switched off (s, simulated; 0: never).', minimum=0.0),
    Param('body_node', _S, 'body', 'Node name of the body, whose joint states drive the step.'),
    Param('wait_for_publishers', _SA, (), 'Free-running stimulation sources (node names) that '
          'must be connected before the run starts (default: none; fes-sim run --controller '
          'sets its controller).'),
)

BODY_PARAMETERS = (
    Param('publish_robot_description', _B, True, 'Publish the Human 36 URDF on '
          'robot_description.'),
    Param('tf_rate', _D, 50.0, 'Rate of /tf in simulated time (Hz): the transforms of the free '
          'joints, stamped on the step grid (the period is rounded to whole steps, at least '
          'one); 0 = no /tf and no /tf_static.', minimum=0.0),
)

_PID = PidStimulationConfig()
CONTROLLER_PARAMETERS = (
    Param('lockstep', _B, FROM_SCENARIO, 'Answer every joint state (lockstep participant); '
          'false: free-running at `rate`.'),
    Param('rate', _D, 50.0, 'Command rate when free-running (Hz, wall clock).', minimum=0.1,
          maximum=10000.0),
    Param('joint', _S, _PID.joint, 'Joint whose angle is controlled.'),
    Param('target', _D, _PID.target_rad, 'Target angle (rad).'),
    Param('flexor_channel', _S, _PID.flexor, 'Channel driven when the angle is below target.'),
    Param('extensor_channel', _S, _PID.extensor, 'Channel driven when the angle is above '
          'target.'),
    Param('pulse_width_max', _D, _PID.pw_max_s, 'Largest pulse width sent (s).', minimum=0.0),
    Param('intensity', _D, _PID.intensity_a, 'Intensity (A).', minimum=0.0),
    Param('frequency', _D, _PID.frequency_hz, 'Frequency (Hz).', minimum=0.0),
    Param('kp', _D, _PID.gains.kp, 'Proportional gain (s/rad).'),
    Param('ki', _D, _PID.gains.ki, 'Integral gain (s/(rad s)).'),
    Param('kd', _D, _PID.gains.kd, 'Derivative gain (s/(rad/s)).'),
    Param('stop_after', _D, 0.0, 'Stop sending commands after this simulated time (s; 0: '
          'never).', minimum=0.0),
    Param('exit_on_done', _B, True, 'Exit when the coordinator ends the run.'),
    Param('policy', _S, '', 'A policy instead of the PID: package.module:Factory, called '
          "Factory(spaces) with the task's fes_sim.gym.spaces.TaskSpaces (empty: the PID)."),
    Param('task', _S, 'fes_sim/KneeTracking-v0', 'The Gymnasium task whose observations, '
          'actions and control period the policy has (fes_sim.gym.tasks.TASKS).'),
)

RECORDER_PARAMETERS = (
    Param('output', _S, 'run.mcap', 'MCAP file to write (overwritten).'),
    Param('stimulation_sources', _SA, FROM_SCENARIO, 'Lockstep stimulation sources whose '
          'messages must be in before a step counts as recorded (default from the scenario).'),
    Param('body_node', _S, 'body', 'Node name of the body.'),
    Param('compression', _S, 'zstd', 'Chunk compression: zstd, lz4 or none.'),
    Param('flush_interval', _D, 1.0, 'A chunk is closed and flushed once it spans this much '
          'simulated time (s): what a killed recorder can lose.', minimum=1e-3),
    Param('chunk_size', _I, DEFAULT_CHUNK_SIZE, 'A chunk is closed once it holds this many '
          'bytes.', minimum=1024),
    Param('bag_metadata', _B, False, 'Also write metadata.yaml (rosbag2 bag format 9) beside '
          'the file at the end.'),
    Param('reporters', _SA, FROM_SCENARIO, 'Nodes that report their published message counts '
          'at the end, checked against the file.'),
    Param('wait_for_publishers', _SA, (), 'Free-running stimulation sources (node names) whose '
          'stimulation publisher must be matched before READY (default: none; fes-sim run '
          '--controller sets its controller).'),
    Param('count_wait', _D, 1.0, 'Longest wait at the end for the last messages, once every '
          'publisher has reported its counts (s, wall).', minimum=0.0),
    Param('run_nodes', _S, '', 'Every node of the run and its parameters (JSON, set by fes-sim '
          'run), stored in the file.'),
    Param('live_host', _S, '', 'Also serve what it records to Foxglove: a Foxglove WebSocket '
          'server on this address (empty: none; fes-sim run --live sets it).'),
    Param('live_port', _I, LIVE_PORT, 'TCP port of that server (0: any free port, logged).',
          minimum=0, maximum=65535),
    Param('in_process_topics', _SA, (), 'Topics whose publishers all run in the process of the '
          'recorder and hand it their messages directly, not over DDS (fes-sim run '
          '--single-process sets the lockstep ones).'),
    Param('file_process', _B, False, 'Write the file from a process of its own, not only a '
          'thread: off the interpreter lock of the process of the recorder (fes-sim run '
          '--single-process sets it).'),
)

LIVE_PARAMETERS = (
    Param('host', _S, LIVE_HOST, 'Address the Foxglove WebSocket server binds (127.0.0.1: '
          'this machine only; 0.0.0.0: every interface, whoever reaches it sees the run).'),
    Param('port', _I, LIVE_PORT, 'TCP port of the Foxglove WebSocket server (0: any free '
          'port, logged).', minimum=0, maximum=65535),
)

# The table of each node, by its module (what a run plan's NodeSpec names).
NODE_TABLES: dict[str, tuple[Param, ...]] = {
    'fes_sim.ros.nodes.coordinator': COORDINATOR_PARAMETERS,
    'fes_sim.ros.nodes.stimulator': STIMULATOR_PARAMETERS,
    'fes_sim.ros.nodes.muscles': MUSCLES_PARAMETERS,
    'fes_sim.ros.nodes.body': BODY_PARAMETERS,
    'fes_sim.ros.nodes.controller': CONTROLLER_PARAMETERS,
    'fes_sim.ros.nodes.recorder': RECORDER_PARAMETERS,
    'fes_sim.ros.nodes.live': LIVE_PARAMETERS,
}
