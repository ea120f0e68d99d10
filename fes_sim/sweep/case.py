"""One case of a sweep: its scenario built, run on the in-process engine, reduced to metrics.

:func:`run_case` is what each Dask task calls; it needs no Dask and never
raises for a case that fails: a scenario the checks refuse (a value out of
range, a guard limit exceeded), a run that stops (a diverging body, a muscle
step refused) or any other exception gives the row with its ``error`` and NaN
metrics, so the rest of the sweep goes on. Its numbers are those of ``engine.run`` on the
case's scenario mapping (:meth:`fes_sim.sweep.spec.SweepSpec.case_scenario`),
the very call ``fes-sim simulate`` makes on that scenario's file.
"""

import math
import time
from typing import Any, Mapping, Sequence

from fes_sim import scenario as scenarios
from fes_sim.sim import engine
from fes_sim.sweep.spec import (CASE_COLUMN, case_scenario, ERROR_COLUMN, SECONDS_COLUMN,
                                SweepBase)

# Simulated steps of the warm-up run (loads the engine's compiled functions from numba's
# disk cache, or compiles them once) [chosen: the fewest that enter every compiled loop].
WARM_UP_STEPS = 10

# Sweeps (SweepBase.token) this process has warmed up for.
_warmed: set[str] = set()


def warm_up(base: SweepBase) -> None:
    """Run the sweep's scenario for a few steps, once per process.

    So no case pays the compilation or cache loading of the engine (its
    ``seconds`` are its own).
    """
    if base.token in _warmed:
        return
    _warmed.add(base.token)
    try:
        sc = scenarios.from_mapping(base.scenario, base.base_dir)
        engine.run(sc, duration_s=WARM_UP_STEPS * sc.step_s)
    except ValueError:
        pass            # the scenario is the sweep's; its cases report what is wrong with it


def shared(base: SweepBase) -> SweepBase:
    """Return ``base``: the task that holds a sweep's shared part on a cluster."""
    return base


def run_case(base: SweepBase, index: int, values: Mapping[str, Any]) -> dict[str, Any]:
    """Run case ``index`` (its swept ``values``) and return its row (without the values).

    The row: ``case``, one float per metric (NaN if the case failed), ``seconds``
    (wall time of scenario, run and metrics) and ``error`` ('' if it ran).
    """
    warm_up(base)
    start = time.perf_counter()
    row: dict[str, Any] = {CASE_COLUMN: index}
    try:
        sc = scenarios.from_mapping(case_scenario(base, values), base.base_dir)
        result = engine.run(sc)
        row.update({m.name: m.of(result) for m in base.metrics})
        error = ''
    except Exception as err:  # noqa: B902 (any failure is this case's, not the sweep's)
        row.update({m.name: math.nan for m in base.metrics})
        error = str(err) if isinstance(err, ValueError) else f'{type(err).__name__}: {err}'
    row[SECONDS_COLUMN] = time.perf_counter() - start
    row[ERROR_COLUMN] = error
    return row


def run_cases(base: SweepBase, indices: Sequence[int],
              values: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Run several cases one after the other (a task of ``--cases-per-task``); their rows."""
    return [run_case(base, i, v) for i, v in zip(indices, values)]
