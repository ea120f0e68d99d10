"""``fes-sim run``: plan a co-simulation's nodes, start them, check the recording.

The nodes of a run (:func:`build_specs`; :func:`rerun` those of a recorded
run, :func:`fes_sim.ros.run_plan.rerun_specs`) run each as its own process
(:func:`fes_sim.ros.supervise.run_processes`) or all in one process
(:func:`fes_sim.ros.single_process.run_single_process`); afterwards the
recorder's message-count check of its file decides the exit code
(:func:`fes_sim.recording.run_check.check_recording`).
"""

import os
from pathlib import Path
import sys
import tempfile
from typing import Any, Mapping, Optional, Sequence

from fes_sim.files import check_writable
from fes_sim.recording.run_nodes import NodeSpec
from fes_sim.ros.run_plan import (check_overrides, COORDINATOR, layout, live_spec, RECORDER,
                                  rerun_specs)
from fes_sim.scenario import load, Scenario
from fes_sim.sim.lockstep.step_time import STALL_TIMEOUT_S


def build_specs(scenario: Scenario, *, output: Optional[str] = None,
                duration_s: Optional[float] = None, realtime_factor: Optional[float] = None,
                muscle_nodes: int = 1, controller: bool = False,
                timeout_s: float = STALL_TIMEOUT_S,
                startup_timeout_s: Optional[float] = None,
                progress: bool = True, summary_file: str = '',
                overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
                compression: str = 'zstd', bag_dir: bool = False,
                live: Optional[tuple[str, int]] = None) -> list[NodeSpec]:
    """Return the run's nodes with their parameters; ``overrides``: node -> {parameter: value}.

    realtime_factor: None for the scenario's pace
    (:func:`fes_sim.ros.run_plan.default_realtime_factor`).
    compression, bag_dir: the recorder's chunk compression and whether it
    writes ``metadata.yaml`` beside its file. live: (host, port) of the
    Foxglove server (:func:`with_live`).
    """
    if controller and scenario.cycling is not None:
        raise ValueError(f'--controller: the built-in PID controller holds a joint angle; a ride '
                         f'({scenario.name}) takes an outside controller such as '
                         f'examples/cycling_controller.py (docs/cycling.md)')
    specs = layout(scenario, muscle_nodes=muscle_nodes, controller=controller,
                   recorder=output, realtime_factor=realtime_factor,
                   duration_s=duration_s or 0.0, timeout_s=timeout_s,
                   startup_timeout_s=startup_timeout_s, progress=progress,
                   summary_file=summary_file,
                   recorder_options={'compression': compression, 'bag_metadata': bag_dir})
    check_overrides(specs, overrides or {})
    return with_live(with_run_nodes([
        NodeSpec(s.name, s.module, s.executable,
                 {**s.parameters, **dict((overrides or {}).get(s.name, {}))})
        for s in specs]), live)


def with_run_nodes(specs: Sequence[NodeSpec]) -> list[NodeSpec]:
    """Return ``specs`` with the recorder's ``run_nodes`` parameter set.

    That is every node and its parameters, which the recorder stores in the
    recording (for ``fes-sim run --from``); not where it serves the run live
    (``live_host``, ``live_port``), which changes no data.
    """
    from fes_sim.recording.provenance import nodes_json
    own = [NodeSpec(s.name, s.module, s.executable,
                    {k: v for k, v in s.parameters.items()
                     if k not in ('run_nodes', 'live_host', 'live_port')})
           for s in specs]
    text = nodes_json(own)
    return [NodeSpec(s.name, s.module, s.executable, {**s.parameters, 'run_nodes': text})
            if s.name == RECORDER else s for s in own]


def with_live(specs: Sequence[NodeSpec], live: Optional[tuple[str, int]]) -> list[NodeSpec]:
    """Return ``specs`` serving the run on ``live`` = (host, port) (None: ``specs`` as they are).

    The recorder serves what it records when the run has one (its
    ``live_host`` and ``live_port``: no more DDS traffic than the recording's);
    else a live node (:func:`fes_sim.ros.run_plan.live_spec`) subscribes to
    every recorded topic. Neither is among the nodes the recording stores
    (:func:`with_run_nodes` comes first).
    """
    if live is None:
        return list(specs)
    host, port = live
    if any(s.name == RECORDER for s in specs):
        return [NodeSpec(s.name, s.module, s.executable,
                         {**s.parameters, 'live_host': host, 'live_port': int(port)})
                if s.name == RECORDER else s for s in specs]
    return list(specs) + [live_spec(host, port)]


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
                     options.get('progress', True), scenario.cycling is not None)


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
              progress: bool = True, ride: bool = False) -> int:
    if output:
        # A bag directory is made only now, once everything has been checked.
        Path(output).parent.mkdir(exist_ok=True)
    if progress:
        from fes_sim.body.kinematics import TF_KERNELS
        from fes_sim.numba_cache import kernels_cached
        from fes_sim.sim.engine import NODE_KERNELS
        kernels = NODE_KERNELS + TF_KERNELS
        if ride:
            from fes_sim.sim.lockstep.ride import RIDE_NODE_KERNELS
            kernels += RIDE_NODE_KERNELS
        if not kernels_cached(kernels):
            # The nodes compile them before they report ready: the start looks hung otherwise.
            print('fes-sim run: compiling the muscle and body kernels (first run only, ~15 s)...',
                  file=sys.stderr, flush=True)
    if single_process:
        from fes_sim.ros.single_process import run_single_process
        code = run_single_process(path, specs, recording_checked=bool(output))
    else:
        from fes_sim.ros.supervise import run_processes
        code = run_processes(path, specs, env if env is not None else os.environ)
    if output and code == 0:
        from fes_sim.recording.run_check import check_recording
        code = check_recording(Path(output), summary_file)
    return code


def rerun(recording: 'str | Path', *, single_process: bool = False,
          env: Optional[Mapping[str, str]] = None, output: Optional[str] = None,
          bag_dir: 'str | Path | None' = None, summary_file: str = '', progress: bool = True,
          realtime_factor: Optional[float] = None, timeout_s: Optional[float] = None,
          startup_timeout_s: Optional[float] = None,
          compression: Optional[str] = None, overwrite: bool = False,
          live: Optional[tuple[str, int]] = None) -> int:
    """Run again the run recorded in ``recording`` (``fes-sim run --from``).

    The recorded scenario (and geometry file) and every node's recorded
    parameters, as :func:`fes_sim.ros.run_plan.rerun_specs` changes them:
    only where the new recording goes (``output`` / ``bag_dir``; none: no
    recorder), the summary, progress, and the pacing; ``live`` adds the
    live node (:func:`build_specs`).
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
        try:
            specs = rerun_specs(recorded.nodes, output=target, bag_metadata=bag,
                                compression=compression, progress=progress,
                                summary_file=summary_file, realtime_factor=realtime_factor,
                                timeout_s=timeout_s, startup_timeout_s=startup_timeout_s)
        except ValueError as err:
            raise ValueError(f'{recording}: {err}') from None
        if progress:
            print(start_line(load(path), specs,
                             'recorded' if realtime_factor is None else 'given'),
                  file=sys.stderr, flush=True)
        return _dispatch(path, with_live(with_run_nodes(specs), live), single_process, env,
                         target, summary_file, progress, load(path).cycling is not None)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
