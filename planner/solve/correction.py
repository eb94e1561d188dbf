"""End-effector correction after planning (paper's eqs. (6.8)-(6.9)).

The plan brings the joints to theta_d, computed with the base at its initial pose; the base has
moved a little, so the end effector misses the target. The correction solves the IK again with
the base at its actual pose and moves the joints there. That correction motion disturbs the base
too (momentum is still conserved), so we iterate: IK at the base pose the previous correction
produced, roll the correction out (a plain 7th-order polynomial from theta_d), until the end
effector lands on the target in the inertial frame.

The IK is the exact reach's (:func:`planner.model.ik.fixed_base_ik`, damped least squares from
the previous joints, so the correction stays near theta_d), the end effector that of the
compiled kinematics (:mod:`planner.model.kinematics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.lie import rotation_to_quaternion_wxyz
from planner.dynamics.rollout import rollout
from planner.model.ik import fixed_base_ik, inner_limits, unreachable
from planner.model.kinematics import arm_kinematics, ee_residual
from planner.problem.problem import PlanningProblem


@dataclass(frozen=True)
class Correction:
    """Outcome of :func:`correct_end_effector`.

    Attributes
    ----------
    joints : ndarray (n,)
        Corrected final joint angles [rad].
    base_position : ndarray (3,)
        Base position after the correction motion [m].
    base_quaternion_wxyz : ndarray (4,)
        Base attitude after the correction motion.
    ee_position : ndarray (3,)
        End-effector position after the correction [m].
    error : ndarray (3,)
        ``ee_position - target`` [m].
    iterations : int
    """

    joints: np.ndarray
    base_position: np.ndarray
    base_quaternion_wxyz: np.ndarray
    ee_position: np.ndarray
    error: np.ndarray
    iterations: int


def correct_end_effector(problem: PlanningProblem, final_rotation, final_position, target=None,
                         tol: float = 1e-9, max_iter: int = 30) -> Correction:
    """Correct the final joint angles for the base pose the plan ends in.

    Parameters
    ----------
    problem : PlanningProblem
    final_rotation, final_position : array_like
        Base pose at the end of the planned motion (where the correction starts).
    target : array_like (3,), optional
        End-effector target in the inertial frame [m]; ``task.target_position`` by default.

    Raises
    ------
    UnreachableTargetError
        If the IK at some base pose ends farther than 1e-6 m from the target.
    """
    robot, task, traj = problem.robot, problem.task, problem.trajectory
    target = np.asarray(task.target_position if target is None else target, dtype=float)
    rot0 = np.asarray(final_rotation, float)
    pos0 = np.asarray(final_position, float)
    rot, pos = rot0, pos0
    lower, upper = inner_limits(robot)
    joints = traj.theta_final
    for it in range(1, max_iter + 1):
        joints = fixed_base_ik(robot, target, rot, pos, joints, lower, upper)
        miss = _error(robot, rot, pos, joints, target)
        if not np.linalg.norm(miss) <= 1e-6:
            raise unreachable(target, float(np.linalg.norm(miss)))
        joints = joints[0]
        move = traj.with_endpoints(traj.theta_final, joints)
        motion = rollout(robot, move, move.neutral_shape(), rot0, pos0,
                         problem.discretization)
        rot, pos = motion.final_rotation[0], motion.final_position[0]
        error = _error(robot, rot, pos, joints, target)[0]
        if np.linalg.norm(error) < tol:
            break
    return Correction(joints=joints, base_position=pos,
                      base_quaternion_wxyz=rotation_to_quaternion_wxyz(rot),
                      ee_position=target + error, error=error, iterations=it)


def _error(robot, rotation, position, joints, target) -> np.ndarray:
    """``ee - target`` (1, 3) [m] with the base at ``(rotation, position)``."""
    ee = arm_kinematics(robot, np.atleast_2d(joints), with_base=False, with_com=False).ee
    return ee_residual(rotation, position, ee, target)


__all__ = ["Correction", "correct_end_effector"]
