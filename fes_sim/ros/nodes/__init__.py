"""The ROS 2 nodes of the co-simulation, one per module, each runnable alone.

coordinator, stimulator, muscles, body, controller (example PID) and, when
fes_sim.recording exists, recorder. See docs/cosimulation.md.
"""
