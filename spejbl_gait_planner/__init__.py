"""Optimal cyclic walking gaits for the SPEJBL 3D biped (Newton-Euler dynamics, SQP).

The core (model, kinematics, dynamics, splines, gait, constraints, optimiser) imports no
rclpy; the ROS node and the recorder are thin adapters over it.
"""

__version__ = "0.1.0"
