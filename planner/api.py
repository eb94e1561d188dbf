"""The top-level API: settings -> problem -> plan -> files, the one path the CLI takes too.

>>> import planner
>>> problem = planner.load_problem()                 # the paper's case (configs/paper.toml)
>>> plan = planner.solve_problem(problem, seed=0)    # doctest: +SKIP
>>> plan.write("out")                                # doctest: +SKIP

:func:`load_problem` honours every section of the config (``[robot]``, ``[task]``,
``[objective]``, ``[search]``, ``[rollout]``, ``[optimizer]``) and the standard arm names;
:func:`solve_problem` runs the configured optimizer unless told otherwise.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

from .config import STANDARD_ROBOTS, Settings, SolverSettings, load_settings
from .exceptions import PlannerError, TaskError
from .mount import compose_urdf
from .objective import Weights
from .robot import FreeFlyingRobot, load_robot
from .rollout import Discretization
from .task import Task


def solver_settings(settings: Settings) -> SolverSettings:
    """The :class:`SolverSettings` of a config."""
    opt = settings.optimizer
    return SolverSettings(name=opt.get("name", "mspso"), seed=opt.get("seed", 0),
                          generations=opt.get("generations"),
                          polish_evaluations=opt.get("polish_evaluations"),
                          refine=opt.get("refine", True))


def robot_from_settings(settings: Settings) -> FreeFlyingRobot:
    """Load the configured robot; a standard arm is composed onto the satellite first.

    A composed robot keeps its URDF text (``robot.urdf_text``) so that :meth:`Plan.write` can
    save it beside the result.
    """
    if settings.robot not in STANDARD_ROBOTS:
        return load_robot(settings.robot, settings.ee_frame)
    text = compose_urdf(settings.robot)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{settings.robot}_on_satellite.urdf"
        path.write_text(text)
        robot = load_robot(path, settings.ee_frame)
    return replace(robot, urdf_text=text)


def problem_from_settings(settings: Settings, robot: FreeFlyingRobot | None = None, **task):
    """Build the :class:`~planner.problem.PlanningProblem` a config describes.

    Parameters
    ----------
    settings : Settings
        From :func:`planner.config.load_settings`.
    robot : FreeFlyingRobot, optional
        The already loaded robot of these settings (loading it again is skipped).
    **task
        ``[task]`` keys that replace the config's (e.g. ``target_position=[x, y, z]``);
        giving ``target_position`` drops a configured ``target_joints`` and vice versa.
    """
    from .problem import build_problem

    values = dict(settings.task)
    if "target_position" in task:
        values.pop("target_joints", None)
    if "target_joints" in task:
        values.pop("target_position", None)
    values.update(task)
    robot = robot_from_settings(settings) if robot is None else robot
    try:
        task_value = Task(**values)
    except TypeError as exc:
        raise TaskError(f"incomplete [task]: {exc}") from None
    weights = Weights.from_config(settings.weights)
    try:
        disc = Discretization(**settings.rollout)
    except ValueError as exc:
        raise PlannerError(f"[rollout]: {exc}") from None
    problem = build_problem(robot, task_value, weights, disc, settings.search_bound)
    return replace(problem, solver=solver_settings(settings),
                   config_files=tuple(str(Path(s).resolve()) for s in settings.sources))


def load_problem(config=None, robot=None, **task):
    """The planning problem of a config file layered over the paper's case.

    Parameters
    ----------
    config : path, optional
        TOML file with the keys to change (see README, "Config"); with a standard ``robot`` and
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
        Run the refine stage of exact reach (:mod:`planner.refine`); the config's by default.

    Returns
    -------
    Plan
    """
    from .parallel import default_workers
    from .plan import optimize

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
    (:func:`planner.io.staged_output`): a failure leaves the old output as it was.

    Parameters
    ----------
    plan : Plan
    out_dir : path
        Output folder, created if needed.
    document : dict, optional
        The result document if already built (:func:`planner.report.result_document`).
    write_figures : callable, optional
        ``write_figures([document], folder)``, e.g. :func:`planner.plots.write_figures`.

    Returns
    -------
    Path
        ``OUT_DIR/result.json``.
    """
    from .io import atomic_write_json, atomic_write_text, check_output_dir, staged_output
    from .report import result_document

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
        atomic_write_json(stage / "result.json", doc)
        if write_figures is not None:
            write_figures([doc], stage / "figures")
    return out / "result.json"
