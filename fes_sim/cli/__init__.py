"""The command line: ``fes-sim`` (:mod:`~fes_sim.cli.main`), one module per command.

- :mod:`~fes_sim.cli.main`: the table of the commands, the parser, the dispatch;
- one module per command (``demo``, ``simulate``, ``scan``, ``sweep``, ``run``,
  ``params``, ``info``, ``plot``, ``export``, ``play``, ``urdf``, ``calibrate``,
  ``identify``, ``validate``): its arguments and what it runs;
- :mod:`~fes_sim.cli.figures`: the figures (matplotlib);
- :mod:`~fes_sim.cli.common`: the checks several commands share;
- :mod:`~fes_sim.exit_codes`: the exit codes and the wrapper that maps errors to them.
"""

from fes_sim.cli.main import console_main, main

__all__ = ['console_main', 'main']
