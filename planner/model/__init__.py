"""The robot: its model, kinematics, inverse kinematics and momentum.

A URDF on a free-flyer root (:mod:`.robot`, checked by :mod:`.validation`), the collision pairs
its SRDF disables (:mod:`.srdf`), the standard arms and
their mount (:mod:`.arms`, :mod:`.mount`), the chain as flat arrays (:mod:`.chain`), forward
kinematics with Jacobians and the end-effector residual (:mod:`.kinematics`, compiled in
:mod:`.kinematics_kernel`), inverse kinematics (:mod:`.ik`), momentum (:mod:`.momentum`) and the
base/arm coupling (:mod:`.coupling`).

May import :mod:`planner.core` only.
"""
