"""``fes-sim run``: start a co-simulation's nodes, watch them, end them cleanly.

What a ROS launch file would do (ROS launch is not installable here): every
node as its own process (``python -m fes_sim.ros.nodes.<node>`` with a generated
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

from fes_sim.files import check_writable
from fes_sim.recording.run_nodes import NodeSpec
from fes_sim.ros.run_plan import (check_overrides, COORDINATOR, layout, RECORDER,
                                  write_parameter_file)
from fes_sim.scenario import load, Scenario
from fes_sim.sim.lockstep.step_time import STALL_TIMEOUT_S

# Children still running this long after the end (or a stop request) are killed (s).
STOP_GRACE_S = 4.0
# After a failure (a node died): a node blocked in rclpy's C++ code (a DDS write to
# the peer that died, say) takes SIGTERM only when it returns; kill it sooner, so
# that the run ends within 2 s (docs/faults.md).
FAILED_STOP_GRACE_S = 1.5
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
                duration_s: Optional[float] = None, realtime_factor: Optional[float] = None,
                muscle_nodes: int = 1, controller: bool = False,
                timeout_s: float = STALL_TIMEOUT_S,
                startup_timeout_s: Optional[float] = None,
                progress: bool = True, summary_file: str = '',
                overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
                compression: str = 'zstd', bag_dir: bool = False) -> list[NodeSpec]:
    """Return the run's nodes with their parameters; ``overrides``: node -> {parameter: value}.

    realtime_factor: None for the scenario's pace
    (:func:`fes_sim.ros.run_plan.default_realtime_factor`).
    compression, bag_dir: the recorder's chunk compression and whether it
    writes ``metadata.yaml`` beside its file.
    """
    specs = layout(scenario, muscle_nodes=muscle_nodes, controller=controller,
                   recorder=output, realtime_factor=realtime_factor,
                   duration_s=duration_s or 0.0, timeout_s=timeout_s,
                   startup_timeout_s=startup_timeout_s, progress=progress,
                   summary_file=summary_file,
                   recorder_options={'compression': compression, 'bag_metadata': bag_dir})
    check_overrides(specs, overrides or {})
    return with_run_nodes([NodeSpec(s.name, s.module, s.executable,
                                    {**s.parameters, **dict((overrides or {}).get(s.name, {}))})
                           for s in specs])


def with_run_nodes(specs: Sequence[NodeSpec]) -> list[NodeSpec]:
    """Return ``specs`` with the recorder's ``run_nodes`` parameter set.

    That is every node and its parameters, which the recorder stores in the
    recording (for ``fes-sim run --from``).
    """
    from fes_sim.recording.provenance import nodes_json
    own = [NodeSpec(s.name, s.module, s.executable,
                    {k: v for k, v in s.parameters.items() if k != 'run_nodes'})
           for s in specs]
    text = nodes_json(own)
    return [NodeSpec(s.name, s.module, s.executable, {**s.parameters, 'run_nodes': text})
            if s.name == RECORDER else s for s in own]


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
            _stop_all(children, settle=code == 0,
                      grace_s=STOP_GRACE_S if code == 0 else FAILED_STOP_GRACE_S)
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
            if code != 0:
                _report_stopped(children)
            return code
        time.sleep(_POLL_S)


def _report_stopped(children: Mapping[str, subprocess.Popen]) -> None:
    """Name the nodes stopped by a signal (SIGSTOP, Ctrl-Z).

    A stopped node can hold a DDS shared-memory lock that blocks others too,
    which then look silent as well.
    """
    for name, child in children.items():
        try:
            stat = Path(f'/proc/{child.pid}/stat').read_text()
        except OSError:
            continue
        if stat.rsplit(')', 1)[-1].split()[0] in ('T', 't'):
            print(f'fes-sim run: node {name!r} was stopped by a signal (SIGSTOP?)',
                  file=sys.stderr, flush=True)


def _stop_all(children: Mapping[str, subprocess.Popen], settle: bool,
              grace_s: float = STOP_GRACE_S) -> None:
    """Interrupt every node still running, then kill what is left after ``grace_s``.

    With ``settle``, a node first gets a moment to exit by itself.
    """
    deadline = time.monotonic() + grace_s
    # Participants that got the coordinator's DONE exit by themselves within moments.
    while settle and time.monotonic() < deadline - grace_s / 2 and \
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
    from fes_sim.ros.process import clean_up, describe_unexpected, RunNode, spin_until
    from fes_sim.ros.nodes.body import BodyNode
    from fes_sim.ros.nodes.controller import ControllerNode
    from fes_sim.ros.nodes.coordinator import CoordinatorNode
    from fes_sim.ros.nodes.muscles import MuscleNode
    from fes_sim.ros.nodes.recorder import RecorderNode
    from fes_sim.ros.nodes.stimulator import StimulatorNode

    classes = {'fes_sim.ros.nodes.body': BodyNode, 'fes_sim.ros.nodes.controller': ControllerNode,
               'fes_sim.ros.nodes.coordinator': CoordinatorNode,
               'fes_sim.ros.nodes.muscles': MuscleNode, 'fes_sim.ros.nodes.recorder': RecorderNode,
               'fes_sim.ros.nodes.stimulator': StimulatorNode}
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
    try:
        for spec in specs:
            values = {'scenario': str(scenario_path), **spec.parameters}
            overrides = [Parameter(k, value=v) for k, v in values.items()
                         if not (isinstance(v, list) and not v)]
            building = spec.name
            nodes.append(classes[spec.module](spec.name, context=context,
                                              parameter_overrides=overrides))
            building = None
            if stop:
                break
        if not stop:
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
            return 130 if stop[0] == signal.SIGINT else 143
        return coordinator.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        print('fes-sim run: interrupted', file=sys.stderr)
        return 130
    except Exception as err:  # noqa: B902 (a bug in a node: reported in one line)
        if building is not None and isinstance(err, (ValueError, OSError)):
            raise       # a bad parameter: fes-sim run's error line, as for any bad input
        name = building or _node_of(err, nodes) or '?'
        print(f'fes-sim run: error: node {name!r}: {describe_unexpected(err)}',
              file=sys.stderr, flush=True)
        return 1
    finally:
        # The recorder first: its file is finished before anything else could hang.
        clean_up(executor, sorted(nodes, key=lambda n: not isinstance(n, RecorderNode)),
                 context)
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


def run(scenario_path: 'str | Path', *, single_process: bool = False,
        env: Optional[Mapping[str, str]] = None, **options: Any) -> int:
    """Run a scenario file as a co-simulation (options: :func:`build_specs`).

    bag_dir: a directory to record to as a rosbag2 bag (instead of ``output``).
    """
    path = Path(scenario_path).resolve()
    scenario = load(path)
    output, bag = _recording_target(options.pop('output', None), options.pop('bag_dir', None),
                                    options.pop('overwrite', False))
    specs = build_specs(scenario, output=output, bag_dir=bag, **options)
    if options.get('progress', True):
        pace = 'default' if options.get('realtime_factor') is None else 'given'
        print(start_line(scenario, specs, pace), file=sys.stderr, flush=True)
    return _dispatch(path, specs, single_process, env, output, options.get('summary_file', ''),
                     options.get('progress', True))


def start_line(scenario: Scenario, specs: Sequence[NodeSpec], pace: str) -> str:
    """Return the line ``fes-sim run`` starts with: the scenario, its duration and its pace.

    pace: where the coordinator's real-time factor comes from: ``default``
    (the scenario's), ``given`` (--realtime-factor) or ``recorded`` (--from).
    """
    parameters = next(s.parameters for s in specs if s.name == COORDINATOR)
    factor = float(parameters.get('realtime_factor', 0.0))
    duration = float(parameters.get('duration', 0.0)) or scenario.duration_s
    speed = 'as fast as possible' if factor == 0.0 else 'at real time' if factor == 1.0 \
        else f'at {factor:g}x real time'
    why = {'given': '--realtime-factor', 'recorded': 'as recorded'}.get(pace)
    if why is None:
        kind = 'a free-running scenario' if factor else 'a scenario without free-running control'
        other = '0 for as fast as possible' if factor else '1 for real time'
        why = f'the default of {kind}; --realtime-factor {other}'
    return f'fes-sim run: {scenario.name}, {duration:g} s simulated {speed} ({why})'


def kernels_cached() -> bool:
    """Whether numba's cache holds the compiled functions the nodes call.

    Else the nodes compile them when they start (some 15 s):
    ``fes_sim.sim.engine.NODE_KERNELS`` and ``fes_sim.body.kinematics.TF_KERNELS``.
    """
    import pickle

    from fes_sim.body.kinematics import TF_KERNELS
    from fes_sim.sim.engine import NODE_KERNELS
    for kernel in NODE_KERNELS + TF_KERNELS:
        try:
            # numba's own test (its cache internals, hence the broad fallback): an index
            # for this numba version and this source file.
            if not kernel._cache._cache_file._load_index():
                return False
        except (AttributeError, OSError, ValueError, EOFError, pickle.UnpicklingError):
            return False
    return True


def _recording_target(output: Optional[str], bag_dir: 'str | Path | None',
                      overwrite: bool = False) -> tuple[Optional[str], bool]:
    """(file the recorder writes, whether it writes metadata.yaml beside it); checked.

    An existing ``output`` is refused unless ``overwrite`` (as ``ros2 bag
    record`` refuses an existing bag): a recording is not reproduced by
    running the command again if its scenario file has changed since.

    A bag directory, as ``ros2 bag record -s mcap -o DIR``: DIR/DIR_0.mcap and
    DIR/metadata.yaml; DIR must not exist yet, or be empty.
    """
    if bag_dir:
        if output:
            raise ValueError('--bag-dir and --output: give one (--bag-dir DIR writes '
                             'DIR/<name>_0.mcap)')
        directory = Path(bag_dir).resolve()
        if directory.exists() and (not directory.is_dir() or any(directory.iterdir())):
            raise ValueError(f'--bag-dir {bag_dir}: exists and is not an empty directory')
        if not directory.parent.is_dir():
            raise ValueError(f'--bag-dir {bag_dir}: directory {directory.parent} does not exist')
        check_writable(bag_dir, '--bag-dir', directory=True)
        return str(directory / f'{directory.name}_0.mcap'), True
    if not output:
        return None, False
    if Path(output).suffix != '.mcap':
        raise ValueError(f'--output {output}: a recording is an MCAP file, name it *.mcap '
                         f'(or record a bag directory with --bag-dir)')
    target = Path(output).resolve()
    check_writable(output, '--output')
    if target.exists() and not overwrite:
        raise ValueError(f'--output {output}: already exists (--overwrite replaces it)')
    return str(target), False


def _dispatch(path: Path, specs: Sequence[NodeSpec], single_process: bool,
              env: Optional[Mapping[str, str]], output: Optional[str], summary_file: str,
              progress: bool = True) -> int:
    if output:
        # A bag directory is made only now, once everything has been checked.
        Path(output).parent.mkdir(exist_ok=True)
    if progress and not kernels_cached():
        # The nodes compile them before they report ready: the start looks hung otherwise.
        print('fes-sim run: compiling the muscle and body kernels (first run only, ~15 s)...',
              file=sys.stderr, flush=True)
    if single_process:
        code = run_single_process(path, specs)
    else:
        code = run_processes(path, specs, env if env is not None else os.environ)
    if output and code == 0:
        code = check_recording(Path(output), summary_file)
    return code


def check_recording(path: Path, summary_file: str = '') -> int:
    """After a run: the recorder's message-count check of ``path``; returns the exit code.

    0 when every topic's recorded count equals its published count (warnings
    for topics that could not be checked); 1, with an error, for a count that
    differs, a file without the check (the recorder did not finish) or that
    cannot be read. Adds a ``recording`` entry to the summary file.
    """
    from fes_sim.recording import Recording
    from fes_sim.recording.provenance import describe_check, read_count_check
    try:
        with Recording.open(path, use_index=True) as rec:
            check = read_count_check(rec)
            messages = rec.message_count
            complete = rec.complete
    except ValueError as err:
        check, messages, complete = None, 0, False
        print(f'fes-sim run: error: recording {path}: {err}', file=sys.stderr)
    problems = describe_check(check) if check is not None else []
    code = 0
    if check is None or not complete:
        code = 1
        print(f'fes-sim run: error: recording {path} is not finalised or has no message '
              f'counts: the recorder did not finish', file=sys.stderr)
    elif check['status'] == 'mismatch':
        code = 1
        for line in problems:
            print(f'fes-sim run: error: recording {path}: {line}', file=sys.stderr)
    else:
        for line in problems:
            print(f'fes-sim run: warning: recording {path}: {line}', file=sys.stderr)
    if summary_file and Path(summary_file).is_file():
        import json
        summary = json.loads(Path(summary_file).read_text())
        summary['recording'] = {'path': str(path), 'messages': messages,
                                'counts': check['status'] if check else 'missing',
                                'problems': problems}
        Path(summary_file).write_text(json.dumps(summary, indent=1) + '\n')
    return code


def rerun(recording: 'str | Path', *, single_process: bool = False,
          env: Optional[Mapping[str, str]] = None, output: Optional[str] = None,
          bag_dir: 'str | Path | None' = None, summary_file: str = '', progress: bool = True,
          realtime_factor: Optional[float] = None, timeout_s: Optional[float] = None,
          startup_timeout_s: Optional[float] = None,
          compression: Optional[str] = None, overwrite: bool = False) -> int:
    """Run again the run recorded in ``recording`` (``fes-sim run --from``).

    The recorded scenario (and geometry file) and every node's recorded
    parameters; only where the new recording goes (``output`` / ``bag_dir``;
    none: no recorder), the summary, progress, and the pacing
    (``realtime_factor``, ``timeout_s``, ``startup_timeout_s``) may change, none of which changes
    the data. The recorder keeps its recorded compression unless given. A
    run started paused (``start_paused``) runs through: when it was resumed
    by hand is not recorded.
    """
    import shutil
    from fes_sim.recording import Recording
    from fes_sim.recording.provenance import check_runnable, recorded_run, RUN_METADATA
    with Recording.open(recording) as rec:
        recorded = recorded_run(rec)
    check_runnable(recorded.nodes, f'{recording}: {RUN_METADATA} nodes')
    target, bag = _recording_target(output, bag_dir, overwrite)
    workdir = Path(tempfile.mkdtemp(prefix='fes-sim-from-'))
    try:
        path = recorded.write_files(workdir)
        load(path)
        specs = []
        for spec in recorded.nodes:
            parameters = dict(spec.parameters)
            if spec.name == RECORDER:
                if target is None:
                    continue
                parameters.update(output=target, bag_metadata=bag)
                if compression is not None:
                    parameters['compression'] = compression
            elif spec.name == COORDINATOR:
                parameters['progress'] = bool(progress)
                # Pauses and resumes by hand are not recorded: the re-run runs through.
                parameters.pop('start_paused', None)
                parameters.pop('summary_file', None)
                if summary_file:
                    parameters['summary_file'] = summary_file
                if target is None:
                    parameters['participants'] = [p for p in parameters.get('participants', [])
                                                  if p != RECORDER]
                if realtime_factor is not None:
                    parameters['realtime_factor'] = float(realtime_factor)
                if timeout_s is not None:
                    parameters['timeout'] = float(timeout_s)
                if startup_timeout_s is not None:
                    parameters['startup_timeout'] = float(startup_timeout_s)
            specs.append(NodeSpec(spec.name, spec.module, spec.executable, parameters))
        if not any(s.name == COORDINATOR for s in specs):
            raise ValueError(f'{recording}: the recorded run has no {COORDINATOR!r} node')
        if progress:
            print(start_line(load(path), specs,
                             'recorded' if realtime_factor is None else 'given'),
                  file=sys.stderr, flush=True)
        return _dispatch(path, with_run_nodes(specs), single_process, env, target,
                         summary_file, progress)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
