"""A scenario as ROS parameters: the ``scenario`` parameter and the node layout of a run.

No rclpy here: this module decides which nodes a run has, with which
parameters (:func:`layout`; those of a recorded run started again,
:func:`rerun_specs`), and writes them as a ROS 2 parameter file (``/**:
ros__parameters:`` for what every node shares, one section per node), so
that each node also runs alone with ``--ros-args --params-file FILE``.
"""

import difflib
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np
import yaml

from fes_sim.recording.run_nodes import NodeSpec, parameter_document
from fes_sim.ros.node_parameters import NODE_TABLES, ParameterType, SCENARIO, value_fits
from fes_sim.scenario import load, load_text, Scenario
from fes_sim.scenario.external import ControlMode, INTERNAL_STIMULATOR
from fes_sim.sim.lockstep.step_time import DEFAULT_WINDOW, STALL_TIMEOUT_S

COORDINATOR = 'coordinator'
BODY = 'body'
MUSCLES = 'muscles'
RECORDER = 'recorder'
LIVE = 'live'


# Every parameter each node (by its module) declares, with its type: what
# ``--set`` and a parameter file may set. The same tables the nodes declare
# (fes_sim.ros.node_parameters), after the ``scenario`` parameter every node takes.
NODE_PARAMETERS: dict[str, dict[str, ParameterType]] = {
    module: {p.name: p.kind for p in (SCENARIO, *table)} for module, table in NODE_TABLES.items()}


def load_scenario(spec: str) -> Scenario:
    """Return the ``scenario`` parameter: a path to a scenario file, or the YAML text itself."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError('scenario parameter: empty; give a scenario file path or its YAML text')
    if '\n' not in spec:
        path = Path(spec).expanduser()
        if path.is_file():
            return load(path)
        if ':' not in spec:
            raise ValueError(f'scenario parameter: no file {spec!r}')
    return load_text(spec)


def muscle_groups(scenario: Scenario, count: int) -> list[list[str]]:
    """Split the scenario's muscles into ``count`` nodes' lists (contiguous, in order)."""
    names = list(scenario.muscle_names)
    if not 1 <= count <= len(names):
        raise ValueError(f'--muscle-nodes: need 1 to {len(names)} (one muscle at least each), '
                         f'got {count}')
    return [list(g) for g in np.array_split(np.array(names, dtype=object), count)]


def default_realtime_factor(scenario: Scenario) -> float:
    """Return the pace of a run of ``scenario`` unless told otherwise (sim time per wall time).

    1 (real time) for a free-running scenario, whose stimulation comes only
    from free-running external controllers (``external: {stimulator: false,
    mode: free_running}``): a live controller then sees the states as they
    happen. 0 (as fast as possible) for every other scenario: an internal
    protocol or a lockstep controller never waits for the wall clock.
    """
    external = scenario.external
    free_running = not external.stimulator and external.mode == ControlMode.FREE_RUNNING
    return 1.0 if free_running else 0.0


def layout(scenario: Scenario, *, muscle_nodes: int = 1, controller: bool = False,
           recorder: Optional[str] = None, realtime_factor: Optional[float] = None,
           duration_s: float = 0.0, timeout_s: float = STALL_TIMEOUT_S,
           startup_timeout_s: Optional[float] = None, window: int = DEFAULT_WINDOW,
           progress: bool = False, summary_file: str = '',
           recorder_options: Optional[dict] = None) -> list[NodeSpec]:
    """Every node of a run of ``scenario`` and its node-specific parameters.

    controller: also start the example PID controller (named as the
    scenario's external source). realtime_factor: None for the scenario's
    pace (:func:`default_realtime_factor`). recorder: an output file for the recorder
    node, or None; recorder_options: more recorder parameters
    (``compression``, ``bag_metadata``).
    """
    external = scenario.external
    groups = muscle_groups(scenario, muscle_nodes)
    muscle_names = [MUSCLES] if muscle_nodes == 1 else \
        [f'{MUSCLES}_{i + 1}' for i in range(muscle_nodes)]
    participants: list[str] = []
    specs: list[NodeSpec] = []
    if external.stimulator:
        participants.append(INTERNAL_STIMULATOR)
        specs.append(NodeSpec(INTERNAL_STIMULATOR, 'fes_sim.ros.nodes.stimulator', 'stimulator',
                              {'enabled': True}))
    # A free-running controller started with the run is connected before it starts:
    # its first commands would otherwise be lost to a late discovery.
    # (Each spec gets a list of its own: YAML would alias a shared one, which rcl's
    # parameter parser refuses.)
    wait_for = [external.source] if controller and external.mode == ControlMode.FREE_RUNNING \
        else []
    for name, group in zip(muscle_names, groups):
        participants.append(name)
        specs.append(NodeSpec(name, 'fes_sim.ros.nodes.muscles', 'muscles',
                              {'muscles': group, 'body_node': BODY,
                               **({'wait_for_publishers': list(wait_for)} if wait_for else {})}))
    participants.append(BODY)
    specs.append(NodeSpec(BODY, 'fes_sim.ros.nodes.body', 'body', {}))
    lockstep_external = [external.source] if external.mode == ControlMode.LOCKSTEP else []
    if controller:
        specs.append(NodeSpec(external.source, 'fes_sim.ros.nodes.controller', 'pid_controller',
                              {'lockstep': external.mode == ControlMode.LOCKSTEP}))
    if recorder is not None:
        # The nodes whose published counts the recorder checks its file against.
        reporters = list(participants) + [COORDINATOR] + \
            ([external.source] if controller else [])
        participants.append(RECORDER)
        specs.append(NodeSpec(RECORDER, 'fes_sim.ros.nodes.recorder', 'recorder',
                              {'output': str(recorder), 'reporters': reporters,
                               **({'wait_for_publishers': list(wait_for)} if wait_for else {}),
                               **(recorder_options or {})}))
    if realtime_factor is None:
        realtime_factor = default_realtime_factor(scenario)
    coordinator = {'participants': participants, 'realtime_factor': float(realtime_factor),
                   'duration': float(duration_s), 'timeout': float(timeout_s),
                   'window': int(window), 'progress': bool(progress)}
    if startup_timeout_s is not None:
        coordinator['startup_timeout'] = float(startup_timeout_s)
    if lockstep_external:
        coordinator['external_participants'] = lockstep_external
    if summary_file:
        coordinator['summary_file'] = summary_file
    return [NodeSpec(COORDINATOR, 'fes_sim.ros.nodes.coordinator', 'coordinator',
                     coordinator)] + specs


def live_spec(host: str, port: int) -> NodeSpec:
    """Return the live node of ``fes-sim run --live``: a Foxglove server on ``host``:``port``.

    Not a participant (the coordinator does not wait for it) and not among
    the nodes a recording stores of its run (``run --from`` runs without it
    unless given ``--live`` again).
    """
    return NodeSpec(LIVE, 'fes_sim.ros.nodes.live', 'live', {'host': host, 'port': int(port)})


def _suggestion(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1)
    return f'did you mean {close[0]!r}? ' if close else ''


def check_overrides(specs: Sequence[NodeSpec],
                    overrides: Mapping[str, Mapping[str, Any]]) -> None:
    """Refuse ``--set NODE.PARAMETER=VALUE`` settings that a run's nodes would not take.

    overrides: node name -> {parameter: value}. ValueError, naming the setting
    as typed, for a node not in ``specs``, a parameter its node does not
    declare (:data:`NODE_PARAMETERS`) or a value of the wrong type.
    """
    modules = {s.name: s.module for s in specs}
    for node, values in overrides.items():
        if node not in modules:
            raise ValueError(f'--set {node}.{next(iter(values), "")}: no node {node!r} in this '
                             f'run; {_suggestion(node, list(modules))}'
                             f'nodes: {", ".join(sorted(modules))}')
        declared = NODE_PARAMETERS.get(modules[node])
        if declared is None:
            continue
        for name, value in values.items():
            if name not in declared:
                raise ValueError(f'--set {node}.{name}: node {node!r} has no parameter {name!r}; '
                                 f'{_suggestion(name, list(declared))}'
                                 f'its parameters: {", ".join(sorted(declared))}')
            kind = declared[name]
            if not value_fits(kind, value):
                raise ValueError(f'--set {node}.{name}: parameter {name!r} of node {node!r} '
                                 f'is a {_KIND_TEXT[kind]}, got {value!r}')


_KIND_TEXT = {ParameterType.BOOL: 'bool (true or false)', ParameterType.INTEGER: 'integer',
              ParameterType.DOUBLE: 'double (a number)', ParameterType.STRING: 'string',
              ParameterType.STRING_ARRAY: 'string array ([a, b])'}


def write_parameter_file(path: 'str | Path', scenario_spec: str,
                         specs: Sequence[NodeSpec]) -> Path:
    """Write :func:`parameter_document` as YAML to ``path``."""
    path = Path(path)
    header = ('# ROS 2 parameters of a fes_sim run, written by `fes-sim params`.\n'
              '# Start each node with: --ros-args --params-file ' + path.name + '\n')
    text = yaml.safe_dump(parameter_document(scenario_spec, specs), sort_keys=False,
                          default_flow_style=None, width=99)
    path.write_text(header + text, encoding='utf-8')
    return path


def rerun_specs(recorded: Sequence[NodeSpec], *, output: Optional[str], bag_metadata: bool,
                compression: Optional[str] = None, progress: bool = True,
                summary_file: str = '', realtime_factor: Optional[float] = None,
                timeout_s: Optional[float] = None,
                startup_timeout_s: Optional[float] = None) -> list[NodeSpec]:
    """Return the nodes of a recorded run to run again (``fes-sim run --from``).

    Every node with its recorded parameters; only where the new recording
    goes (``output``, a file, ``bag_metadata`` beside it; None: no
    recorder), the summary, progress and the pacing (``realtime_factor``,
    ``timeout_s``, ``startup_timeout_s``) change, none of which changes the
    data. The recorder keeps its recorded compression unless given. A run
    started paused (``start_paused``) runs through: when it was resumed by
    hand is not recorded. ValueError if the recorded run has no coordinator.
    """
    specs = []
    for spec in recorded:
        parameters = dict(spec.parameters)
        if spec.name == RECORDER:
            if output is None:
                continue
            parameters.update(output=output, bag_metadata=bag_metadata)
            if compression is not None:
                parameters['compression'] = compression
        elif spec.name == COORDINATOR:
            parameters['progress'] = bool(progress)
            # Pauses and resumes by hand are not recorded: the re-run runs through.
            parameters.pop('start_paused', None)
            parameters.pop('summary_file', None)
            if summary_file:
                parameters['summary_file'] = summary_file
            if output is None:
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
        raise ValueError(f'the recorded run has no {COORDINATOR!r} node')
    return specs
