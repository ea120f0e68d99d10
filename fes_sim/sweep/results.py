"""A sweep's results table: one row per case, written to Parquet atomically, read to resume.

Columns (:attr:`fes_sim.sweep.spec.SweepSpec.columns`): ``case`` (the case's
index in the sweep: grid order, last key fastest, or the ``cases`` list),
one per swept key (named as the key; null where a ``cases`` entry leaves the
key out), one per metric (float, NaN if the case failed), ``seconds`` (wall
time of the case on its worker, s) and ``error`` ('' if the case ran).
Rows are in case order.
"""

from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd

from fes_sim.files import write_atomically
from fes_sim.sweep.spec import CASE_COLUMN, ERROR_COLUMN, SECONDS_COLUMN, SweepSpec

# Start of the error of a case the cluster lost (not the case's own failure):
# ``--resume`` runs such cases again.
LOST_PREFIX = 'sweep: '


def frame(spec: SweepSpec, rows: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """Return the results table of ``rows`` (each from :func:`fes_sim.sweep.case.run_case`)."""
    records = []
    for row in sorted(rows, key=lambda r: r[CASE_COLUMN]):
        values = spec.cases[row[CASE_COLUMN]]
        records.append({**row, **{k: values.get(k) for k in spec.keys}})
    table = pd.DataFrame.from_records(records, columns=spec.columns)
    table[CASE_COLUMN] = table[CASE_COLUMN].astype('int64')
    for name in [m.name for m in spec.metrics] + [SECONDS_COLUMN]:
        table[name] = table[name].astype('float64')
    table[ERROR_COLUMN] = table[ERROR_COLUMN].astype(object)
    return table


def write(table: pd.DataFrame, path: 'str | Path') -> None:
    """Write ``table`` to the Parquet file ``path`` atomically.

    The old file or the new one, never half of one (OSError names ``path``).
    """
    write_atomically(Path(path), lambda tmp: table.to_parquet(tmp, index=False))


def _same(a: Any, b: Any) -> bool:
    """Whether a swept value read back from Parquet is the value of the sweep file."""
    if isinstance(a, np.ndarray):
        a = a.tolist()
    if a is None or (isinstance(a, float) and np.isnan(a)):
        return b is None
    return bool(a == b)


def completed(spec: SweepSpec, path: 'str | Path') -> list[dict[str, Any]]:
    """Return the rows of an existing results file of this sweep that ``--resume`` keeps.

    Every row that ran or failed on its own; not the cases the cluster lost.
    ValueError if the file is not this sweep's (other columns, or a case's
    swept values differ); no rows if there is no file.
    """
    path = Path(path)
    if not path.exists():
        return []
    try:
        table = pd.read_parquet(path)
    except (OSError, ValueError) as err:
        raise ValueError(f'--resume: cannot read {path} as a results table: {err}') from None
    if list(table.columns) != spec.columns:
        raise ValueError(f'--resume: {path} is not a results table of this sweep: its '
                         f'columns are {list(table.columns)}, this sweep has {spec.columns}')
    rows = []
    for record in table.to_dict('records'):
        index = int(record[CASE_COLUMN])
        if not 0 <= index < len(spec.cases):
            raise ValueError(f'--resume: {path} has case {index}; this sweep has cases '
                             f'0..{len(spec.cases) - 1}')
        values = spec.cases[index]
        for key in spec.keys:
            if not _same(record[key], values.get(key)):
                raise ValueError(f'--resume: {path} case {index} has {key} = {record[key]!r}, '
                                 f'this sweep {values.get(key)!r}: not a results table of '
                                 f'this sweep')
        if str(record[ERROR_COLUMN]).startswith(LOST_PREFIX):
            continue
        rows.append({**{k: v for k, v in record.items() if k not in spec.keys},
                     CASE_COLUMN: index})
    return rows
