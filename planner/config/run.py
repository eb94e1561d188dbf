"""What a run is asked for, beside the problem: the solver's options and the config files read.

A :class:`~planner.problem.problem.PlanningProblem` holds the formulation only (robot, task,
family, objective); how to solve it travels next to it as :class:`RunOptions`, and the config
files a run was built from are recorded in its result document (``config_files``).
:func:`planner.config.assemble.run_from_settings` makes both from a config.

:class:`ConfiguredProblem` is what :func:`planner.load_problem` returns: the problem itself (it
is one, and evaluates, inspects and ``dataclasses.replace``-s as one) with the run its config
asks for beside the formulation, so that :func:`planner.solve_problem` runs the configured
optimizer and records the files without being told again.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from planner.core.errors import TaskError
from planner.optimizers import OPTIMIZERS
from planner.problem.problem import PlanningProblem


@dataclass(frozen=True)
class RunOptions:
    """How to solve a problem: the optimizer, its seed and budgets, the local stages, the cores.

    The result depends on every field but ``workers`` (the same plan for any count).

    Attributes
    ----------
    optimizer : str
        Registered optimizer name (:data:`planner.optimizers.OPTIMIZERS`).
    seed : int
        Seed of the optimizer's ``np.random.Generator``.
    generations : int or None
        Generation budget; None for the optimizer's own (the paper's).
    polish_evaluations : int or None
        Budget of the final L-BFGS-B polish; None for the optimizer's default, 0 for none.
    refine : bool
        Finish an exact-reach plan with the constrained local stage (:mod:`planner.solve.refine`).
    workers : int or None
        Processes evaluating F; None for every core this machine can run
        (:func:`planner.solve.parallel.resolved_workers`).
    """

    optimizer: str = "mspso"
    seed: int = 0
    generations: int | None = None
    polish_evaluations: int | None = None
    refine: bool = True
    workers: int | None = None

    def overridden(self, **changes) -> RunOptions:
        """These options with the given fields replaced; a None value keeps this one's."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})


@dataclass(frozen=True, eq=False)
class ConfiguredProblem(PlanningProblem):
    """A planning problem as a config describes it, with the run the config asks for.

    Attributes
    ----------
    options : RunOptions
        The config's ``[optimizer]`` section (what :func:`planner.solve_problem` runs by
        default); not part of the formulation.
    config_files : tuple of str
        The config files read, resolved, in layering order (the result's ``config_files``).
    """

    options: RunOptions = RunOptions()
    config_files: tuple = ()

    @classmethod
    def of(cls, problem: PlanningProblem, options: RunOptions,
           config_files: tuple) -> ConfiguredProblem:
        """``problem`` with ``options`` and ``config_files`` beside it."""
        fields = {f.name: getattr(problem, f.name) for f in dataclasses.fields(PlanningProblem)}
        return cls(**fields, options=options, config_files=tuple(config_files))


def check_optimizer(name, given: str | None = None) -> str:
    """``name`` if an optimizer is registered under it; a :class:`TaskError` naming the choices.

    ``given``: where the name came from (``--optimizer``, ``[optimizer] name``), for the message.
    The command line, the sweep and :func:`planner.solve.plan.optimize` all check here.
    """
    try:
        if name in OPTIMIZERS:
            return name
        OPTIMIZERS[name]  # a plug-in of that name that failed to load: its PluginError
    except (TypeError, KeyError):  # not hashable: not a name; or unknown
        pass
    where = "" if given is None else f" ({given})"
    raise TaskError(f"unknown optimizer '{name}'{where}; choose one of {', '.join(OPTIMIZERS)}")


def run_of(problem) -> tuple[RunOptions, tuple]:
    """The options and config files a problem was configured with (the defaults and none)."""
    if isinstance(problem, ConfiguredProblem):
        return problem.options, problem.config_files
    return RunOptions(), ()
