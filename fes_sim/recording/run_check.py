"""After a recorded run: whether its file holds every message the run's nodes published.

:func:`check_recording` reads the recorder's message-count check
(:func:`fes_sim.recording.provenance.read_count_check`) of the file and
gives ``fes-sim run`` its exit code; no rclpy.
"""

import json
from pathlib import Path
import sys

from fes_sim.recording.provenance import describe_check, read_count_check
from fes_sim.recording.reader import Recording


def check_recording(path: Path, summary_file: str = '') -> int:
    """After a run: the recorder's message-count check of ``path``; returns the exit code.

    0 when every topic's recorded count equals its published count (warnings
    for topics that could not be checked); 1, with an error, for a count that
    differs, a file without the check (the recorder did not finish) or that
    cannot be read. The lines go to stderr. Adds a ``recording`` entry to the
    summary file.
    """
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
        summary = json.loads(Path(summary_file).read_text())
        summary['recording'] = {'path': str(path), 'messages': messages,
                                'counts': check['status'] if check else 'missing',
                                'problems': problems}
        Path(summary_file).write_text(json.dumps(summary, indent=1) + '\n')
    return code
