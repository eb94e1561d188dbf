"""The robot: its model, kinematics, inverse kinematics and momentum.

The robot: a URDF on a free-flyer root (Pinocchio), the standard arms and their mount, the
chain as flat arrays (``chain``), forward kinematics with Jacobians and the end-effector
residual (``kinematics``, its compiled loop ``kinematics_kernel``), inverse kinematics (``ik``),
momentum and the base/arm coupling.

May import :mod:`planner.core` only.
"""
