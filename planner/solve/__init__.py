"""Solving a problem: the search, the local stages and the worker processes.

Solving a problem: the optimizer run, the local stages (refine, attitude first, correction),
minimum time, the worker processes that evaluate F, and the observer a run reports its progress
to.

May import :mod:`planner.problem`, :mod:`planner.optimizers` and the layers below. ``python -m
planner.solve`` is the command line (:mod:`planner.cli.solve`).
"""


from planner._compat import forward as _forward

# planner.solve was the module now at planner.cli.solve: its names still resolve here.
__getattr__ = _forward(__name__, "planner.cli.solve")
