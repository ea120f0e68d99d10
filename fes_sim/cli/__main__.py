"""``python -m fes_sim.cli``: the ``fes-sim`` command."""

from fes_sim.cli.main import console_main

console_main()
