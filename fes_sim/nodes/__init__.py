"""Old import path of :mod:`fes_sim.ros.nodes`, kept for one release.

``python -m fes_sim.nodes.NAME`` still starts node NAME (and so do the module
names recorded by older runs).
"""
