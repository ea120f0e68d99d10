"""Every node of a run in this process, on one EventsExecutor (``fes-sim run --single-process``).

The nodes are those of the run plan (:mod:`fes_sim.ros.run_plan`): each
:class:`~fes_sim.recording.run_nodes.NodeSpec` names the module a process of its
own would run (``python -m``), and that module names its node class
(``NODE_CLASS``), built here with the spec's parameters.

The recorder takes the messages of the topics only this process publishes
(:data:`IN_PROCESS_TOPICS`: the lockstep's joint and muscle states, /tf,
the feet's wrenches, a ride's state and pedal IMU) straight from their
publishers, as the bytes
published, not over DDS (:func:`connect_taps`): the same messages at the
same log times, without the two extra deliveries and callbacks a step that
a subscription costs. Every other topic it subscribes to as in a run across
processes (outside controllers publish there).
"""

import importlib
from pathlib import Path
import signal
import sys
import time
from typing import Any, Optional, Sequence

from fes_sim.exit_codes import BAD_INPUT, FAILED, INTERRUPTED, SUCCESS, TERMINATED
from fes_sim.recording.run_nodes import NodeSpec
from fes_sim.ros.run_plan import COORDINATOR, RECORDER
from fes_sim.ros.supervise import STOP_GRACE_S
from fes_sim.ros.topics import (TOPIC_CONTACT_FEET, TOPIC_CYCLING, TOPIC_JOINT_STATES,
                                TOPIC_MUSCLE_STATES, TOPIC_PEDAL_IMU, TOPIC_TF)

# Topics only the run's own nodes publish, handed to a recorder in this process.
IN_PROCESS_TOPICS = (TOPIC_JOINT_STATES, TOPIC_MUSCLE_STATES, TOPIC_TF,
                     *TOPIC_CONTACT_FEET.values(), TOPIC_CYCLING, TOPIC_PEDAL_IMU)


def node_class(spec: NodeSpec) -> Any:
    """Return the node class of ``spec``: the ``NODE_CLASS`` of its module.

    ValueError naming the node if the module does not exist or names no node class.
    """
    try:
        module = importlib.import_module(spec.module)
    except ModuleNotFoundError as err:
        raise ValueError(f'node {spec.name!r}: no module {spec.module!r} ({err})') from None
    cls = getattr(module, 'NODE_CLASS', None)
    if cls is None:
        raise ValueError(f'node {spec.name!r}: module {spec.module!r} names no node class '
                         '(NODE_CLASS)')
    return cls


def connect_taps(nodes: Sequence[Any]) -> int:
    """Set the ``tap`` of every publisher whose topic the recorder of ``nodes`` takes in process.

    Returns how many publishers were connected (0 without a recorder).
    """
    recorder = next((n for n in nodes if n.get_name() == RECORDER), None)
    if recorder is None:
        return 0
    connected = 0
    for node in nodes:
        for publisher in getattr(node, 'counting_publishers', ()):
            tap = recorder.tap_for(publisher.topic_name, node.get_name())
            if tap is not None:
                publisher.tap = tap
                connected += 1
    return connected


def run_single_process(scenario_path: Path, specs: Sequence[NodeSpec], *,
                       recording_checked: bool = False) -> int:
    """Every node in this process, on one EventsExecutor; returns the exit code of the run.

    Should the clean-up hang, the process ends with that code
    (:func:`fes_sim.ros.process.clean_up`), but with 1 for a run that went well
    when the caller is to check its recording next (``recording_checked``):
    the check then never runs.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from fes_sim.ros.process import clean_up, describe_unexpected, RunNode, spin_until

    context = rclpy.Context()
    rclpy.init(context=context)
    nodes: list[RunNode] = []
    executor = None
    # rclpy installs no signal handlers for a context of its own: SIGTERM would
    # kill the process with the recording unfinished. Both signals set a flag
    # that the loops below check between callbacks (never an exception inside
    # one, e.g. in the middle of writing a message).
    stop: list[int] = []

    def on_signal(signum: int, frame: Any) -> None:
        stop.append(signum)
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    building: Optional[str] = None      # the node being built
    code = FAILED       # the exit code, known before clean_up (its watchdog ends with it)
    try:
        for spec in specs:
            values = {'scenario': str(scenario_path), **spec.parameters}
            if spec.name == RECORDER:
                values['in_process_topics'] = list(IN_PROCESS_TOPICS)
                values['file_process'] = True
            overrides = [Parameter(k, value=v) for k, v in values.items()
                         if not (isinstance(v, list) and not v)]
            building = spec.name
            nodes.append(node_class(spec)(spec.name, context=context,
                                          parameter_overrides=overrides))
            building = None
            if stop:
                break
        if not stop:
            connect_taps(nodes)
            executor = EventsExecutor(context=context)
            for node in nodes:
                executor.add_node(node)
            coordinator = next(n for n in nodes if n.get_name() == COORDINATOR)
            # The run's callbacks dispatched by the executor's own loop, not one
            # spin_once per message from Python (a few us each, several messages a
            # step), until the run is over or a signal came.
            spin_until(executor, coordinator, lambda: coordinator.finished or bool(stop))
            deadline = time.monotonic() + STOP_GRACE_S
            while context.ok() and time.monotonic() < deadline and not stop and \
                    not all(n.finished for n in nodes):
                executor.spin_once(timeout_sec=0.05)
        if stop:
            print(f'fes-sim run: {signal.Signals(stop[0]).name}: stopping every node',
                  file=sys.stderr, flush=True)
            code = INTERRUPTED if stop[0] == signal.SIGINT else TERMINATED
        else:
            code = coordinator.exit_code
        return code
    except (KeyboardInterrupt, ExternalShutdownException):
        print('fes-sim run: interrupted', file=sys.stderr)
        code = INTERRUPTED
        return code
    except Exception as err:  # noqa: B902 (a bug in a node: reported in one line)
        if building is not None and isinstance(err, (ValueError, OSError)):
            # A bad parameter: fes-sim run's error line, as for any bad input, and its
            # exit code (fes_sim.exit_codes.run_command).
            code = BAD_INPUT if isinstance(err, ValueError) else FAILED
            raise
        name = building or _node_of(err, nodes) or '?'
        print(f'fes-sim run: error: node {name!r}: {describe_unexpected(err)}',
              file=sys.stderr, flush=True)
        code = FAILED
        return code
    finally:
        # The recorder first: its file is finished before anything else could hang.
        clean_up(executor, sorted(nodes, key=lambda n: n.get_name() != RECORDER), context,
                 exit_code=FAILED if recording_checked and code == SUCCESS else code,
                 name='fes-sim run')
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _node_of(err: BaseException, nodes: Sequence[Any]) -> Optional[str]:
    """Name of the node of ``nodes`` whose method raised ``err`` (the innermost), or None."""
    name = None
    tb = err.__traceback__
    while tb is not None:
        owner = tb.tb_frame.f_locals.get('self')
        if any(owner is node for node in nodes):
            name = owner.get_name()
        tb = tb.tb_next
    return name
