"""What several fes-sim commands share: checks of their options, a cut recording's warning.

Each check raises ValueError naming the option (exit code 2), before
anything runs.
"""

import math
from pathlib import Path
import sys
from typing import Any, Optional

from fes_sim.files import check_writable

# The figure formats every command that draws writes (by the file's suffix).
PLOT_SUFFIXES = ('.png', '.svg', '.pdf')


def check_figure(path: str, option: str) -> None:
    """Refuse a figure path (``option``) with an unknown suffix or that cannot be written."""
    if Path(path).suffix.lower() not in PLOT_SUFFIXES:
        raise ValueError(f'{option} {path}: a figure is one of {", ".join(PLOT_SUFFIXES)}')
    check_writable(path, option)


def check_positive(option: str, value: float) -> float:
    """Return ``value`` of ``option`` if finite and > 0, else ValueError naming the option."""
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{option}: must be positive and finite, got {value:g}')
    return value


def check_duration(duration_s: Optional[float]) -> None:
    """Refuse a ``--duration`` (s) that is given and not > 0."""
    if duration_s is not None and not duration_s > 0.0:
        raise ValueError(f'--duration must be > 0, got {duration_s}')


def warn_if_cut(prog: str, rec: Any) -> int:
    """Return the exit code for a recording whose data were used: 2, with a warning, if cut.

    rec: a :class:`fes_sim.recording.Recording`.
    """
    if rec.complete:
        return 0
    print(f'{prog}: warning: {rec.path} is not finalised (writer killed?): only its complete '
          'chunks were read', file=sys.stderr)
    return 2
