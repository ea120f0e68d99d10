"""Old import path of :mod:`fes_sim.ros.nodes.controller`, kept for one release."""

from fes_sim.ros.nodes.controller import main

if __name__ == '__main__':
    main()
