"""The top-level API: settings -> problem -> plan -> files, the one path the CLI takes too.

>>> import planner
>>> problem = planner.load_problem()                 # the paper's case (configs/paper.toml)
>>> plan = planner.solve_problem(problem, seed=0)    # doctest: +SKIP
>>> plan.write("out")                                # doctest: +SKIP

:func:`load_problem` honours every section of the config (``[robot]``, ``[task]``,
``[objective]``, ``[search]``, ``[rollout]``, ``[trajectory]``, ``[optimizer]``) and the
standard arm names;
:func:`solve_problem` runs the configured optimizer unless told otherwise.
"""

from __future__ import annotations

from pathlib import Path

from planner.config.assemble import problem_from_settings
from planner.config.files import load_settings


def load_problem(config=None, robot=None, **task):
    """The planning problem of a config file layered over the paper's case.

    Parameters
    ----------
    config : path, optional
        TOML file with the keys to change (docs/config.md); with a standard ``robot`` and
        no config, ``configs/<robot>.toml``.
    robot : str, optional
        A URDF path or a standard arm name (``ur5``, ``panda``).
    **task
        ``[task]`` keys that replace the config's.
    """
    return problem_from_settings(load_settings(config, robot), **task)


def solve_problem(problem, optimizer=None, seed=None, workers=None, generations=None,
                  polish_evaluations=None, callback=None, refine=None, observer=None):
    """Plan: run the optimizer (the configured one by default) and finish the plan.

    The same call the command line makes (:func:`planner.results.pipeline.run_plan`): for the
    same config and seed, ``solve_problem(load_problem(...)).write(out)`` writes the
    ``result.json`` ``python -m planner.solve`` writes.

    Parameters
    ----------
    problem : PlanningProblem
        From :func:`load_problem` (or :func:`problem_from_settings`): its config's
        ``[optimizer]`` section and files come with it; any other problem runs
        :class:`~planner.config.run.RunOptions`' defaults and records no config files.
    optimizer, seed, generations, polish_evaluations : optional
        Override the problem's ``[optimizer]`` settings.
    workers : int, optional
        Worker processes; all cores by default. The result does not depend on it.
    callback : callable, optional
        Receives a :class:`planner.optimizers.GenerationInfo` every generation.
    refine : bool, optional
        Run the refine stage of exact reach (:mod:`planner.solve.refine`); the config's by default.
    observer : Observer, optional
        Told of every stage, generation and polish step (:mod:`planner.solve.observer`), in
        place of ``callback``.

    Returns
    -------
    PlanResult
        The plan, its outcome and its document; ``.write(out)`` saves it.
    """
    from planner.config.run import run_of
    from planner.results.pipeline import run_plan
    from planner.solve.observer import Callbacks

    configured, files = run_of(problem)
    options = configured.overridden(optimizer=optimizer, seed=seed, workers=workers,
                                    generations=generations,
                                    polish_evaluations=polish_evaluations, refine=refine)
    if observer is None and callback is not None:
        observer = Callbacks(generation=callback)
    return run_plan(problem, options, config_files=files, observer=observer)


def write_plan(plan, out_dir, document: dict | None = None, write_figures=None) -> Path:
    """Write ``OUT_DIR/result.json`` (and a composed robot's URDF, the figures) all or nothing.

    The files are built in a staging folder beside ``OUT_DIR`` and moved into place together
    (:func:`planner.core.io.staged_output`): a failure leaves the old output as it was.

    Parameters
    ----------
    plan : PlanResult or Plan
        What :func:`solve_problem` returns, or a bare :class:`planner.solve.plan.Plan` (its
        document is built here, with the config files of its problem, if any).
    out_dir : path
        Output folder, created if needed.
    document : dict, optional
        The result document, if not the plan's own.
    write_figures : callable, optional
        ``write_figures([document], folder)``, e.g. :func:`viz.plots.write_figures`.

    Returns
    -------
    Path
        ``OUT_DIR/result.json``.
    """
    from planner.config.run import run_of
    from planner.results.pipeline import PlanResult, plan_result, write_document

    if not isinstance(plan, PlanResult) and document is None:
        plan = plan_result(plan, run_of(plan.problem)[1])
    doc = plan.document if document is None else document
    return write_document(doc, plan.problem.robot, out_dir, write_figures)
