"""The ROS 2 layer: everything that imports rclpy, and the launch of a co-simulated run.

- :mod:`~fes_sim.ros.topics`, :mod:`~fes_sim.ros.qos`: topic names, message fields, QoS;
- :mod:`~fes_sim.ros.node_parameters`: every node's parameters, one table each (no rclpy);
- :mod:`~fes_sim.ros.params`: parameters declared with descriptors, a table at once;
- :mod:`~fes_sim.ros.fast_io`: messages as preallocated CDR bytes, verified at start-up;
- :mod:`~fes_sim.ros.process`: a node process (spin, signals, clean-up, exit);
- :mod:`~fes_sim.ros.native_exit`: the exit of a clean-up that hung, without the GIL;
- :mod:`~fes_sim.ros.participant`: the base class of the lockstep nodes;
- :mod:`~fes_sim.ros.recorded_topics`: the recorder's topics and its subscriptions to them;
- :mod:`~fes_sim.ros.coordinator_io`: the coordinator's services, run-state output, waits;
- :mod:`~fes_sim.ros.dds`: DDS defaults (localhost);
- :mod:`~fes_sim.ros.run_plan`: the nodes of a run and their parameters, a re-run's too
  (no rclpy);
- :mod:`~fes_sim.ros.launcher`: ``fes-sim run``: plan, start, check the recording;
- :mod:`~fes_sim.ros.supervise`: every node its own process, watched (no rclpy);
- :mod:`~fes_sim.ros.single_process`: every node in one process, on one executor;
- :mod:`~fes_sim.ros.player`: ``fes-sim play``;
- :mod:`~fes_sim.ros.nodes`: one module per node.
"""
