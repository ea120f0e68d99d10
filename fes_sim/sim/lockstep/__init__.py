"""The lockstep co-simulation protocol without ROS: stamps, participant cores, coordinator.

- :mod:`~fes_sim.sim.lockstep.step_time`: step index <-> stamp, the protocol's timeouts;
- :mod:`~fes_sim.sim.lockstep.cores`: the muscle, body, stimulator and recorder cores;
- :mod:`~fes_sim.sim.lockstep.coordinator`: the coordinator's core (permits, phases);
- :mod:`~fes_sim.sim.lockstep.controller`: the example controller's core (what it
  answers, when, its end-of-run report);
- :mod:`~fes_sim.sim.lockstep.run_control`: the coordinator's services, /clock ticks,
  run state and end;
- :mod:`~fes_sim.sim.lockstep.run_report`: what the coordinator tells its user;
- :mod:`~fes_sim.sim.lockstep.recorder_rules`: the recorder's log times, publisher
  match and when its end-of-run count check is due.

The ROS nodes (:mod:`fes_sim.ros.nodes`) are thin shells around the classes here:
they turn messages into the arrays these take and back. The cores call the
engine's own step functions (their coupling's ``muscle_exchange_joints`` and
``body_exchange_joints``, :class:`fes_sim.sim.coupling.protocol.Coupling`: the
engine's two sides, with the 36-joint state of the messages in and out;
:meth:`fes_sim.stimulation.protocols.Schedule.due`) in the engine's order, so a
co-simulated run gives the numbers of :func:`fes_sim.sim.engine.run`, bit for bit.

Protocol (Jacobi coupling of :mod:`fes_sim.sim.engine`; docs/cosimulation.md):

- Every output is stamped with the simulated time t_k = k dt it represents
  and names its sender. At the start of a run (and after each reset) every
  participant publishes its initial output stamped t_0.
- Step k (t_k -> t_k+1) of a participant needs the coordinator's permit
  (>= k + 1) and every input stamped t_k: muscles need the joint state and
  the Stimulation of each lockstep source; the body needs the muscle states
  of every muscle. It then publishes its output stamped t_k+1.
- A lockstep stimulation source may leave out the steps at which it changes
  nothing: its message stamped t_j also says that it has nothing for the
  steps since its previous message (the stimulator, which runs ahead of the
  others, publishes only at changes, every 32 steps and at the end of each
  permit).
- An input stamped t_0 from a source means that source (re)started: what is
  buffered from it is dropped. Per-sender message order is kept by DDS, so
  nothing from before a restart can follow it.
- Outputs depend only on inputs stamped t_k, never on arrival order.
"""
