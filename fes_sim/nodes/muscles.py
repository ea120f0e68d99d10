"""Old import path of :mod:`fes_sim.ros.nodes.muscles`, kept for one release."""

from fes_sim.ros.nodes.muscles import main

if __name__ == '__main__':
    main()
