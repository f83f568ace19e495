"""The robot: description files, MDH geometry, Pinocchio model, kinematics, dynamics, URDF."""
