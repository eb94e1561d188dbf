"""The top-level API: settings -> problem -> plan -> files, the one path the CLI takes too.

>>> import planner
>>> problem = planner.load_problem()                 # the paper's case, the default method
>>> plan = planner.solve_problem(problem, seed=0)    # doctest: +SKIP
>>> plan.write("out")                                # doctest: +SKIP

:func:`load_problem` honours every section of the config (``[robot]``, ``[task]``,
``[objective]``, ``[search]``, ``[rollout]``, ``[trajectory]``, ``[optimizer]``) and the
standard arm names, and takes any of them as overrides checked as the TOML's
(``load_problem(objective={"K_q": 0.004})``);
:func:`solve_problem` runs the configured optimizer unless told otherwise.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.config.assemble import problem_from_settings
from planner.config.files import SCHEMA, load_settings, sections_of
from planner.core.errors import ConfigError

if TYPE_CHECKING:  # the types of the hints only: importing planner.api stays light
    from planner.config.run import ConfiguredProblem
    from planner.optimizers import GenerationInfo
    from planner.problem.problem import PlanningProblem
    from planner.results.pipeline import PlanResult
    from planner.solve.observer import Observer
    from planner.solve.plan import Plan

__all__ = ["load_problem", "problem_from_settings", "solve_problem", "write_plan"]

#: What the overrides of :func:`load_problem` are called in messages (the TOML's file name).
OVERRIDES = "load_problem()"


def _plain(value: Any) -> Any:
    """``value`` as TOML would give it: tuples and arrays as lists, numpy scalars as numbers."""
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def load_problem(config: str | os.PathLike | None = None,
                 robot: str | os.PathLike | Mapping[str, Any] | None = None, *,
                 objective: Mapping[str, Any] | None = None,
                 search: Mapping[str, Any] | None = None,
                 rollout: Mapping[str, Any] | None = None,
                 trajectory: Mapping[str, Any] | None = None,
                 optimizer: Mapping[str, Any] | None = None,
                 **task: Any) -> ConfiguredProblem:
    """The planning problem of a config file layered over the paper's case, then the overrides.

    Without a config, the default method (``configs/default.toml``) over the paper's case, as
    ``python -m planner.solve`` plans it; ``load_problem(planner.config.files.PAPER_CONFIG)`` is
    the paper's own method.

    Every override is a config section as a dict, layered over the files as one more TOML file
    and checked as one (:func:`planner.config.files.load_settings`): a wrong section, key or
    value is a :class:`~planner.core.errors.ConfigError` naming it, from ``load_problem()``.
    ``load_problem(objective={"K_q": 0.004}, search={"bound": 4.0}, target_ik="nearest")``.

    Parameters
    ----------
    config : path, optional
        TOML file with the keys to change (docs/config.md); with a standard ``robot`` and
        no config, ``configs/<robot>.toml``.
    robot : str, path or dict, optional
        A URDF path or a standard arm name (``ur5``, ``panda``); or the ``[robot]`` section's
        keys (``{"urdf": ..., "ee_frame": ...}``; a relative ``urdf`` is from the working folder).
    objective, search, rollout, trajectory, optimizer : dict, optional
        Keys of the ``[objective]``, ``[search]``, ``[rollout]``, ``[trajectory]`` and
        ``[optimizer]`` sections that replace the config's.
    **task
        ``[task]`` keys that replace the config's (``target_position`` drops a configured
        ``target_joints`` and vice versa); arrays and tuples are taken as lists.

    Returns
    -------
    ConfiguredProblem
        The problem, with the config's ``[optimizer]`` run and files beside it
        (:class:`planner.config.run.ConfiguredProblem`).
    """
    for key in task:
        home = [] if key in SCHEMA["task"] else sections_of(key)
        if home:
            raise ConfigError(f"{OVERRIDES}: '{key}' is a key of [{home[0]}], not [task]: "
                              f"pass {home[0]}={{'{key}': ...}}")
    sections = {"robot": robot if isinstance(robot, Mapping) else None, "task": task or None,
                "objective": objective, "search": search, "rollout": rollout,
                "trajectory": trajectory, "optimizer": optimizer}
    overrides = {name: _plain(dict(values)) for name, values in sections.items()
                 if values is not None}
    robot_arg = None if isinstance(robot, Mapping) or robot is None else os.fspath(robot)
    return problem_from_settings(load_settings(config, robot_arg, overrides, OVERRIDES))


def solve_problem(problem: PlanningProblem, optimizer: str | None = None,
                  seed: int | None = None, workers: int | None = None,
                  generations: int | None = None, polish_evaluations: int | None = None,
                  callback: Callable[[GenerationInfo], Any] | None = None,
                  refine: bool | None = None, observer: Observer | None = None) -> PlanResult:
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


def write_plan(plan: PlanResult | Plan, out_dir: str | os.PathLike, document: dict | None = None,
               write_figures: Callable[[list, Path], Any] | None = None) -> Path:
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
