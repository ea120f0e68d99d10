"""Old import path of :mod:`fes_sim.ros.nodes.stimulator`, kept for one release."""

from fes_sim.ros.nodes.stimulator import main

if __name__ == '__main__':
    main()
