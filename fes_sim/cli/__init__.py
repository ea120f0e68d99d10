"""The command line: ``fes-sim`` (:mod:`~fes_sim.cli.main`), its plots and its checks.

- :mod:`~fes_sim.cli.main`: the argparse tree of every subcommand, the exit codes;
- :mod:`~fes_sim.cli.analysis`: ``info``, ``plot`` and ``export`` of a recording;
- :mod:`~fes_sim.cli.plots`: the figures;
- :mod:`~fes_sim.cli.validate`: ``fes-sim validate``.
"""

from fes_sim.cli.main import console_main, main

__all__ = ['console_main', 'main']
