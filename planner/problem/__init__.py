"""The planning problem as a value: task, limits, objective terms, F.

The task (:mod:`.task`), the joint limits (:mod:`.limits`), the terms of F (:mod:`.objective`),
the CoM-aware target IK (:mod:`.target_ik`), the gradients of F along the path
(:mod:`.gradients`), and :class:`~planner.problem.problem.PlanningProblem`, which evaluates F for
many plans at once.

May import the layers below: collision, dynamics, paths, model, core. Knows no solver.
"""

from planner._compat import forward as _forward

# planner.problem was the module now at planner.problem.problem: its names still resolve here.
__getattr__ = _forward(__name__, "planner.problem.problem")
