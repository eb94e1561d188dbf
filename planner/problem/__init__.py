"""The planning problem as a value: task, limits, objective terms, F.

The planning problem as a value: the task, the joint limits, the objective's terms and the
:class:`~planner.problem.problem.PlanningProblem` that evaluates F for many plans at once.

May import the layers below: collision, dynamics, paths, model, core. Knows no solver.
"""

from planner._compat import forward as _forward

# planner.problem was the module now at planner.problem.problem: its names still resolve here.
__getattr__ = _forward(__name__, "planner.problem.problem")
