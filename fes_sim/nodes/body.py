"""Body node: the Human 36 model, moved by the muscle forces on ``fes/muscle_states``.

Step k needs the muscle states stamped t_k of every muscle of the scenario
(from however many muscle nodes). Publishes ``sensor_msgs/JointState``
stamped t_k+1 on ``joint_states``: all 36 joints, held ones included;
position rad, velocity rad/s, effort = muscle torque (N m) applied over the
step that ends at the stamp. Also publishes the URDF on ``robot_description``
(transient local).
"""

import sys
from typing import Any

from fes_sim_msgs.msg import MuscleStates
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from fes_sim.body.urdf import human36_urdf, JOINT_NAMES
from fes_sim.lockstep import BodyCore, StepTime
from fes_sim.nodes._common import (declare, declare_scenario, exit_process, fixed_layout,
                                   float_buffer, init_ros, LATCHED_QOS, LOCKSTEP_QOS,
                                   MuscleStatesReader, Participant, spin_until_finished,
                                   TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES,
                                   TOPIC_ROBOT_DESCRIPTION)


class BodyNode(Participant):
    """The skeletal dynamics in the lockstep co-simulation."""

    def __init__(self, node_name: str = 'body', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        scenario = declare_scenario(self)
        publish_urdf = declare(self, 'publish_robot_description', True,
                               'Publish the Human 36 URDF on robot_description.')
        self.step_time = StepTime(scenario.step_s)
        self.core = BodyCore(scenario)
        n = len(JOINT_NAMES)
        # The joint state goes out as preallocated CDR bytes (fes_sim.cdr); the
        # typed message is the fallback should the layout check fail.
        self._layout = fixed_layout(JointState, self.get_name(), JOINT_NAMES,
                                    [('position', n), ('velocity', n), ('effort', n)])
        if self._layout is not None:
            self._position = self._layout.view('position')
            self._velocity = self._layout.view('velocity')
            self._effort = self._layout.view('effort')
        else:
            self._msg = JointState()
            self._msg.header.frame_id = self.get_name()
            self._msg.name = list(JOINT_NAMES)
            self._msg.position, self._position = float_buffer(n)
            self._msg.velocity, self._velocity = float_buffer(n)
            self._msg.effort, self._effort = float_buffer(n)
        self._muscle_reader = MuscleStatesReader()
        self._pub = self.create_publisher(JointState, TOPIC_JOINT_STATES, LOCKSTEP_QOS)
        if publish_urdf:
            self._urdf_pub = self.create_publisher(String, TOPIC_ROBOT_DESCRIPTION, LATCHED_QOS)
            self._urdf_pub.publish(String(data=human36_urdf(self.core.body.anthropometry)))
        self.create_subscription(MuscleStates, TOPIC_MUSCLE_STATES, self._on_muscle_states,
                                 LOCKSTEP_QOS, raw=True)
        self.get_logger().info(f'free joints {list(self.core.body.free_joint_names)}; '
                               f'{self.core.n_muscles} muscles')
        self.start()

    def publish_output(self) -> None:
        self.core.fill_joint_state(self._position, self._velocity, self._effort)
        if self._layout is not None:
            self._layout.set_stamp(*self.step_time.stamp(self.core.k))
            self._pub.publish(bytes(self._layout.template))
        else:
            self.stamp(self._msg.header, self.core.k)
            self._pub.publish(self._msg)

    def _on_muscle_states(self, data: bytes) -> None:
        try:
            source, sec, nanosec, names, force = self._muscle_reader.read(data)
        except ValueError as err:
            self.fail(str(err))
            return
        k = self.step_time.step_of(sec, nanosec)
        if k is None:
            self.fail(f'muscle states from {source!r}: stamp is not on a step boundary')
            return
        try:
            self.core.put_muscle_states(source, k, names, force)
        except ValueError as err:
            self.fail(str(err))
            return
        self.inputs_changed()

def main(args: 'list[str] | None' = None) -> int:
    init_ros(args, 'body')
    node = None
    try:
        node = BodyNode()
        executor = EventsExecutor()
        executor.add_node(node)
        spin_until_finished(executor, [node])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as err:
        print(f'body: error: {err}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return node.exit_code if node is not None else 1


if __name__ == '__main__':
    exit_process(main())
