"""The ROS 2 layer: everything that imports rclpy, and the launch of a co-simulated run.

- :mod:`~fes_sim.ros.common`: topics, QoS, parameters, CDR readers, spinning, the
  participant base class of the lockstep nodes;
- :mod:`~fes_sim.ros.dds`: DDS defaults (localhost);
- :mod:`~fes_sim.ros.run_plan`: the nodes of a run and their parameters (no rclpy);
- :mod:`~fes_sim.ros.launcher`: ``fes-sim run`` (processes or one process);
- :mod:`~fes_sim.ros.player`: ``fes-sim play``;
- :mod:`~fes_sim.ros.nodes`: one module per node.
"""
