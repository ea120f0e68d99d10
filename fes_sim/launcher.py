"""``fes-sim run``: start a co-simulation's nodes, watch them, end them cleanly.

What a ROS launch file would do (ROS launch is not installable here): every
node as its own process (``python -m fes_sim.nodes.<node>`` with a generated
parameter file), or all of them in one process on an EventsExecutor
(``single_process``). The run ends when the coordinator ends it; a node that
exits early or a coordinator failure ends it with an error naming the node.
On Ctrl-C / SIGTERM every child is asked to stop (SIGTERM), and any left
after ``STOP_GRACE_S`` is killed; none outlives the launcher (children also get
SIGTERM if the launcher dies).
"""

import ctypes
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Mapping, Optional, Sequence

from fes_sim.ros_params import COORDINATOR, layout, NodeSpec, write_parameter_file
from fes_sim.scenario import load, Scenario

# Children still running this long after the end (or a stop request) are killed (s).
STOP_GRACE_S = 4.0
_POLL_S = 0.05
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: get SIGTERM when the launcher dies (Linux)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f'signal {signal.Signals(-code).name}'
        except ValueError:
            return f'signal {-code}'
    return f'exit code {code}'


def build_specs(scenario: Scenario, *, output: Optional[str] = None,
                duration_s: Optional[float] = None, realtime_factor: float = 0.0,
                muscle_nodes: int = 1, controller: bool = False, timeout_s: float = 2.0,
                progress: bool = True, summary_file: str = '',
                overrides: Optional[Mapping[str, Mapping[str, Any]]] = None) -> list[NodeSpec]:
    """The run's nodes with their parameters; ``overrides``: node name -> {parameter: value}."""
    specs = layout(scenario, muscle_nodes=muscle_nodes, controller=controller,
                   recorder=output, realtime_factor=realtime_factor,
                   duration_s=duration_s or 0.0, timeout_s=timeout_s, progress=progress,
                   summary_file=summary_file)
    names = {s.name for s in specs}
    for node, values in (overrides or {}).items():
        if node not in names:
            raise ValueError(f'--set: no node {node!r} in this run; nodes: {sorted(names)}')
    return [NodeSpec(s.name, s.module, s.executable,
                     {**s.parameters, **dict((overrides or {}).get(s.name, {}))})
            for s in specs]


class _Stop(Exception):
    pass


def _install_stop_handlers() -> dict:
    def handler(signum: int, frame: Any) -> None:
        raise _Stop(signum)
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, handler)
    return previous


def run_processes(scenario_path: Path, specs: Sequence[NodeSpec],
                  env: Optional[Mapping[str, str]] = None) -> int:
    """Each node in its own process; returns the exit code of the run."""
    workdir = Path(tempfile.mkdtemp(prefix='fes-sim-run-'))
    params = write_parameter_file(workdir / 'params.yaml', str(scenario_path), specs)
    children: dict[str, subprocess.Popen] = {}
    previous = _install_stop_handlers()
    code = 0
    try:
        try:
            # Participants first: the coordinator waits for them anyway.
            for spec in sorted(specs, key=lambda s: s.name == COORDINATOR):
                command = [sys.executable, '-m', spec.module, '--ros-args',
                           '-r', f'__node:={spec.name}', '--params-file', str(params)]
                children[spec.name] = subprocess.Popen(
                    command, env=dict(env) if env is not None else None,
                    start_new_session=True, preexec_fn=_die_with_parent)
            code = _watch(children)
            _stop_all(children, settle=code == 0)
        except _Stop as stop:
            print(f'fes-sim run: {signal.Signals(stop.args[0]).name}: stopping every node',
                  file=sys.stderr, flush=True)
            code = 130 if stop.args[0] == signal.SIGINT else 143
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            _stop_all(children, settle=False)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for path in workdir.iterdir():
            path.unlink()
        workdir.rmdir()
    return code


def _watch(children: Mapping[str, subprocess.Popen]) -> int:
    coordinator = children[COORDINATOR]
    while True:
        for name, child in children.items():
            code = child.poll()
            # Exit code 0 is a participant that got the coordinator's DONE (or, if
            # not, the coordinator soon reports it as silent).
            if code is None or code == 0 or name == COORDINATOR:
                continue
            if coordinator.poll() is None:
                print(f'fes-sim run: error: node {name!r} ended before the run did '
                      f'({describe_exit(code)})', file=sys.stderr, flush=True)
                return 1
        code = coordinator.poll()
        if code is not None:
            if code < 0:
                print(f'fes-sim run: error: node {COORDINATOR!r} ended ({describe_exit(code)})',
                      file=sys.stderr, flush=True)
                return 1
            return code
        time.sleep(_POLL_S)


def _stop_all(children: Mapping[str, subprocess.Popen], settle: bool) -> None:
    """Interrupt every node still running (after a moment to exit by itself if ``settle``),
    then kill what is left after the grace time."""
    deadline = time.monotonic() + STOP_GRACE_S
    # Participants that got the coordinator's DONE exit by themselves within moments.
    while settle and time.monotonic() < deadline - STOP_GRACE_S / 2 and \
            any(c.poll() is None for c in children.values()):
        time.sleep(_POLL_S)
    for child in children.values():
        if child.poll() is None:
            # rclpy turns SIGTERM into a clean shutdown (ExternalShutdownException
            # out of spin_once); SIGINT would raise KeyboardInterrupt anywhere.
            child.send_signal(signal.SIGTERM)
            child.send_signal(signal.SIGCONT)     # a stopped node handles it too
    while time.monotonic() < deadline and any(c.poll() is None for c in children.values()):
        time.sleep(_POLL_S)
    for name, child in children.items():
        if child.poll() is None:
            print(f'fes-sim run: node {name!r} did not stop; killed', file=sys.stderr)
            child.kill()
        child.wait()


def run_single_process(scenario_path: Path, specs: Sequence[NodeSpec]) -> int:
    """Every node in this process, on one EventsExecutor; returns the exit code of the run."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    from fes_sim.nodes.body import BodyNode
    from fes_sim.nodes.controller import ControllerNode
    from fes_sim.nodes.coordinator import CoordinatorNode
    from fes_sim.nodes.muscles import MuscleNode
    from fes_sim.nodes.recorder import RecorderNode
    from fes_sim.nodes.stimulator import StimulatorNode

    classes = {'fes_sim.nodes.body': BodyNode, 'fes_sim.nodes.controller': ControllerNode,
               'fes_sim.nodes.coordinator': CoordinatorNode,
               'fes_sim.nodes.muscles': MuscleNode, 'fes_sim.nodes.recorder': RecorderNode,
               'fes_sim.nodes.stimulator': StimulatorNode}
    context = rclpy.Context()
    rclpy.init(context=context)
    nodes: list[Any] = []
    try:
        for spec in specs:
            values = {'scenario': str(scenario_path), **spec.parameters}
            overrides = [Parameter(k, value=v) for k, v in values.items()
                         if not (isinstance(v, list) and not v)]
            nodes.append(classes[spec.module](spec.name, context=context,
                                              parameter_overrides=overrides))
        executor = EventsExecutor(context=context)
        for node in nodes:
            executor.add_node(node)
        coordinator = next(n for n in nodes if n.get_name() == COORDINATOR)
        while context.ok() and not coordinator.finished:
            executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + STOP_GRACE_S
        while context.ok() and time.monotonic() < deadline and \
                not all(getattr(n, 'finished', True) for n in nodes):
            executor.spin_once(timeout_sec=0.05)
        return coordinator.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        print('fes-sim run: interrupted', file=sys.stderr)
        return 130
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def run(scenario_path: 'str | Path', *, single_process: bool = False,
        env: Optional[Mapping[str, str]] = None, **options: Any) -> int:
    """Run a scenario file as a co-simulation (options: :func:`build_specs`)."""
    path = Path(scenario_path).resolve()
    scenario = load(path)
    if options.get('output'):
        options['output'] = str(Path(options['output']).resolve())
        if not Path(options['output']).parent.is_dir():
            raise ValueError(f'--output: directory {Path(options["output"]).parent} does not '
                             'exist')
    specs = build_specs(scenario, **options)
    if single_process:
        return run_single_process(path, specs)
    return run_processes(path, specs, env if env is not None else os.environ)
