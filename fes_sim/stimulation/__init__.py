"""Stimulation: the protocols a scenario names, the safety guard, the example PID controller.

- :mod:`~fes_sim.stimulation.protocols`: stimulation schedules and settings;
- :mod:`~fes_sim.stimulation.guard`: the limits every stimulation message is checked against;
- :mod:`~fes_sim.stimulation.pid`: the PID controller behind the ``pid_controller`` node.

Pure numerics: nothing here imports rclpy.
"""
