"""Base motion from momentum conservation.

The rollout on SE(3) (eqs. (2.1)-(2.17), :mod:`.rollout`), its batched Pinocchio maps
(:mod:`.grouped`) and compiled loop (:mod:`.rollout_kernel`), exact reach (:mod:`.reach`), and
slow independent reference integrators (:mod:`.reference`).

May import :mod:`planner.paths`, :mod:`planner.model` and :mod:`planner.core`.
"""
