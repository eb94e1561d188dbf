"""Settings -> problem and run options, in one place: robot, task, trajectory family, objective.

:func:`build_problem` assembles a :class:`~planner.problem.problem.PlanningProblem` from typed
parts (checking the task against the robot and solving the IK for the paper's Theta_d);
:func:`run_from_settings` reads every section of a config (:class:`planner.config.files.Settings`)
into those parts and the :class:`~planner.config.run.RunOptions` beside them. The CLI, the sweep
and :func:`planner.load_problem` all go through here.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import replace
from pathlib import Path

from planner.config.files import STANDARD_ROBOTS
from planner.config.run import ConfiguredProblem, RunOptions
from planner.config.settings import Settings, SolverSettings
from planner.core.errors import TaskError
from planner.core.lie import rotation_to_quaternion_wxyz
from planner.dynamics.rollout import Discretization
from planner.model.ik import solve_ik
from planner.model.mount import compose_urdf, composed_urdf_name
from planner.model.robot import FreeFlyingRobot, load_robot
from planner.paths.family import build_family
from planner.problem.objective import Weights
from planner.problem.problem import (
    DEFAULT_SEARCH_BOUND,
    PlanningProblem,
    check_momentum_task,
    drift_final_pose,
    resolve_drift,
)
from planner.problem.target_ik import solve_ik_min_base_offset
from planner.problem.task import Task


def build_problem(robot: FreeFlyingRobot, task: Task, weights: Weights = Weights(),
                  discretization: Discretization = Discretization(),
                  search_bound: float = DEFAULT_SEARCH_BOUND,
                  trajectory: str = "paper", trajectory_options=None) -> PlanningProblem:
    """Check the task against the robot, solve the IK for Theta_d and assemble the problem.

    Parameters
    ----------
    trajectory : str
        Registered trajectory family (:data:`planner.paths.family.FAMILIES`).
    trajectory_options : mapping, optional
        That family's options (``[trajectory]`` keys besides ``kind``).

    Raises
    ------
    TaskError
        If joint data do not fit the robot; :class:`UnreachableTargetError` if the target
        position cannot be reached (a reachable position whose orientation no IK start attains
        is planned as closely as it goes, and flagged).
    """
    task.check_robot(robot)
    task = task.with_robot_limits(robot)  # per-joint arrays from here on
    task = resolve_drift(robot, task)  # desired_base = "drift": the desired pose, now known
    if task.target_joints is not None:
        ik, theta_final = None, task.target_joints
    else:
        # the base where it is expected at t_f: the initial pose, or where momentum drifts it
        rot, pos = drift_final_pose(robot, task) if task.moving else (None, task.base_position)
        ik = solve_ik(robot, task.reach_position, pos,
                      task.base_quaternion_wxyz if rot is None
                      else rotation_to_quaternion_wxyz(rot), task.joint_initial,
                      target_orientation_wxyz=task.target_orientation_wxyz)
        if task.target_ik == "min_base_offset":
            ik = solve_ik_min_base_offset(robot, task, ik)
        theta_final = ik.joints
    family = build_family(trajectory, task.joint_initial, theta_final, robot.lower, robot.upper,
                          task.duration, trajectory_options)
    return PlanningProblem(robot=robot, task=task, ik=ik, trajectory=family,
                           weights=weights, discretization=discretization,
                           search_bound=search_bound)


def solver_settings(settings: Settings) -> SolverSettings:
    """The :class:`SolverSettings` of a config (its ``[optimizer]`` section)."""
    return settings.optimizer


def run_options(settings: Settings) -> RunOptions:
    """The :class:`RunOptions` a config asks for (its ``[optimizer]`` section; every core)."""
    opt = settings.optimizer
    return RunOptions(optimizer=opt.name, seed=opt.seed, generations=opt.generations,
                      polish_evaluations=opt.polish_evaluations, refine=opt.refine)


def config_files(settings: Settings) -> tuple:
    """The config files the settings were read from, resolved, in layering order."""
    return tuple(str(Path(s).resolve()) for s in settings.sources)


def robot_from_settings(settings: Settings) -> FreeFlyingRobot:
    """Load the configured robot; a standard arm is composed onto the satellite first.

    A composed robot keeps its URDF text (``robot.urdf_text``) so that
    :meth:`planner.results.pipeline.PlanResult.write` can save it beside the result.
    """
    if settings.robot not in STANDARD_ROBOTS:
        return load_robot(settings.robot, settings.ee_frame, settings.srdf)
    text = compose_urdf(settings.robot)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / composed_urdf_name(settings.robot)
        path.write_text(text)
        robot = load_robot(path, settings.ee_frame, settings.srdf)
    return replace(robot, urdf_text=text)


def run_from_settings(settings: Settings, robot: FreeFlyingRobot | None = None, **task):
    """The problem a config describes, the run options it asks for, and its files.

    Parameters
    ----------
    settings : Settings
        From :func:`planner.config.files.load_settings`.
    robot : FreeFlyingRobot, optional
        The already loaded robot of these settings (loading it again is skipped).
    **task
        ``[task]`` keys that replace the config's (e.g. ``target_position=[x, y, z]``);
        giving ``target_position`` drops a configured ``target_joints`` and vice versa.

    Returns
    -------
    problem : PlanningProblem
        The formulation alone (no solver settings, no file names).
    options : RunOptions
    config_files : tuple of str
        Resolved paths, in layering order.
    """
    robot = robot_from_settings(settings) if robot is None else robot
    task_value = _task_with(settings.task, task)
    check_momentum_task(task_value, settings.minimum_time, settings.rollout)
    problem = build_problem(robot, task_value, settings.weights, settings.rollout,
                            settings.search_bound, trajectory=settings.trajectory.kind,
                            trajectory_options=settings.trajectory.as_dict())
    problem = replace(problem, attitude_tolerance_deg=settings.attitude_tolerance_deg,
                      peak_attitude_deg=settings.peak_attitude_deg,
                      minimum_time=settings.minimum_time)
    return problem, run_options(settings), config_files(settings)


def problem_from_settings(settings: Settings, robot: FreeFlyingRobot | None = None,
                          **task) -> ConfiguredProblem:
    """The problem a config describes, with the run it asks for beside it.

    What :func:`run_from_settings` gives, as one :class:`~planner.config.run.ConfiguredProblem`
    (a problem that :func:`planner.solve_problem` solves as the config says); the parameters
    are :func:`run_from_settings`'s.
    """
    return ConfiguredProblem.of(*run_from_settings(settings, robot, **task))


def _task_with(task: Task, changes: dict) -> Task:
    """``task`` with some ``[task]`` keys replaced; a target replaces the other kind of target.

    A new ``target_position`` keeps a configured ``target_orientation_wxyz`` (the pose moves);
    ``target_joints`` drops it.
    """
    if not changes:
        return task
    changes = dict(changes)
    if changes.get("target_joints") is not None:  # a joint target: no pose
        changes.setdefault("target_orientation_wxyz", None)
    if "target_position" in changes:
        changes.setdefault("target_joints", None)
    if "target_joints" in changes:
        changes.setdefault("target_position", None)
    try:
        return dataclasses.replace(task, **changes)
    except TypeError as exc:
        raise TaskError(f"unknown [task] key: {exc}") from None
