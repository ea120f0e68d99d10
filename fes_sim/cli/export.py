"""``fes-sim export RUN.mcap -o OUT.csv|OUT.parquet [--topic T ...]``: tidy tables of a recording.

One tidy table per topic (time columns, then one column per signal, e.g.
``position.right_knee``, ``fatigue.right_quadriceps``, then for MuscleStates
one column per own state of a muscle, ``right_quadriceps/c_n [1]``;
Stimulation as one row per message and channel; an Emg topic, an amplifier's
or the M-wave's, as one row per sample and muscle, :func:`emg_columns`). With one topic, ``-o
OUT.csv`` writes OUT.csv; with several, each topic goes to
``OUT.<topic>.csv`` (``/joint_states`` -> ``OUT.joint_states.csv``, slashes
inside a name become dots). Parquet alike. Each file is written under a
temporary name beside its target and renamed.

Exit codes: 0, 2 bad input (not an MCAP file, an unknown topic or format,
an output that cannot be written, refused before the recording is read; a
cut recording, with a warning), 1 any other failure (pandas or pyarrow
missing).
"""

import argparse
from pathlib import Path
import sys
from typing import Any, Optional, Sequence, TYPE_CHECKING

import numpy as np

from fes_sim.cli.common import warn_if_cut
from fes_sim.files import check_writable, write_atomically

if TYPE_CHECKING:
    from fes_sim.recording.reader import Recording

DESCRIPTION = ('Export tidy tables (time + one column per signal) of a recording. '
               'One topic: OUT itself; several: OUT.<topic>.<ext>.')
EXPORT_SUFFIXES = ('.csv', '.parquet')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``fes-sim export`` to ``parser``."""
    parser.add_argument('recording', type=Path, help='the .mcap file')
    parser.add_argument('-o', '--output', type=Path, required=True,
                        help='OUT.csv or OUT.parquet')
    parser.add_argument('--topic', action='append', dest='topics',
                        help='topic to export (repeat; default: every decodable topic)')


def export_paths(out: Path, topics: Sequence[str]) -> dict:
    """Topic -> output file: ``out`` for a single topic, else ``OUT.<topic>.<suffix>``."""
    if len(topics) == 1:
        return {topics[0]: out}
    paths = {}
    for topic in topics:
        slug = topic.strip('/').replace('/', '.') or 'root'
        paths[topic] = out.with_name(f'{out.stem}.{slug}{out.suffix}')
    return paths


def export_recording(rec: 'Recording', out: Path,
                     topics: Optional[Sequence[str]] = None) -> dict:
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
    from fes_sim.recording.reader import require_pandas, table_columns
    from fes_sim.wire.messages import MESSAGE_FIELDS
    pandas = require_pandas()
    if suffix == '.parquet':
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ImportError('pyarrow is not installed: Parquet export needs it '
                              '(.venv/bin/pip install pyarrow); CSV works without it') from None
    from fes_sim.wire.messages import EMG_TYPE
    if topics is None:
        names = [t.name for t in rec.topics.values() if t.type in MESSAGE_FIELDS
                 or t.type == EMG_TYPE]
        if not names:
            raise ValueError(f'{rec.path}: no topic of a type this tool decodes '
                             f'({sorted(MESSAGE_FIELDS)})')
    else:
        names = [rec.topic(t).name for t in topics]
    emg = {n for n in names if rec.topic(n).type == EMG_TYPE}
    decoded = rec.decode([n for n in names if n not in emg])
    paths = export_paths(out, names)
    for name, target in paths.items():
        columns = emg_columns(rec.emg(name)) if name in emg else table_columns(decoded[name])
        frame = pandas.DataFrame(columns, copy=False)
        if suffix == '.csv':
            write_atomically(target, lambda tmp: frame.to_csv(tmp, index=False))
        else:
            write_atomically(target, lambda tmp: frame.to_parquet(tmp, index=False))
    return paths


def emg_columns(messages: Sequence[dict]) -> dict:
    """Tidy columns of an Emg topic (``Recording.emg``): one row per sample and muscle.

    t (s, the sample's time: stamp + j / sampling_rate), log_time_ns of its
    message, message (its index), muscle, sample (first_sample + j), value (the
    amplifier's unit; the M-wave's mV).
    """
    t, log, index, muscle, sample, value = [], [], [], [], [], []
    for i, msg in enumerate(messages):
        n, names = msg['samples_per_muscle'], msg['name']
        if len(msg['samples']) != n * len(names):
            continue      # malformed (the muscles rejected it): in the recording, not here
        j = np.arange(n)
        for k, name in enumerate(names):
            t.append(msg['stamp_s'] + j / msg['sampling_rate'])
            log.append(np.full(n, int(round(msg['log_time_s'] * 1e9)), dtype=np.int64))
            index.append(np.full(n, i, dtype=np.int64))
            muscle.append(np.full(n, name, dtype=object))
            sample.append(msg['first_sample'] + j)
            value.append(msg['samples'][k * n:(k + 1) * n])

    def joined(parts: list, dtype: Any) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)
    return {'t': joined(t, float), 'log_time_ns': joined(log, np.int64),
            'message': joined(index, np.int64), 'muscle': joined(muscle, object),
            'sample': joined(sample, np.int64), 'value': joined(value, float)}


def run(args: argparse.Namespace) -> int:
    """Write the tables of ``args.recording``; print each file written."""
    from fes_sim.recording.reader import Recording
    from fes_sim.wire.messages import EMG_TYPE, MESSAGE_FIELDS
    check_writable(args.output, '-o')
    with Recording.open(args.recording) as rec:
        skipped = [f'{t.name} ({t.type})' for t in rec.topics.values()
                   if t.type not in MESSAGE_FIELDS and t.type != EMG_TYPE]
        paths = export_recording(rec, args.output, args.topics)
        counts = {name: rec.topic(name).count if rec.topic(name).type == EMG_TYPE
                  else len(rec.decode([name])[name]) for name in paths}
        for name, path in paths.items():
            print(f'wrote {path} ({name}, {counts[name]} messages)')
        if skipped and args.topics is None:
            print(f'skipped (type not decoded): {", ".join(skipped)}')
        sys.stdout.flush()
        return warn_if_cut('fes-sim export', rec)
