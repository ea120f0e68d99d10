"""Simulation: the in-process engine and the lockstep step functions the nodes call.

- :mod:`~fes_sim.sim.engine`: a whole run in one process;
- :mod:`~fes_sim.sim.lockstep`: step time, the node cores and the coordinator's core,
  the same step functions as the engine, so the co-simulation equals it bit for bit.

Pure: nothing here imports rclpy.
"""
