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
                  polish_evaluations=None, callback=None, refine=None):
    """Plan: run the optimizer (the configured one by default) and finish the plan.

    Parameters
    ----------
    problem : PlanningProblem
    optimizer, seed, generations, polish_evaluations : optional
        Override the problem's ``[optimizer]`` settings.
    workers : int, optional
        Worker processes; all cores by default. The result does not depend on it.
    callback : callable, optional
        Receives a :class:`planner.optimizers.GenerationInfo` every generation.
    refine : bool, optional
        Run the refine stage of exact reach (:mod:`planner.solve.refine`); the config's by default.

    Returns
    -------
    Plan
    """
    from planner.solve.parallel import default_workers
    from planner.solve.plan import optimize

    cfg = problem.solver
    return optimize(problem, cfg.name if optimizer is None else optimizer,
                    cfg.seed if seed is None else seed,
                    cfg.generations if generations is None else generations,
                    default_workers() if workers is None else workers, callback,
                    cfg.polish_evaluations if polish_evaluations is None
                    else polish_evaluations, cfg.refine if refine is None else refine)


def write_plan(plan, out_dir, document: dict | None = None, write_figures=None) -> Path:
    """Write ``OUT_DIR/result.json`` (and a composed robot's URDF, the figures) all or nothing.

    The files are built in a staging folder beside ``OUT_DIR`` and moved into place together
    (:func:`planner.core.io.staged_output`): a failure leaves the old output as it was.

    Parameters
    ----------
    plan : Plan
    out_dir : path
        Output folder, created if needed.
    document : dict, optional
        The result document if already built (:func:`planner.results.document.result_document`).
    write_figures : callable, optional
        ``write_figures([document], folder)``, e.g. :func:`viz.plots.write_figures`.

    Returns
    -------
    Path
        ``OUT_DIR/result.json``.
    """
    from planner.core.io import (
        atomic_write_json,
        atomic_write_text,
        check_output_dir,
        staged_output,
    )
    from planner.results.document import result_document
    from planner.results.schema import ordered

    doc = result_document(plan) if document is None else document
    out = Path(out_dir)
    robot = plan.problem.robot
    urdf_name = Path(robot.urdf_path).name
    names = ["result.json"] + ([urdf_name] if robot.urdf_text is not None else []) + (
        ["figures/"] if write_figures is not None else [])
    check_output_dir(out, names)
    doc["config_files"] = list(plan.problem.config_files)
    with staged_output(out) as stage:
        if robot.urdf_text is not None:
            atomic_write_text(stage / urdf_name, robot.urdf_text)
            doc["robot"] = str((out / urdf_name).resolve())
        atomic_write_json(stage / "result.json", ordered(doc))
        if write_figures is not None:
            write_figures([doc], stage / "figures")
    return out / "result.json"
