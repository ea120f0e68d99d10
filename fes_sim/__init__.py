"""fes_sim: human motion under Functional Electrical Stimulation, for ROS 2 Jazzy."""

__version__ = '0.1.0'
