"""Theta_d for a target position: the IK solution with the smallest base offset.

The paper's Theta_d is the IK solution nearest ``theta_0`` with the base held at its initial pose
(:func:`planner.model.ik.solve_ik`); ``Task.target_ik = "min_base_offset"`` asks instead for
:func:`solve_ik_min_base_offset`: of all IK solutions with the base at its *desired* final pose,
the one whose system centre of mass is nearest where momentum conservation keeps it
(:func:`planner.model.momentum.base_offset`), the floor of the base position error.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import scipy.optimize

from planner.core.errors import UnreachableTargetError
from planner.model.ik import IKSolution, solve_ik
from planner.model.momentum import base_offset, system_com
from planner.model.robot import FreeFlyingRobot
from planner.problem.task import Task


def solve_ik_min_base_offset(robot: FreeFlyingRobot, task: Task, nearest: IKSolution,
                             starts: int = 24, seed: int = 0) -> IKSolution:
    """The IK solution, with the base at its desired pose, whose system CoM is nearest the start.

    Minimizes ``|c(theta) - c_0|^2`` (``c`` the system CoM with the base at the desired pose,
    ``c_0`` the system CoM at the start, which momentum conservation keeps) subject to the end
    effector on ``task.target_position``, inside the joint limits: SLSQP with analytic
    Jacobians from `nearest`, ``theta_0`` and `starts` seeded random configurations; each
    candidate is finished by :func:`solve_ik` and the one with the smallest offset (ties: the
    nearest ``theta_0``) is returned. Deterministic for a given `seed`.

    Parameters
    ----------
    robot : FreeFlyingRobot
    task : Task
        With a ``target_position``.
    nearest : IKSolution
        The paper's solution (:func:`solve_ik` from ``theta_0``); returned if nothing better is
        found.

    Returns
    -------
    IKSolution
    """
    target = np.asarray(task.target_position, dtype=float)
    base = (task.desired_base_position, task.desired_base_quaternion_wxyz)
    goal = system_com(robot, task.base_position, task.base_quaternion_wxyz, task.joint_initial)
    margin = 1e-6 * (robot.upper - robot.lower)
    lo, hi = robot.lower + margin, robot.upper - margin
    kinematics = _CoMKinematics(robot, base)

    def offset2(theta):
        com, com_jac, _, _ = kinematics(theta)
        return float(np.sum((com - goal) ** 2)), 2.0 * com_jac.T @ (com - goal)

    constraint = {"type": "eq", "fun": lambda t: kinematics(t)[2] - target,
                  "jac": lambda t: kinematics(t)[3]}
    rng = np.random.default_rng(seed)
    candidates = [nearest.joints, task.joint_initial] + [rng.uniform(lo, hi)
                                                          for _ in range(starts)]
    best, best_key = nearest, (base_offset(robot, task, nearest.joints), 0.0)
    for start in candidates:
        found = scipy.optimize.minimize(
            offset2, np.clip(start, lo, hi), jac=True, method="SLSQP",
            bounds=scipy.optimize.Bounds(lo, hi), constraints=[constraint],
            options={"maxiter": 300, "ftol": 1e-14})
        try:  # finish on the target exactly (SLSQP meets the constraint only to ~1e-8)
            ik = solve_ik(robot, target, *base, found.x, restarts=0)
        except UnreachableTargetError:
            continue
        key = (round(base_offset(robot, task, ik.joints), 12),
               float(np.linalg.norm(ik.joints - task.joint_initial)))
        if key < best_key:
            best, best_key = ik, key
    return best


class _CoMKinematics:
    """System CoM, end effector and their joint Jacobians at the last joint state asked."""

    def __init__(self, robot: FreeFlyingRobot, base):
        self.robot, self.base = robot, base
        self.data = robot.model.createData()
        self.key, self.value = None, None

    def __call__(self, theta):
        key = np.asarray(theta, float).tobytes()
        if key != self.key:
            robot, model, data = self.robot, self.robot.model, self.data
            q = robot.configuration(*self.base, theta)
            com = pin.centerOfMass(model, data, q).copy()
            com_jac = pin.jacobianCenterOfMass(model, data, q)[:, 6:].copy()
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            ee = data.oMf[robot.ee_frame_id].translation.copy()
            ee_jac = pin.getFrameJacobian(model, data, robot.ee_frame_id,
                                          pin.LOCAL_WORLD_ALIGNED)[:3, 6:].copy()
            self.key, self.value = key, (com, com_jac, ee, ee_jac)
        return self.value
