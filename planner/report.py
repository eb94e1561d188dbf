"""The plan as the pinned ``result.json`` document.

Field names and meanings are an interface other tools read (see README, "result.json"); add
fields freely, never rename one.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .correction import correct_end_effector
from .exceptions import TaskError, UnreachableTargetError
from .lie import rotation_to_quaternion_wxyz
from .plan import Plan
from .rollout import Discretization, rollout
from .task import base_offset

#: Number of intervals of the sampled trajectory in result.json.
TRAJECTORY_INTERVALS = 200
#: Fields that change from run to run of the same seed (everything else is reproducible).
TIMING_FIELDS = ("wall_time_s", "workers")


def _list(a):
    return np.asarray(a, dtype=float).tolist()


def sample_trajectory(plan: Plan, intervals: int = TRAJECTORY_INTERVALS) -> dict:
    """Joint and base states at ``intervals + 1`` uniform times from 0 to t_f."""
    problem = plan.problem
    robot, task = problem.robot, problem.task
    fine = Discretization(steps=intervals, order=problem.discretization.order)
    motion = rollout(robot, problem.trajectory, plan.x[None], problem.initial_rotation,
                     task.base_position, fine, record=True)
    t = motion.times
    theta, rate, acc = (a[0] for a in problem.trajectory.evaluate(plan.x, t, derivatives=2))
    quat = rotation_to_quaternion_wxyz(motion.rotation[0])
    pos = motion.position[0]
    data = robot.model.createData()
    ee, com = [], []
    for k in range(t.size):
        q = robot.configuration(pos[k], quat[k], theta[k])
        ee.append(robot.ee_position(q, data))
        com.append(pin.centerOfMass(robot.model, data, q).copy())
    return {"t": _list(t), "joints": _list(theta), "joint_rates": _list(rate),
            "joint_accelerations": _list(acc), "base_position": _list(pos),
            "base_quaternion_wxyz": _list(quat), "ee_position": _list(ee),
            "com_position": _list(com)}


def result_document(plan: Plan, on_correction=None) -> dict:
    """Build the ``result.json`` dictionary of a plan.

    ``on_correction(iteration, miss)`` follows the end-effector correction (progress).
    """
    problem = plan.problem
    robot, task, traj = problem.robot, problem.task, problem.trajectory
    ev = problem.evaluate(plan.x[None])
    rot, pos = ev.base_rotation[0], ev.base_position[0]
    quat = rotation_to_quaternion_wxyz(rot)
    ee_final = robot.ee_position(robot.configuration(pos, quat, traj.theta_final))
    opt = plan.optimization
    doc = {
        "robot": str(robot.urdf_path),
        "optimizer": plan.optimizer,
        "seed": plan.seed,
        "duration": task.duration,
        "joint_names": list(robot.joint_names),
        "joint_lower": _list(robot.lower),
        "joint_upper": _list(robot.upper),
        "joint_initial": _list(traj.theta_initial),
        "joint_final": _list(traj.theta_final),
        "coefficients": _list(plan.coefficients),
        "coefficients_normalized": _list(plan.x),
        "fitness": float(ev.fitness[0]),
        "terms": {k: float(v[0]) for k, v in ev.terms.items()},
        "weights": problem.weights.as_dict(),
        "base_initial": {"position": _list(task.base_position),
                         "quaternion_wxyz": _list(task.base_quaternion_wxyz)},
        "base_final": {"position": _list(pos), "quaternion_wxyz": _list(quat)},
        "base_desired": {"position": _list(task.desired_base_position),
                         "quaternion_wxyz": _list(task.desired_base_quaternion_wxyz)},
        "base_error": {"position": _list(ev.position_error[0]),
                       "quaternion": _list(ev.quaternion_error[0]),
                       "attitude_deg": float(np.degrees(
                           2.0 * np.arcsin(min(1.0, ev.terms["attitude"][0]))))},
        "ee_final": _list(ee_final),
        "ik_residual": None if problem.ik is None else problem.ik.residual,
        "target_ik": None if task.target_joints is not None else task.target_ik,
        "base_offset": base_offset(robot, task, traj.theta_final),
        "rate_limit": task.rate_limit,
        "acceleration_limit": task.acceleration_limit,
        "search_bound": problem.search_bound,
        "rollout": {"steps": problem.discretization.steps,
                    "order": problem.discretization.order,
                    "nodes": problem.discretization.nodes},
        "evaluations": 1 if opt is None else int(opt.evaluations),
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
    }
    # The target in the inertial frame: given, or where theta_d puts the end effector with the
    # base at its initial pose (the IK's frame, as in the paper).
    target = task.target_position if task.target_position is not None else robot.ee_position(
        robot.configuration(task.base_position, task.base_quaternion_wxyz, traj.theta_final))
    doc["ee_target"] = _list(target)
    doc["ee_final_error"] = _list(ee_final - target)
    try:
        corr = correct_end_effector(problem, rot, pos, target, callback=on_correction)
    except (UnreachableTargetError, TaskError) as exc:
        # a plan that throws the base far away (e.g. absurd --coefficients): no correction
        doc["ee_corrected"] = doc["ee_error"] = None
        doc["correction"] = {"failed": str(exc)}
    else:
        doc["ee_corrected"] = _list(corr.ee_position)
        doc["ee_error"] = _list(corr.error)
        doc["correction"] = {"joints": _list(corr.joints),
                             "base_position": _list(corr.base_position),
                             "base_quaternion_wxyz": _list(corr.base_quaternion_wxyz),
                             "iterations": corr.iterations}
    doc["warnings"] = []
    outside = float(np.max(np.abs(plan.x))) / problem.search_bound
    if outside > 1.0:
        doc["warnings"].append(
            f"coefficients reach {outside:.3g} times the search bound ({problem.search_bound} "
            "rad normalized); the rollout resolution is validated inside the search box only")
    doc["trajectory"] = sample_trajectory(plan)
    return doc
