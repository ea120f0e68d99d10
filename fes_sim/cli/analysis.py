"""Analysis of a recording: ``info``, ``plot`` (the seed's figure 5) and ``export`` (CSV, Parquet).

Each ``main_*`` takes an argv list (without the command name) and returns an
exit code: 0 success, 2 bad usage or bad input (not an MCAP file, a missing
topic, an unknown output format, an output that cannot be written, refused
before the recording is read; a cut recording, reported with a warning after
its complete chunks were used), 1 any other failure (a missing optional
package). Errors are one line on stderr, never a traceback. Outputs are
written under a temporary name in the target directory and renamed, so no
half-written file is ever left behind.

Export layout: one tidy table per topic (time columns, then one column per
signal, e.g. ``position.right_knee``, ``fatigue.right_quadriceps``, then for
MuscleStates one column per own state of a muscle, ``right_quadriceps/c_n [1]``;
Stimulation as one row per message and channel). With one topic, ``-o OUT.csv``
writes OUT.csv; with several, each topic goes to ``OUT.<topic>.csv``
(``/joint_states`` -> ``OUT.joint_states.csv``, slashes inside a name become
dots). Parquet alike.
"""

import argparse
from pathlib import Path
import sys
from typing import Optional, Sequence

from fes_sim.cli.exit_codes import run_command
from fes_sim.files import check_writable, write_atomically
from fes_sim.recording.reader import (MuscleStates, Recording, require_pandas, STIMULATION,
                                      table_columns)
from fes_sim.recording.writer import SCENARIO_METADATA
from fes_sim.wire.fields import split_model_state_label
from fes_sim.wire.messages import MESSAGE_FIELDS

KNEES = ('right_knee', 'left_knee')
PLOT_SUFFIXES = ('.png', '.svg', '.pdf')
EXPORT_SUFFIXES = ('.csv', '.parquet')
# The example PID controller's module; older recordings name it by its old path.
CONTROLLER_MODULES = ('fes_sim.ros.nodes.controller', 'fes_sim.nodes.controller')


def _size(n_bytes: int) -> str:
    for unit in ('B', 'kB', 'MB', 'GB'):
        if n_bytes < 1000 or unit == 'GB':
            return f'{n_bytes:.0f} {unit}' if unit == 'B' else f'{n_bytes:.1f} {unit}'
        n_bytes /= 1000
    return f'{n_bytes} B'


def format_info(rec: Recording) -> str:
    """Return the ``info`` report of a recording: file, scenario, time span, topics."""
    size = rec.path.stat().st_size
    state = ('complete' if rec.complete else
             'NOT finalised (writer killed?): read up to its last complete chunk')
    lines = [f'file:        {rec.path} ({_size(size)}, {state})',
             f'profile:     {rec.profile or "(none)"} (written by {rec.library or "?"})']
    bag = rec.bag_metadata
    if isinstance(bag, dict):
        lines.append(f'bag format:  {bag.get("version", "?")}, ROS {bag.get("ros_distro", "?")}')
    lines.append(f'scenario:    {rec.scenario_name or "(not recorded)"}')
    if rec.start_ns is None:
        lines.append('time:        no messages')
    else:
        lines.append(f'time:        {rec.start_ns * 1e-9:.3f} s to {rec.end_ns * 1e-9:.3f} s '
                     f'(log time), duration {rec.duration_s:.3f} s')
    lines.append(f'messages:    {rec.message_count}')
    from fes_sim.recording.provenance import describe_check, read_count_check, RUN_METADATA
    check = read_count_check(rec)
    if check is not None:
        problems = describe_check(check)
        lines.append('counts:      ' + ('ok (every topic: recorded = published)'
                                        if check['status'] == 'ok' else check['status']))
        lines.extend(f'             {line}' for line in problems)
    if RUN_METADATA in rec.metadata:
        lines.append(f're-run:      fes-sim run --from {rec.path}')
    topics = list(rec.topics.values())
    if topics:
        width_name = max(len('topic'), *(len(t.name) for t in topics))
        width_type = max(len('type'), *(len(t.type) for t in topics))
        lines.append('')
        lines.append(f'{"topic":<{width_name}}  {"type":<{width_type}}  {"count":>9}  '
                     f'{"rate (Hz)":>9}')
        for t in topics:
            lines.append(f'{t.name:<{width_name}}  {t.type:<{width_type}}  {t.count:>9}  '
                         f'{t.rate_hz:>9.1f}')
    attachments = rec.attachments
    if attachments:
        lines.append('')
        lines.append('attachments: ' + ', '.join(
            f'{a.name} ({a.media_type}, {_size(len(a.data))})' for a in attachments.values()))
    if rec.metadata:
        lines.append(f'metadata:    {", ".join(rec.metadata)}')
    return '\n'.join(lines)


def plot_recording(rec: Recording, path: Path, joint_topic: Optional[str] = None,
                   muscle_topic: Optional[str] = None) -> list:
    """Draw the seed's figure 5 of ``rec`` to ``path``; return the panel titles.

    Right (and left) knee angle Q and muscle torque (JointState position, rad,
    and effort, N m), then what the recording's families have
    (:func:`fes_sim.cli.plots.panels_for`): force (N) and fatigue (1) of every
    muscle, k_c (N/m), F_c (N) and eps_c (1) of the DEMAR muscles, CN, A, Km,
    tau1 of the Ding-form ones, against
    the header stamps (s); stimulated bursts shaded if a Stimulation topic exists,
    each setting from the log time of its message (when it reached the run,
    :meth:`fes_sim.recording.reader.Stimulation.held`).
    """
    from fes_sim.cli.plots import figure5, panels_for

    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f'{path}: figure format {path.suffix!r} is not one of '
                         f'{list(PLOT_SUFFIXES)}')
    joints = rec.joint_states(joint_topic)
    knees = [k for k in KNEES if k in joints.names]
    if 'right_knee' not in knees:
        raise ValueError(f'{rec.path}: topic {joints.topic} has no right_knee joint; joints: '
                         f'{list(joints.names)}')
    if len(joints) == 0:
        raise ValueError(f'{rec.path}: topic {joints.topic} has no messages')
    muscles = rec.muscle_states(muscle_topic)
    if len(muscles) == 0:
        raise ValueError(f'{rec.path}: topic {muscles.topic} has no messages')
    stimulation = None
    stim_topics = [t.name for t in rec.topics.values() if t.type == STIMULATION]
    if len(stim_topics) == 1:
        stim = rec.stimulation(stim_topics[0])
        stimulation = {m: stim.held(m, muscles.t) for m in muscles.names}
    # The scenario's description when it fits on the figure's title line.
    description = rec.metadata.get(SCENARIO_METADATA, {}).get('description', '')
    name = rec.scenario_name
    title = f'{rec.path.name}: knee angle, torques and contractile element states'
    if name:
        title = f'{name} ({rec.path.name})'
        if description and len(title) + len(description) < 100:
            title = f'{title}: {description}'
    signals = muscle_panel_signals(muscles)
    return list(write_atomically(path, lambda tmp: figure5(
        tmp, joints.t, {k: joints.position[:, joints.index(k)] for k in knees},
        {k: joints.effort[:, joints.index(k)] for k in knees}, muscles.t, signals,
        title=title, stimulation=stimulation, targets=controller_targets(rec),
        panels=panels_for(signals))))


def muscle_panel_signals(muscles: MuscleStates) -> dict:
    """Muscle name -> {key: (n_msgs,) values} of what the figure can draw of it.

    force, fatigue, k_c, f_c, eps_c of every muscle (fatigue only if recorded),
    and the muscle's own recorded states by their names (c_n, a, km, tau1, phi, ...).
    """
    keys = ('force', 'fatigue', 'k_c', 'f_c', 'eps_c') if muscles.fatigue_recorded else \
        ('force', 'k_c', 'f_c', 'eps_c')
    signals = {m: {key: muscles.signal(key)[:, i] for key in keys}
               for i, m in enumerate(muscles.names)}
    for j, label in enumerate(muscles.state_names):
        muscle, state = split_model_state_label(label)
        if muscle in signals:
            signals[muscle].setdefault(state, muscles.state_values[:, j])
    return signals


def controller_targets(rec: Recording) -> dict:
    """Joint name -> target angle (rad) of each example PID controller the run started.

    Read from the node parameters the recording stores; the controller's own
    defaults (:class:`fes_sim.stimulation.pid.PidStimulationConfig`) fill in what the
    run did not set. Empty for a recording without them.
    """
    from fes_sim.recording.provenance import RUN_METADATA, nodes_from_json
    from fes_sim.stimulation.pid import PidStimulationConfig

    run = rec.metadata.get(RUN_METADATA) or {}
    try:
        nodes = nodes_from_json(run['nodes']) if 'nodes' in run else []
    except ValueError:
        return {}
    default = PidStimulationConfig()
    return {str(node.parameters.get('joint', default.joint)):
            float(node.parameters.get('target', default.target_rad))
            for node in nodes if node.module in CONTROLLER_MODULES}


def export_paths(out: Path, topics: Sequence[str]) -> dict:
    """Topic -> output file: ``out`` for a single topic, else ``OUT.<topic>.<suffix>``."""
    if len(topics) == 1:
        return {topics[0]: out}
    paths = {}
    for topic in topics:
        slug = topic.strip('/').replace('/', '.') or 'root'
        paths[topic] = out.with_name(f'{out.stem}.{slug}{out.suffix}')
    return paths


def export_recording(rec: Recording, out: Path, topics: Optional[Sequence[str]] = None) -> dict:
    """Write each topic's tidy table to CSV or Parquet (by ``out``'s suffix); return topic -> path.

    topics: default every topic this reader decodes. Raises ValueError for an
    unknown suffix or topic, ImportError if pandas (or pyarrow for Parquet)
    is missing.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in EXPORT_SUFFIXES:
        raise ValueError(f'{out}: export format {out.suffix!r} is not one of '
                         f'{list(EXPORT_SUFFIXES)}')
    pandas = require_pandas()
    if suffix == '.parquet':
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ImportError('pyarrow is not installed: Parquet export needs it '
                              '(.venv/bin/pip install pyarrow); CSV works without it') from None
    if topics is None:
        names = [t.name for t in rec.topics.values() if t.type in MESSAGE_FIELDS]
        if not names:
            raise ValueError(f'{rec.path}: no topic of a type this tool decodes '
                             f'({sorted(MESSAGE_FIELDS)})')
    else:
        names = [rec.topic(t).name for t in topics]
    decoded = rec.decode(names)
    paths = export_paths(out, names)
    for name, target in paths.items():
        frame = pandas.DataFrame(table_columns(decoded[name]), copy=False)
        if suffix == '.csv':
            write_atomically(target, lambda tmp: frame.to_csv(tmp, index=False))
        else:
            write_atomically(target, lambda tmp: frame.to_parquet(tmp, index=False))
    return paths


def _warn_if_cut(prog: str, rec: Recording) -> int:
    """Exit code for a recording whose data were used: 2, with a warning, if it is cut."""
    if rec.complete:
        return 0
    print(f'{prog}: warning: {rec.path} is not finalised (writer killed?): only its complete '
          'chunks were read', file=sys.stderr)
    return 2


INFO_DESCRIPTION = 'Describe a recording: topics, types, counts, duration, scenario.'
PLOT_DESCRIPTION = ("Draw the paper's figure 5 (knee angle, knee torques, k_c, F_c, eps_c "
                    'against time) from a recording.')
EXPORT_DESCRIPTION = ('Export tidy tables (time + one column per signal) of a recording. '
                      'One topic: OUT itself; several: OUT.<topic>.<ext>.')


def info_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add ``fes-sim info``'s arguments to ``parser``; return it."""
    parser.add_argument('recording', type=Path, help='the .mcap file')
    return parser


def plot_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add ``fes-sim plot``'s arguments to ``parser``; return it."""
    parser.add_argument('recording', type=Path, help='the .mcap file')
    parser.add_argument('-o', '--output', type=Path,
                        help='figure file, .png, .svg or .pdf (default: RUN.png beside RUN)')
    parser.add_argument('--joint-topic', help='JointState topic (default: the only one)')
    parser.add_argument('--muscle-topic', help='MuscleStates topic (default: the only one)')
    return parser


def export_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add ``fes-sim export``'s arguments to ``parser``; return it."""
    parser.add_argument('recording', type=Path, help='the .mcap file')
    parser.add_argument('-o', '--output', type=Path, required=True,
                        help='OUT.csv or OUT.parquet')
    parser.add_argument('--topic', action='append', dest='topics',
                        help='topic to export (repeat; default: every decodable topic)')
    return parser


def main_info(argv: Optional[Sequence[str]] = None) -> int:
    """``fes-sim info RUN.mcap``: topics, types, counts, duration, scenario."""
    prog = 'fes-sim info'
    parser = info_arguments(argparse.ArgumentParser(prog=prog, description=INFO_DESCRIPTION))

    def action(args: argparse.Namespace) -> int:
        with Recording.open(args.recording) as rec:
            print(format_info(rec), flush=True)
            return _warn_if_cut(prog, rec)
    return run_command(prog, action, parser=parser, argv=argv)


def main_plot(argv: Optional[Sequence[str]] = None) -> int:
    """``fes-sim plot RUN.mcap [-o FIG.png|.svg|.pdf]``: the seed's figure 5."""
    prog = 'fes-sim plot'
    parser = plot_arguments(argparse.ArgumentParser(prog=prog, description=PLOT_DESCRIPTION))

    def action(args: argparse.Namespace) -> int:
        output = args.output or args.recording.with_suffix('.png')
        check_writable(output, '-o')
        with Recording.open(args.recording) as rec:
            plot_recording(rec, output, args.joint_topic, args.muscle_topic)
            print(f'wrote {output}', flush=True)
            return _warn_if_cut(prog, rec)
    return run_command(prog, action, parser=parser, argv=argv)


def main_export(argv: Optional[Sequence[str]] = None) -> int:
    """``fes-sim export RUN.mcap -o OUT.csv|OUT.parquet [--topic T ...]``."""
    prog = 'fes-sim export'
    parser = export_arguments(argparse.ArgumentParser(prog=prog,
                                                      description=EXPORT_DESCRIPTION))

    def action(args: argparse.Namespace) -> int:
        check_writable(args.output, '-o')
        with Recording.open(args.recording) as rec:
            skipped = [f'{t.name} ({t.type})' for t in rec.topics.values()
                       if t.type not in MESSAGE_FIELDS]
            paths = export_recording(rec, args.output, args.topics)
            counts = {name: len(rec.decode([name])[name]) for name in paths}
            for name, path in paths.items():
                print(f'wrote {path} ({name}, {counts[name]} messages)')
            if skipped and args.topics is None:
                print(f'skipped (type not decoded): {", ".join(skipped)}')
            sys.stdout.flush()
            return _warn_if_cut(prog, rec)
    return run_command(prog, action, parser=parser, argv=argv)


__all__ = ['export_arguments', 'export_paths', 'export_recording', 'format_info',
           'info_arguments', 'main_export', 'main_info', 'main_plot', 'plot_arguments',
           'plot_recording', 'write_atomically']
