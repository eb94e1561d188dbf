"""The robot: its model, kinematics, inverse kinematics and momentum.

The robot: a URDF on a free-flyer root (Pinocchio), the standard arms and their mount,
forward kinematics with Jacobians, inverse kinematics, momentum and the base/arm coupling.

May import :mod:`planner.core` only.
"""
