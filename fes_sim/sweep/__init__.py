"""Parameter sweeps: many runs of one scenario on the in-process engine, spread over Dask.

- :mod:`~fes_sim.sweep.spec`: the sweep file (scenario, grid or cases, metrics),
  :func:`load`, :func:`from_mapping`;
- :mod:`~fes_sim.sweep.metrics`: a metric, a reduction of one signal of a run;
- :mod:`~fes_sim.sweep.case`: one case run and reduced (no Dask);
- :mod:`~fes_sim.sweep.results`: the results table, its atomic Parquet file, resuming;
- :mod:`~fes_sim.sweep.cluster`: :func:`run_sweep` on a LocalCluster or a cluster by
  address.

Use from Python::

    from fes_sim import sweep

    spec = sweep.load('config/sweep_knee_extension.yaml')
    table = sweep.run_sweep(spec, workers=2)     # a pandas DataFrame, one row per case

Pure: nothing here imports rclpy.
"""

from fes_sim.sweep.case import run_case
from fes_sim.sweep.cluster import connect, run_sweep
from fes_sim.sweep.metrics import Metric, REDUCTIONS
from fes_sim.sweep.results import completed, frame, write
from fes_sim.sweep.spec import from_mapping, load, SweepBase, SweepSpec

__all__ = ['Metric', 'REDUCTIONS', 'SweepBase', 'SweepSpec', 'completed', 'connect', 'frame',
           'from_mapping', 'load', 'run_case', 'run_sweep', 'write']
