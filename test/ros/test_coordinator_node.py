"""The coordinator node driven by hand (no participant): services, run state.

Acknowledgements go straight to its callbacks; its services are called as a
user calls them, by a client on the same private context; what it publishes
is read from its counted publishers and the run state it last published.
"""
from pathlib import Path
from types import SimpleNamespace

from fes_sim_msgs.msg import RunState, StepAck
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from fes_sim.ros.nodes.coordinator import CoordinatorNode
from fes_sim.sim.lockstep import run_control
from fes_sim.sim.lockstep.coordinator import AckKind
from ros_helpers import wait_for

REPO = Path(__file__).resolve().parents[2]
SWING_UP = REPO / 'config' / 'swing_up.yaml'


def ack(kind: int, epoch: int = 0, step: int = 0) -> SimpleNamespace:
    return SimpleNamespace(frame_id='body', kind=kind, epoch=epoch, step=step, message='')


def test_services_acks_and_the_run_state_of_a_run_stopped_before_its_end():
    context = rclpy.Context()
    rclpy.init(context=context)
    node = CoordinatorNode('coordinator', context=context, parameter_overrides=[
        Parameter('scenario', value=str(SWING_UP)), Parameter('participants', value=['body']),
        Parameter('external_participants', value=['controller']),
        Parameter('start_paused', value=True)])
    user = rclpy.create_node('user', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(user)
    clients = {name: user.create_client(Trigger, f'fes/{name}')
               for name in ('step', 'reset', 'resume')}

    def call(name: str) -> Trigger.Response:
        assert clients[name].wait_for_service(timeout_sec=30.0), f'no service fes/{name}'
        future = clients[name].call_async(Trigger.Request())
        assert wait_for(future.done, 30.0, executor), f'fes/{name} did not answer'
        return future.result()

    try:
        assert node._control.run_state == 'starting' and node._run_state_pub.count == 1
        node._on_output(b'\x00\x01')                     # not a message: ignored
        stepped = call('step')
        assert stepped.success and stepped.message == 'stepping to t = 0.001 s'
        reset = call('reset')
        assert reset.success and reset.message == 'reset to t = 0 (run 1)'
        node._on_ack(ack(StepAck.READY, epoch=0))        # of the old epoch: not counted
        assert node.core.ready == set()
        node._on_ack(ack(StepAck.READY, epoch=1))
        node.core.on_output('controller', 0, 0.0)
        node._update()
        assert node._control.run_state == 'paused' and node._clock_pub.count == 1
        resumed = call('resume')
        assert resumed.success and node._control.run_state == 'running'
    finally:
        executor.shutdown()
        user.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert node._control.run_state == 'failed' and node._run_state_pub.count == 4


def test_the_pure_run_states_and_ack_kinds_are_the_message_constants():
    for name in ('STARTING', 'RUNNING', 'PAUSED', 'FINISHED', 'FAILED'):
        assert getattr(run_control, name) == getattr(RunState, name), name
    assert {kind.name: kind.value for kind in AckKind} == {
        name: getattr(StepAck, name) for name in ('READY', 'PROGRESS', 'DONE', 'ERROR', 'WAITING')}
