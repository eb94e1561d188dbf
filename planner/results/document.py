"""The plan as the pinned ``result.json`` document (a serializer: the planning is done before).

Field names and meanings are an interface other tools read (docs/results.md); add
fields freely, never rename one. The numbers come from the plan's outcome
(:func:`planner.results.outcome.finish`): the state at the end of everything the user executes.
:func:`result_document` is the one place the document is built: the command line, the API and
the sweep all get theirs from it (through :func:`planner.results.pipeline.run_plan`).
"""

from __future__ import annotations

import numpy as np

from planner.core.ranges import resolution_warning
from planner.core.version import package_version
from planner.model.momentum import base_offset
from planner.paths.segment import APPROACH
from planner.problem.objective import TERMS
from planner.results.outcome import (
    REACHED_ORIENTATION_TOLERANCE,
    REACHED_TOLERANCE,
    TRAJECTORY_INTERVALS,
    Outcome,
    finish,
)
from planner.results.schema import SCHEMA_VERSION, ordered
from planner.solve.mintime import minimum_duration
from planner.solve.plan import Plan

#: Fields that change from run to run of the same seed (everything else is reproducible).
TIMING_FIELDS = ("wall_time_s", "workers")

__all__ = ["TIMING_FIELDS", "TRAJECTORY_INTERVALS", "result_document", "plan_warnings"]


def _list(a):
    return np.asarray(a, dtype=float).tolist()


def _search(plan: Plan) -> dict:
    opt = plan.optimization
    refine_evals = 0 if plan.refinement is None else plan.refinement.evaluations
    return {
        "evaluations": 1 if opt is None else int(opt.evaluations) + refine_evals,
        "generations": 0 if opt is None else int(opt.generations),
        "status": "evaluated" if opt is None else opt.status,
        "wall_time_s": float(plan.wall_time_s),
        "history": [] if opt is None else _list(opt.history),
        "swarm_names": [] if opt is None else list(opt.swarm_names),
        "polish": None if opt is None or opt.polish is None else {
            "evaluations": int(opt.polish.evaluations),
            "iterations": int(opt.polish.iterations),
            "start_fitness": float(opt.polish.start_fun),
            "fitness": float(opt.polish.fun),
            "status": opt.polish.status,
            "message": opt.polish.message,
        },
        "interrupted": bool(plan.interrupted),
        "refine": None if plan.refinement is None else {
            "start_fitness": float(opt.fun if plan.refinement.start_fitness is None
                                   else plan.refinement.start_fitness),
            "fitness": plan.refinement.fitness,
            "evaluations": plan.refinement.evaluations, "start": plan.refinement.start},
        "branches": None if plan.branches is None else plan.branches.as_dict(),
    }


def _trajectory(samples: dict) -> dict:
    keys = ("t", "joints", "joint_rates", "joint_accelerations", "base_position",
            "base_quaternion_wxyz", "ee_position", "com_position")
    out = {k: _list(samples[k]) for k in keys}
    out["segment"] = [int(k) for k in samples["segment"]]
    return out


def plan_warnings(plan: Plan, outcome: Outcome | None = None) -> list:
    """The warnings a user must see about a plan (each one line).

    ``outcome``: the plan's :func:`~planner.results.outcome.finish`, if the caller has it.
    """
    out, problem = finish(plan) if outcome is None else outcome, plan.problem
    warnings = []
    if not out.reached and out.ee_orientation_error is None:
        warnings.append(f"the end effector ends {out.ee_miss * 1e3:.3g} mm from the target "
                        f"(more than {REACHED_TOLERANCE * 1e3:g} mm): not reached")
    elif not out.reached:
        warnings.append(
            f"the end effector ends {out.ee_miss * 1e3:.3g} mm and "
            f"{out.ee_orientation_error_deg:.3g} deg from the target pose (more than "
            f"{REACHED_TOLERANCE * 1e3:g} mm or {np.degrees(REACHED_ORIENTATION_TOLERANCE):.3g}"
            " deg): not reached")
    if out.collision_free is False:
        c = out.collision
        warnings.append(f"the plan collides: {c.pair[0]} and {c.pair[1]} are "
                        f"{-c.min_distance * 1e3:.3g} mm inside each other at t = {c.t:.2f} s")
    if out.clearance_kept is False and out.collision_free:  # a contact: the line above says it
        warnings.append(clearance_warning(out.collision))
    if out.collision is None and problem.collision_unchecked is not None:
        warnings.append(f"collision was not checked: {problem.collision_unchecked}")
    limits = out.limits.warning(problem.robot.joint_names)
    if limits is not None:
        warnings.append(limits)
    tol = problem.attitude_tolerance_deg
    if tol is not None and out.attitude_deg > tol:
        warnings.append(f"the final attitude changes {out.attitude_deg:.3g} deg, more than "
                        f"attitude_tolerance_deg = {tol:g}: the least found")
    bound = problem.peak_attitude_deg
    if bound is not None:
        reported = out.base_peak()  # the densely maximized peak result.json reports
        peak, t = reported["attitude_deg"], reported["attitude_t"]
        if peak > bound:
            warnings.append(f"peak attitude {peak:.4g} deg at t = {t:.2f} s, more than "
                            f"peak_attitude_deg = {bound:g}: the bound is not kept")
    shape = plan.x[:problem.shape_dimension]
    m = problem.shape_dimension
    lower, upper = problem.box_lower[:m], problem.box_upper[:m]
    centre, half = 0.5 * (upper + lower), 0.5 * (upper - lower)
    outside = float(np.max(np.abs(shape - centre) / half))  # the paper's: |x| / bound
    if outside > 1.0:
        warnings.append(
            f"coefficients reach {outside:.3g} times the search bound ({problem.search_bound} "
            "rad normalized); the rollout resolution is validated inside the search box only")
    return warnings


def clearance_warning(check) -> str:
    """The one line of a plan that does not keep its clearance: the pair, distance, time."""
    worst = check.below[0]
    why = ("[task] clearance" if worst.threshold >= check.clearance
           else "their start distance, closer than [task] clearance")
    return (f"clearance {check.clearance * 1e3:g} mm not kept: {worst.pair[0]} and "
            f"{worst.pair[1]} come {worst.distance * 1e3:.2f} mm apart at t = {worst.t:.3f} s "
            f"(to keep: {worst.threshold * 1e3:.2f} mm, {why})")


def _executed(out, ee_end, problem_orientation=None) -> dict:
    """The executed motion: the end effector against the target, the collision check, segments."""
    return {
        "ee_target": _list(out.target),
        "ee_final": _list(ee_end),
        "ee_final_error": _list(np.asarray(out.first_motion["ee_final"]) - out.target),
        "ee_corrected": None if out.correction and "failed" in out.correction
        else _list(ee_end),
        "ee_error": _list(ee_end - out.target),
        "ee_miss": out.ee_miss,
        "ee_target_orientation_wxyz": None if out.ee_orientation_error is None
        else _list(problem_orientation),
        "ee_orientation_error_deg": out.ee_orientation_error_deg,
        "ik_branches": out.ik_branches,
        "correction": out.correction,
        "approach": out.approach,
        "collision": None if out.collision is None else out.collision.as_dict(),
        "collision_free": out.collision_free,
        "collision_checked": out.collision is not None,
        "clearance_kept": out.clearance_kept,
        "segments": [_segment(s) for s in out.segments],
    }


def _segment(seg) -> dict:
    """One entry of ``segments``; ``retiming`` only when the segment runs on a time law."""
    entry = {"kind": seg.kind, "start_time": seg.start_time, "duration": seg.duration,
             "joint_initial": _list(seg.trajectory.theta_initial),
             "joint_final": _list(seg.theta_final),
             "coefficients_normalized": _list(seg.shape)}
    if seg.retiming is not None:
        entry["retiming"] = seg.retiming.as_dict()
    if seg.kind == APPROACH:  # its own family (planner.solve.approach), not the plan's
        entry["trajectory_family"] = seg.trajectory.describe()
    return entry


def _retiming(plan: Plan, out) -> dict | None:
    """The ``retiming`` field: what the time-optimal law gained (None without one)."""
    if plan.retiming is None:
        return None
    problem, seg = plan.problem, out.segments[0]
    uniform = minimum_duration(problem.trajectory, seg.shape, problem.task.rate_limit,
                               problem.task.acceleration_limit, seg.theta_final)
    return {"method": "toppra", "duration": seg.duration, "uniform_duration": uniform,
            "nominal_duration": problem.task.duration, "intervals": plan.retiming.intervals}


def result_document(plan: Plan, outcome: Outcome | None = None, *, workers: int | None = None,
                    config_files=(), searched=None) -> dict:
    """Build the ``result.json`` dictionary of a plan, its fields in the schema's order.

    Parameters
    ----------
    plan : Plan
    outcome : Outcome, optional
        The plan's :func:`~planner.results.outcome.finish`, if the caller has it.
    workers : int, optional
        The processes the search ran on (``workers``; left out if None).
    config_files : sequence of str
        The config files the run was built from (``config_files``).
    searched : PlanningProblem, optional
        The problem the search ran on (before a minimum-time retiming): its rollout resolution
        is checked (:func:`planner.core.ranges.resolution_warning`, one more warning if it
        is too coarse). None: not checked.
    """
    problem = plan.problem
    robot, task, traj = problem.robot, problem.task, problem.trajectory
    out = finish(plan) if outcome is None else outcome
    samples = out.samples
    theta_d = out.segments[0].theta_final
    ee_end = samples["ee_position"][-1] if out.ee_final is None else out.ee_final
    doc = {
        "schema_version": SCHEMA_VERSION,
        "ffplanner": package_version(),
        "robot": str(robot.urdf_path),
        "ee_frame": robot.ee_frame,
        "optimizer": plan.optimizer,
        "seed": plan.seed,
        "duration": out.segments[0].duration,
        "reach": task.reach if task.target_position is not None else "joints",
        "reached": out.reached,
        "joint_names": list(robot.joint_names),
        "joint_lower": _list(robot.lower),
        "joint_upper": _list(robot.upper),
        "joint_initial": _list(traj.theta_initial),
        "joint_final": _list(theta_d),
        "joint_end": _list(samples["joints"][-1]),
        "coefficients": _list(plan.coefficients),
        "coefficients_normalized": _list(plan.x[:problem.shape_dimension]),
        "trajectory_family": traj.describe(),
        "decision": _list(plan.x),
        "fitness": out.fitness,
        "terms": dict(out.terms),
        "weights": problem.weights.as_dict(),
        "term_units": {name: TERMS[name].unit for name in out.terms},
        "base_initial": {"position": _list(task.base_position),
                         "quaternion_wxyz": _list(task.base_quaternion_wxyz)},
        "base_final": dict(out.base_final),
        "base_desired": {"position": _list(task.desired_base_position),
                         "quaternion_wxyz": _list(task.desired_base_quaternion_wxyz)},
        "base_error": {"position": _list(out.position_error),
                       "quaternion": _list(out.quaternion_error),
                       "attitude_deg": out.attitude_deg},
        "base_peak": out.base_peak(),
        "first_motion": out.first_motion,
        "ik_residual": None if problem.ik is None else problem.ik.residual,
        "target_ik": None if task.target_joints is not None else task.target_ik,
        "base_offset": base_offset(robot, task, theta_d),
        "momentum": {"linear": _list(problem.momentum[:3]),
                     "angular": _list(problem.momentum[3:])},
        "rate_limit": _list(task.rate_limit),
        "acceleration_limit": _list(task.acceleration_limit),
        "limits": out.limits.as_dict(),
        "clearance": task.clearance,
        "environment": [body.as_dict() for body in task.environment],
        "search_bound": problem.search_bound,
        "attitude_tolerance_deg": problem.attitude_tolerance_deg,
        "peak_attitude_deg": problem.peak_attitude_deg,
        "minimum_time": problem.minimum_time is not None,
        "retiming": _retiming(plan, out),
        "rollout": {"steps": problem.discretization.steps,
                    "order": problem.discretization.order,
                    "nodes": problem.discretization.nodes},
    }
    doc.update(_executed(out, ee_end, task.target_orientation_wxyz))
    doc.update(_search(plan))
    if workers is not None:
        doc["workers"] = workers
    doc["warnings"] = plan_warnings(plan, out)
    flagged = None if searched is None else resolution_warning(searched, plan.x,
                                                                 plan.theta_final)
    if flagged is not None:
        doc["warnings"].append(flagged)
    doc["config_files"] = list(config_files)
    doc["trajectory"] = _trajectory(samples)
    return ordered(doc)
