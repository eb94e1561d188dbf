"""Base motion from momentum conservation.

Base motion from momentum conservation: the rollout on SE(3) (eqs. (2.1)-(2.17)), its
batched Pinocchio maps and compiled loop, exact reach, and slow independent reference
integrators.

May import :mod:`planner.paths`, :mod:`planner.model` and :mod:`planner.core`.
"""
