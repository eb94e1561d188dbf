"""Theta_d for a target position: the IK solution with the smallest base offset.

The paper's Theta_d is the IK solution nearest ``theta_0`` with the base held at its initial pose
(:func:`planner.model.ik.solve_ik`); ``Task.target_ik = "min_base_offset"`` asks instead for
:func:`solve_ik_min_base_offset`: of all IK solutions with the base at its *desired* final pose,
the one whose system centre of mass is nearest where momentum conservation keeps it
(:func:`planner.model.momentum.base_offset`), the floor of the base position error.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize

from planner.core.errors import UnreachableTargetError
from planner.core.lie import quaternion_wxyz_to_rotation
from planner.model.ik import IKSolution, inner_limits, solve_ik
from planner.model.kinematics import arm_kinematics, ee_residual
from planner.model.momentum import base_offset, expected_final_com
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
    target = np.asarray(task.reach_position, dtype=float)
    base = (task.desired_base_position, task.desired_base_quaternion_wxyz)
    goal = expected_final_com(robot, task)
    lo, hi = inner_limits(robot)
    kinematics = _CoMKinematics(robot, base, target)

    def offset2(theta):
        com, com_jac, _, _ = kinematics(theta)
        return float(np.sum((com - goal) ** 2)), 2.0 * com_jac.T @ (com - goal)

    constraint = {"type": "eq", "fun": lambda t: kinematics(t)[2],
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
    """System CoM, end-effector residual and their joint Jacobians at the last joint state asked.

    The compiled kinematics (:func:`planner.model.kinematics.arm_kinematics`) carried to the
    base pose ``base = (position, quaternion_wxyz)``: ``c = p + R c_b``, ``J_c = R J_c,b``, and
    likewise the end effector, whose residual is :func:`planner.model.kinematics.ee_residual`.
    """

    def __init__(self, robot: FreeFlyingRobot, base, target):
        self.robot, self.target = robot, target
        self.position = np.asarray(base[0], dtype=float)
        self.rotation = quaternion_wxyz_to_rotation(base[1])
        self.key, self.value = None, None

    def __call__(self, theta):
        theta = np.asarray(theta, dtype=float)
        key = theta.tobytes()
        if key != self.key:
            kin = arm_kinematics(self.robot, theta[None], with_base=False)
            rot = self.rotation
            self.key, self.value = key, (
                self.position + rot @ kin.com[0], rot @ kin.com_jacobian[0],
                ee_residual(rot, self.position, kin.ee, self.target)[0],
                rot @ kin.ee_jacobian[0])
        return self.value
