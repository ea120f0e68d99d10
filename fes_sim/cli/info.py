"""``fes-sim info RUN.mcap``: a recording's file, scenario, time span, topics and counts.

Exit codes: 0, 2 bad input (not an MCAP file; a cut recording, reported
with a warning after its complete chunks were read), 1 any other failure.
"""

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from fes_sim.cli.common import warn_if_cut

if TYPE_CHECKING:
    from fes_sim.recording.reader import Recording

DESCRIPTION = 'Describe a recording: topics, types, counts, duration, scenario.'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim info`` to ``parser``."""
    parser.add_argument('recording', type=Path, help='the .mcap file')


def _size(n_bytes: float) -> str:
    for unit in ('B', 'kB', 'MB', 'GB'):
        if n_bytes < 1000 or unit == 'GB':
            return f'{n_bytes:.0f} {unit}' if unit == 'B' else f'{n_bytes:.1f} {unit}'
        n_bytes /= 1000
    return f'{n_bytes} B'


def format_info(rec: 'Recording') -> str:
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
    from fes_sim.recording.provenance import (check_runnable, describe_check, nodes_from_json,
                                              read_count_check, RUN_METADATA)
    check = read_count_check(rec)
    if check is not None:
        problems = describe_check(check)
        lines.append('counts:      ' + ('ok (every topic: recorded = published)'
                                        if check['status'] == 'ok' else check['status']))
        lines.extend(f'             {line}' for line in problems)
    if RUN_METADATA in rec.metadata:
        try:
            check_runnable(nodes_from_json(rec.metadata[RUN_METADATA].get('nodes', '')),
                           RUN_METADATA)
            lines.append(f're-run:      fes-sim run --from {rec.path}')
        except ValueError as err:
            lines.append(f're-run:      not possible: {err}')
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


def run(args: argparse.Namespace) -> int:
    """Print the report of ``args.recording``."""
    from fes_sim.recording.reader import Recording
    with Recording.open(args.recording) as rec:
        print(format_info(rec), flush=True)
        return warn_if_cut('fes-sim info', rec)
