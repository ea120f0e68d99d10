"""Old import path of :mod:`fes_sim.ros.nodes.body`, kept for one release."""

from fes_sim.ros.nodes.body import main, NODE_CLASS  # noqa: F401 (single process)

if __name__ == '__main__':
    main()
