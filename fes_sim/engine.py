"""Old import path of :mod:`fes_sim.sim.engine`, kept for one release.

``from fes_sim import engine`` gives the very module :mod:`fes_sim.sim.engine`.
"""

import sys

from fes_sim.sim import engine

sys.modules[__name__] = engine
