"""What a recording keeps of its run, to check it and to run it again (no rclpy).

The recorder node stores, beside the messages:

- attachment ``scenario.yaml``: the scenario file as written, and, when the
  scenario names its muscle geometry file, that file as attachment
  ``geometry/<name>`` (so the recording alone re-runs the scenario): <name>
  is the name the scenario gives when that stays inside the scenario's
  directory, else the file's base name (an absolute path, or one that
  climbs out with ``..``); the scenario written back beside it then names
  the stored file (:meth:`RecordedRun.write_files`);
- attachment ``params.yaml``: every node's parameters, as the ROS 2
  parameter file ``fes-sim params`` writes (``scenario: scenario.yaml``);
- metadata ``fes_sim_run``: ``nodes``, a JSON list of every node of the run
  (name, Python module, executable, parameters), which ``fes-sim run --from``
  starts again (:func:`check_runnable`: fes_sim's own nodes only);
- metadata ``message_counts``, at the end of the run: per topic the messages
  recorded and the messages its publishers report having sent (their DONE
  acknowledgements), and ``status``: ``ok`` (every count equal), ``mismatch``
  or ``unchecked`` (a publisher did not report).
"""

from dataclasses import dataclass, field
import json
from pathlib import Path, PurePosixPath
import re
from typing import Any, Mapping, Optional, Sequence

import yaml

from fes_sim.files import config_dir
from fes_sim.recording.run_nodes import NodeSpec, parameter_document
from fes_sim.recording.writer import McapWriter, SCENARIO_ATTACHMENT

PARAMS_ATTACHMENT = 'params.yaml'
GEOMETRY_PREFIX = 'geometry/'
RUN_METADATA = 'fes_sim_run'
COUNTS_METADATA = 'message_counts'
RUN_FORMAT = '1'
# The modules of fes_sim's nodes: what a recorded node list may name to run again.
NODE_MODULE = r'fes_sim\.ros\.nodes\.[a-z][a-z_]*'


def nodes_json(specs: Sequence[NodeSpec]) -> str:
    """Return the ``fes_sim_run`` ``nodes`` value: every node of a run as compact JSON."""
    return json.dumps([{'name': s.name, 'module': s.module, 'executable': s.executable,
                        'parameters': s.parameters} for s in specs],
                      sort_keys=True, separators=(',', ':'))


def nodes_from_json(text: str, where: str = 'nodes') -> list[NodeSpec]:
    """Parse :func:`nodes_json` output; ValueError naming ``where`` if malformed."""
    try:
        data = json.loads(text)
        specs = [NodeSpec(str(d['name']), str(d['module']), str(d['executable']),
                          dict(d['parameters'])) for d in data]
    except (ValueError, TypeError, KeyError) as err:
        raise ValueError(f'{where}: not a list of nodes ({err})') from None
    if not specs:
        raise ValueError(f'{where}: no nodes')
    return specs


def check_runnable(specs: Sequence[NodeSpec], where: str = 'nodes') -> None:
    """Refuse to run a recorded node list that names a module other than fes_sim's nodes.

    The list names the modules ``fes-sim run --from`` starts (``python -m``):
    only fes_sim's own nodes, ``fes_sim.ros.nodes.*``, are. ValueError naming
    ``where``, the node and its module. Reading the list needs no such check.
    """
    for spec in specs:
        if not re.fullmatch(NODE_MODULE, spec.module):
            raise ValueError(f'{where}: node {spec.name!r}: module {spec.module!r} is not a '
                             f'fes_sim node (fes_sim.ros.nodes.*): not run; run its scenario '
                             f'(attachment {SCENARIO_ATTACHMENT}) with fes-sim run instead')


def geometry_file(scenario_text: str, scenario_path: Optional[Path]) -> Optional[tuple]:
    """(name, path) of the muscle geometry file a scenario names, as its loader finds it.

    None when the geometry is inline. Same search as :mod:`fes_sim.scenario`:
    beside the scenario file, then in ``config/``.
    """
    spec = _geometry_spec(scenario_text, default='muscles.yaml')
    if spec is None:
        return None
    bases = ([scenario_path.parent] if scenario_path is not None else []) + [config_dir()]
    for base in bases:
        if (base / spec).is_file():
            return spec, base / spec
    return None


def stored_geometry_name(spec: str) -> str:
    """Return the name under ``geometry/`` of the geometry file a scenario names ``spec``.

    ``spec`` itself when it is relative and stays inside its directory; else
    the file's base name, so that every stored name stays inside the directory
    a recorded run is written back into.
    """
    path = PurePosixPath(spec.replace('\\', '/'))
    if path.is_absolute() or '..' in path.parts or not path.parts:
        return path.name or 'geometry.yaml'
    return spec


def with_geometry(scenario_text: str, name: str) -> str:
    """Return ``scenario_text`` with its top-level ``geometry:`` naming ``name``.

    The line is rewritten in place (comments and layout kept); a scenario
    whose geometry key is not on a line of its own is written out again by
    the YAML dumper. ValueError when the text has no geometry key.
    """
    pattern = re.compile(r'^geometry:[ \t]*[^#\n]*?([ \t]*#.*)?$', re.M)
    if pattern.search(scenario_text):
        return pattern.sub(lambda m: f'geometry: {json.dumps(name)}{m.group(1) or ""}',
                           scenario_text, count=1)
    data = yaml.safe_load(scenario_text)
    if not isinstance(data, dict) or 'geometry' not in data:
        raise ValueError('recording: the stored scenario names no geometry file')
    data['geometry'] = name
    return yaml.safe_dump(data, sort_keys=False)


def attach_run(writer: McapWriter, scenario_spec: str, scenario_name: str, description: str,
               nodes: str) -> None:
    """Store the scenario (text and geometry file), the parameters and the node list.

    scenario_spec: the ``scenario`` parameter (a file path or the YAML text);
    nodes: :func:`nodes_json` of the run ('' when unknown: only the scenario
    is stored).
    """
    path = None if '\n' in scenario_spec else Path(scenario_spec)
    text = scenario_spec if path is None else path.read_text(encoding='utf-8')
    writer.add_scenario(scenario_name, text, description)
    geometry = geometry_file(text, path)
    if geometry is not None:
        writer.add_attachment(GEOMETRY_PREFIX + stored_geometry_name(geometry[0]),
                              geometry[1].read_bytes(),
                              'application/yaml')
    if nodes:
        specs = nodes_from_json(nodes, 'recorder parameter run_nodes')
        params = yaml.safe_dump(parameter_document(SCENARIO_ATTACHMENT, specs),
                                sort_keys=False, default_flow_style=None, width=99)
        writer.add_attachment(PARAMS_ATTACHMENT, params.encode('utf-8'), 'application/yaml')
        writer.add_metadata(RUN_METADATA, {'format': RUN_FORMAT, 'nodes': nodes})


@dataclass(frozen=True)
class RecordedRun:
    """A run as its recording stored it: scenario text, its files, every node's parameters."""

    scenario_text: str
    files: dict = field(default_factory=dict)      # relative name -> bytes (geometry)
    nodes: tuple = ()                              # NodeSpec, as recorded

    def write_files(self, directory: Path) -> Path:
        """Write the scenario and its files into ``directory``; return the scenario path."""
        directory = Path(directory)
        for name, data in self.files.items():
            # A recording from before names were kept inside may name an absolute path.
            name = stored_geometry_name(name)
            target = (directory / name).resolve()
            if directory.resolve() not in target.parents:
                raise ValueError(f'recording: attachment {GEOMETRY_PREFIX}{name} points out of '
                                 f'the run directory')
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        text = self.scenario_text
        spec = _geometry_spec(text)
        if spec is not None and stored_geometry_name(spec) != spec:
            text = with_geometry(text, stored_geometry_name(spec))
        scenario = directory / SCENARIO_ATTACHMENT
        scenario.write_text(text, encoding='utf-8')
        return scenario


def _geometry_spec(scenario_text: str, default: Optional[str] = None) -> Optional[str]:
    """Return the file a scenario's ``geometry:`` names (``default`` without the key).

    None when the geometry is inline or the text is not a YAML mapping.
    """
    try:
        data = yaml.safe_load(scenario_text)
    except yaml.YAMLError:
        return None
    spec = data.get('geometry', default) if isinstance(data, Mapping) else None
    return spec if isinstance(spec, str) else None


def recorded_run(rec: Any) -> RecordedRun:
    """Return the run stored in recording ``rec`` (a :class:`~fes_sim.recording.Recording`).

    ValueError naming what is missing when the recording cannot be run again.
    """
    attachments = rec.attachments
    if SCENARIO_ATTACHMENT not in attachments:
        raise ValueError(f'{rec.path}: no {SCENARIO_ATTACHMENT} attachment: the scenario of '
                         f'this recording is unknown')
    run = rec.metadata.get(RUN_METADATA)
    if not run or 'nodes' not in run:
        raise ValueError(f'{rec.path}: no {RUN_METADATA} metadata (node parameters): recorded '
                         f'without them; run its scenario instead (fes-sim run SCENARIO.yaml; '
                         f'fes-sim info shows which)')
    if run.get('format') != RUN_FORMAT:
        raise ValueError(f'{rec.path}: {RUN_METADATA} format {run.get("format")!r} is not '
                         f'{RUN_FORMAT!r}')
    nodes = nodes_from_json(run['nodes'], f'{rec.path}: {RUN_METADATA} nodes')
    files = {name[len(GEOMETRY_PREFIX):]: a.data for name, a in attachments.items()
             if name.startswith(GEOMETRY_PREFIX)}
    return RecordedRun(attachments[SCENARIO_ATTACHMENT].data.decode('utf-8'), files,
                       tuple(nodes))


# -- message counts ----------------------------------------------------------

def count_check(recorded: Mapping[str, int], reports: Mapping[str, Mapping[str, int]],
                sources: Mapping[str, Sequence[str]], expected: Sequence[str]) -> dict:
    """Compare the messages recorded per topic with the counts their publishers report.

    recorded: topic -> messages written; reports: node -> {topic: published}
    (DONE acknowledgements); sources: topic -> header frame_ids seen (the
    nodes that sent them, for stamped topics); expected: nodes that should
    have reported. A topic is checked when some node reported it and every
    source seen on it reported; ``status`` is ``ok`` when every checked
    topic matches, no expected node is missing and nothing is unchecked.
    """
    missing = [n for n in expected if n not in reports]
    topics: dict = {}
    for topic, n_recorded in recorded.items():
        reporters = [node for node, counts in reports.items() if topic in counts]
        published: Optional[int] = sum(reports[node][topic] for node in reporters)
        silent = sorted(s for s in sources.get(topic, ()) if s and s not in reports)
        if silent or (not reporters and n_recorded):
            published = None
        elif not reporters:
            published = 0
        topics[topic] = {'recorded': int(n_recorded), 'published': published,
                         'unreported_sources': silent}
    mismatched = [t for t, c in topics.items()
                  if c['published'] is not None and c['published'] != c['recorded']]
    unchecked = [t for t, c in topics.items() if c['published'] is None]
    status = 'mismatch' if mismatched else 'unchecked' if (unchecked or missing) else 'ok'
    return {'status': status, 'topics': topics, 'missing_reports': missing,
            'mismatched': mismatched, 'unchecked': unchecked}


def counts_record(check: Mapping[str, Any]) -> dict:
    """Return the ``message_counts`` metadata record (string values) of a :func:`count_check`."""
    return {'status': check['status'], 'topics': json.dumps(check['topics'], sort_keys=True),
            'missing_reports': json.dumps(check['missing_reports'])}


def read_count_check(rec: Any) -> Optional[dict]:
    """Return the ``message_counts`` record of a recording, parsed (None if it has none)."""
    record = rec.metadata.get(COUNTS_METADATA)
    if not record:
        return None
    try:
        topics = json.loads(record.get('topics', '{}'))
        missing = json.loads(record.get('missing_reports', '[]'))
    except ValueError:
        raise ValueError(f'{rec.path}: metadata {COUNTS_METADATA} is not JSON') from None
    return {'status': record.get('status', '?'), 'topics': topics, 'missing_reports': missing,
            'mismatched': [t for t, c in topics.items()
                           if c.get('published') is not None
                           and c['published'] != c.get('recorded')],
            'unchecked': [t for t, c in topics.items() if c.get('published') is None]}


def describe_check(check: Mapping[str, Any]) -> list[str]:
    """One line per problem of a count check (empty when the status is ok)."""
    lines = []
    for topic in check['mismatched']:
        c = check['topics'][topic]
        lines.append(f'{topic}: {c["recorded"]} messages recorded, {c["published"]} published')
    for topic in check['unchecked']:
        c = check['topics'][topic]
        who = (f'publisher {", ".join(c["unreported_sources"])} did not report'
               if c.get('unreported_sources') else 'no publisher reported it')
        lines.append(f'{topic}: {c["recorded"]} messages recorded, count not checked ({who})')
    for node in check['missing_reports']:
        lines.append(f'node {node!r} did not report its published counts')
    return lines
