"""Inverse kinematics of the end-effector position with the base held: the paper's and the batched.

:func:`fixed_base_ik` is damped least squares (Levenberg-Marquardt) with the base held, for a
batch of seeds at once, on the compiled kinematics
(:func:`planner.model.kinematics.arm_kinematics`); the exact reach
(:mod:`planner.dynamics.reach`) starts from it and takes its damped steps (:func:`damped_step`).

:func:`solve_ik` is the paper's choice, the solution nearest ``theta_0`` with the base held at
its initial pose (damped least squares, one start at a time, on Pinocchio).
:func:`planner.problem.target_ik.solve_ik_min_base_offset` searches the IK solution set for the
configuration with the smallest base offset and finishes each candidate with :func:`solve_ik`.

Why two iterations: :func:`solve_ik` gives the Theta_d every plan starts from, and the plans are
pinned bit for bit. Its fixed damping and unlimited steps land elsewhere on the self-motion
manifold than :func:`fixed_base_ik`'s adaptive damping and limited steps (hundredths of a radian
apart on the arms here), and even the same iteration on the compiled kinematics moves Theta_d by
rounding, which changes every swarm's path from there. So it keeps its own loop on Pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.errors import UnreachableTargetError
from planner.model.coupling import UPPER_TRIANGLE, solve_symmetric3_rows
from planner.model.kinematics import arm_kinematics, ee_residual
from planner.model.robot import FreeFlyingRobot


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`solve_ik`.

    Attributes
    ----------
    joints : ndarray (n,)
        Joint angles reaching the target [rad].
    residual : float
        Remaining end-effector position error [m].
    iterations : int
        Newton iterations used (of the successful start).
    """

    joints: np.ndarray
    residual: float
    iterations: int


def solve_ik(robot: FreeFlyingRobot, target_position, base_position, base_quaternion_wxyz,
             joint_start, tol: float = 1e-10, max_iter: int = 200, restarts: int = 8,
             seed: int = 0) -> IKSolution:
    """Joint angles that put the end effector at ``target_position`` with the base held fixed.

    Damped least squares (Levenberg-Marquardt) on the position residual, starting from
    ``joint_start`` (so the solution is the one nearest the start) and, if that fails, from
    seeded random configurations. Iterates are kept a small margin inside the joint limits.

    Parameters
    ----------
    robot : FreeFlyingRobot
    target_position : array_like (3,)
        Desired end-effector position in the inertial frame [m].
    base_position, base_quaternion_wxyz : array_like
        The (fixed) base pose.
    joint_start : array_like (n,)
        First guess [rad].

    Raises
    ------
    UnreachableTargetError
        If no start gets closer than 1e-6 m; the message says how far the closest point is.
    """
    model = robot.model
    data = model.createData()
    target = np.asarray(target_position, dtype=float)
    q = robot.configuration(base_position, base_quaternion_wxyz, joint_start)
    lo, hi = inner_limits(robot)
    rng = np.random.default_rng(seed)
    starts = [np.asarray(joint_start, float)] + [rng.uniform(lo, hi) for _ in range(restarts)]
    best = None
    for theta in starts:
        theta = np.clip(np.array(theta, dtype=float), lo, hi)
        damping = 1e-3
        for it in range(1, max_iter + 1):
            q[7:] = theta
            pin.framesForwardKinematics(model, data, q)
            err = target - data.oMf[robot.ee_frame_id].translation
            res = float(np.linalg.norm(err))
            if res < tol:
                break
            pin.computeJointJacobians(model, data, q)
            jac = pin.getFrameJacobian(model, data, robot.ee_frame_id,
                                       pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping ** 2 * np.eye(3), err)
            theta = np.clip(theta + step, lo, hi)
        if best is None or res < best.residual:
            best = IKSolution(joints=theta.copy(), residual=res, iterations=it)
        if best.residual < tol:
            break
    if best.residual > 1e-6:
        raise unreachable(target, best.residual)
    return best


def inner_limits(robot: FreeFlyingRobot) -> tuple:
    """The joint limits less a relative 1e-6 margin ``(lower, upper)``: where IK iterates stay."""
    margin = 1e-6 * (robot.upper - robot.lower)
    return robot.lower + margin, robot.upper - margin


def unreachable(target, distance: float) -> UnreachableTargetError:
    """The error of an IK that ends ``distance`` [m] from ``target``: it says how far."""
    return UnreachableTargetError(
        f"target_position {np.round(np.asarray(target, dtype=float), 4).tolist()} m is out of "
        f"reach: the closest end-effector position found is {distance:.4g} m away",
        distance=distance)


def damped_step(jac: np.ndarray, residual: np.ndarray, damping) -> np.ndarray:
    """Minimum-norm damped steps ``-J^T (J J^T + d^2 I)^-1 r``: (P, 3, n) -> (P, n).

    ``damping`` scalar or (P,); the symmetric 3x3 systems are solved entry by entry (the
    adjugate). A row whose system is singular gets a zero step.
    """
    gram = jac @ jac.transpose(0, 2, 1)
    d2 = np.asarray(damping, dtype=float) ** 2
    entries = [gram[:, i, j] + (d2 if i == j else 0.0) for i, j in UPPER_TRIANGLE]
    with np.errstate(divide="ignore", invalid="ignore"):
        weights = np.stack(solve_symmetric3_rows(*entries, *residual.T), axis=1)
    step = -np.einsum("pij,pi->pj", jac, weights)
    # a singular system (a singular J with no damping to speak of) gives no step: the row keeps
    # its iterate, and the reach iteration stops it as stalled
    return np.where(np.isfinite(step).all(axis=1, keepdims=True), step, 0.0)


def limit_step(step: np.ndarray, largest: float = 0.5) -> np.ndarray:
    """Steps (P, n) scaled down to a norm of at most ``largest`` [rad]."""
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    return step * np.minimum(1.0, largest / np.maximum(norm, 1e-300))


def fixed_base_ik(robot: FreeFlyingRobot, target, rotation, position, seeds, lower, upper,
                  iterations: int = 80, tol: float = 1e-10) -> np.ndarray:
    """Joint angles near ``seeds`` (P, n) putting the end effector on ``target``, base held fixed.

    Levenberg-Marquardt from each seed: minimum-norm damped steps of at most 0.5 rad, clipped to
    ``[lower, upper]``, accepted when they lower the residual (the damping then shrinks), else
    rejected (the damping grows). Rows that do not converge keep their best iterate: the caller
    measures the miss.
    """
    theta = np.clip(np.atleast_2d(np.asarray(seeds, dtype=float)), lower, upper)
    target = np.asarray(target, dtype=float)
    damping = np.full(theta.shape[0], 1e-2)
    kin = arm_kinematics(robot, theta, with_base=False, with_com=False)
    residual = ee_residual(rotation, position, kin.ee, target)
    norm = np.linalg.norm(residual, axis=1)
    jac = rotation @ kin.ee_jacobian
    for _ in range(iterations):
        active = np.flatnonzero((norm > tol) & (damping < 1e6))
        if active.size == 0:
            break
        step = damped_step(jac[active], residual[active], damping[active])
        trial = np.clip(theta[active] + limit_step(step), lower, upper)
        new = arm_kinematics(robot, trial, with_base=False, with_com=False)
        new_res = ee_residual(rotation, position, new.ee, target)
        new_norm = np.linalg.norm(new_res, axis=1)
        better = new_norm < norm[active]
        take = active[better]
        theta[take], residual[take], norm[take] = trial[better], new_res[better], new_norm[better]
        jac[take] = rotation @ new.ee_jacobian[better]
        damping[take] = np.maximum(damping[take] / 3.0, 1e-6)
        damping[active[~better]] *= 4.0
    return theta
