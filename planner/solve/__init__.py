"""Solving a problem: the search, the local stages and the worker processes.

The optimizer run and the :class:`~planner.solve.plan.Plan` (:mod:`.plan`), the local stages
(:mod:`.refine`, :mod:`.attitude`, :mod:`.correction`), minimum time (:mod:`.mintime`: TOPP-RA
or the uniform scale), the worker processes that evaluate F (:mod:`.parallel`,
:mod:`.background`), and the observer a run reports its progress to (:mod:`.observer`).

May import :mod:`planner.problem`, :mod:`planner.optimizers` and the layers below. ``python -m
planner.solve`` is the command line (:mod:`planner.cli.solve`).
"""


from planner._compat import forward as _forward

# planner.solve was the module now at planner.cli.solve: its names still resolve here.
__getattr__ = _forward(__name__, "planner.cli.solve")
