"""A rider on a crank: pelvis on a seat, feet on the pedals, ankles held; one degree of freedom.

- :mod:`~fes_sim.body.cycling.config`: the ride's scenario keys and conventions;
- :mod:`~fes_sim.body.cycling.legs`: each leg's closed-form kinematics and compiled
  planar dynamics, parameters read from the Pinocchio model;
- :mod:`~fes_sim.body.cycling.crank`: the crank's equation and :class:`Rider`;
- :mod:`~fes_sim.body.cycling.load`: ergometer, trike, isokinetic motor.

Pure numerics: nothing here imports rclpy.
"""
