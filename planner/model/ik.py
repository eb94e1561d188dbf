"""Inverse kinematics of the end effector with the base held: the paper's and the batched.

With ``[task] target_orientation_wxyz`` the residual is the pose's six values
(:func:`planner.model.kinematics.pose_residual`); :func:`ik_branches` lists a pose's IK branches.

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
from planner.core.lie import quaternion_wxyz_to_rotation
from planner.model.chain import robot_chain
from planner.model.coupling import UPPER_TRIANGLE, solve_symmetric3_rows
from planner.model.kinematics import (
    arm_kinematics,
    ee_residual,
    orientation_jacobian,
    pose_residual,
)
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
             seed: int = 0, target_orientation_wxyz=None) -> IKSolution:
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
    target_orientation_wxyz : array_like (4,), optional
        The end-effector frame's attitude as well (a pose target): the residual then has six
        entries, the position's [m] and the orientation error's [rad]
        (:func:`planner.model.kinematics.orientation_residual`), and ``residual`` is their norm.

    Raises
    ------
    UnreachableTargetError
        If no start gets closer than 1e-6 m; the message says how far the closest point is.
        With a target orientation only if the *position* is out of reach: a pose whose
        orientation no start attains gives the closest solution found (``residual`` > 1e-6),
        for the plan to be written and flagged.
    """
    if target_orientation_wxyz is not None:
        return _solve_pose_ik(robot, target_position, target_orientation_wxyz, base_position,
                              base_quaternion_wxyz, joint_start, tol, max_iter, restarts, seed)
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


def _solve_pose_ik(robot, target_position, target_orientation_wxyz, base_position,
                   base_quaternion_wxyz, joint_start, tol, max_iter, restarts, seed):
    """:func:`solve_ik` for a pose: the batched :func:`fixed_base_ik` from the same starts.

    The first start that converges is taken (so the solution is the one nearest
    ``joint_start`` when that one converges), else the closest.
    """
    lo, hi = inner_limits(robot)
    rng = np.random.default_rng(seed)
    starts = np.array([np.asarray(joint_start, float)]
                      + [rng.uniform(lo, hi) for _ in range(restarts)])
    rotation = quaternion_wxyz_to_rotation(base_quaternion_wxyz)
    position = np.asarray(base_position, dtype=float)
    target = np.asarray(target_position, dtype=float)
    target_rotation = quaternion_wxyz_to_rotation(target_orientation_wxyz)
    theta = fixed_base_ik(robot, target, rotation, position, starts, lo, hi,
                          iterations=max_iter, tol=tol, target_rotation=target_rotation)
    kin = arm_kinematics(robot, theta, with_base=False, with_com=False, with_orientation=True)
    residual = pose_residual(rotation, position, kin, target, target_rotation)
    norm = np.linalg.norm(residual, axis=1)
    converged = np.flatnonzero(norm < tol)
    pick = int(converged[0]) if converged.size else int(np.argmin(norm))
    if not converged.size:  # the position alone out of reach is an error, as without one
        solve_ik(robot, target, base_position, base_quaternion_wxyz, theta[pick],
                 restarts=restarts, seed=seed)
    return IKSolution(joints=theta[pick].copy(), residual=float(norm[pick]), iterations=max_iter)


def ik_branches(robot: FreeFlyingRobot, target_position, target_orientation_wxyz,
                base_position, base_quaternion_wxyz, starts: int = 256, seed: int = 0,
                tol: float = 1e-9, distinct: float = 1e-3) -> np.ndarray:
    """The IK branches of a pose with the base held: joint solutions (k, n), one per branch.

    A 6-DoF arm reaches a pose in finitely many configurations (up to 8 for the UR5's
    geometry, up to 16 for a general 6R arm), each repeated in every 2 pi turn of a revolute
    joint that its limits allow: :func:`fixed_base_ik` from ``starts`` seeded uniform draws
    inside the joint limits (as the search draws its seeds of Theta_d), the converged ones
    (pose residual below ``tol``) kept once per branch: two solutions are one branch when no
    joint differs by more than ``distinct`` [rad], a revolute joint's angle taken modulo 2 pi.
    The first found of each is returned, in the order found. For a redundant arm every
    converged start is a point of a self-motion manifold: the count then says nothing.
    """
    lo, hi = inner_limits(robot)
    seeds = np.random.default_rng(seed).uniform(lo, hi, (starts, robot.n_joints))
    rotation = quaternion_wxyz_to_rotation(base_quaternion_wxyz)
    position = np.asarray(base_position, dtype=float)
    target = np.asarray(target_position, dtype=float)
    target_rotation = quaternion_wxyz_to_rotation(target_orientation_wxyz)
    theta = fixed_base_ik(robot, target, rotation, position, seeds, lo, hi, iterations=200,
                          tol=0.1 * tol, target_rotation=target_rotation)
    kin = arm_kinematics(robot, theta, with_base=False, with_com=False, with_orientation=True)
    norm = np.linalg.norm(pose_residual(rotation, position, kin, target, target_rotation), axis=1)
    return distinct_branches(robot, theta[norm < tol], distinct)


def distinct_branches(robot: FreeFlyingRobot, solutions, distinct: float = 1e-3) -> np.ndarray:
    """The first of each group of ``solutions`` (k, n) that are one IK branch (see ik_branches)."""
    found = []
    for row in np.atleast_2d(solutions):
        if not any(same_branch(robot, row, other, distinct) for other in found):
            found.append(row)
    return np.array(found).reshape(len(found), robot.n_joints)


def same_branch(robot: FreeFlyingRobot, a, b, distinct: float = 1e-3) -> bool:
    """Whether joint solutions ``a`` and ``b`` (n,) are one IK branch.

    They are when no joint differs by more than ``distinct`` [rad], a revolute joint's angle
    taken modulo 2 pi.
    """
    chain = robot_chain(robot)
    revolute = np.ones(robot.n_joints, bool)
    if chain is not None:
        revolute[chain.q_index[2:]] = chain.prismatic[2:] == 0
    delta = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    wrapped = np.where(revolute, (delta + np.pi) % (2.0 * np.pi) - np.pi, delta)
    return bool(np.max(np.abs(wrapped)) <= distinct)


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
    """Minimum-norm damped steps ``-J^T (J J^T + d^2 I)^-1 r``: (P, k, n) -> (P, n).

    ``damping`` scalar or (P,); the symmetric 3x3 systems of a position residual (k = 3) are
    solved entry by entry (the adjugate), the 6x6 ones of a pose by LAPACK. A row whose
    system is singular gets a zero step.
    """
    gram = jac @ jac.transpose(0, 2, 1)
    d2 = np.asarray(damping, dtype=float) ** 2
    if residual.shape[1] != 3:
        gram = gram + np.broadcast_to(d2, gram.shape[:1])[:, None, None] * np.eye(gram.shape[1])
        with np.errstate(all="ignore"):
            try:
                weights = np.linalg.solve(gram, residual[..., None])[..., 0]
            except np.linalg.LinAlgError:
                weights = np.array([_solve_or_nan(g, r) for g, r in zip(gram, residual)])
        step = -np.einsum("pij,pi->pj", jac, weights)
        return np.where(np.isfinite(step).all(axis=1, keepdims=True), step, 0.0)
    entries = [gram[:, i, j] + (d2 if i == j else 0.0) for i, j in UPPER_TRIANGLE]
    with np.errstate(divide="ignore", invalid="ignore"):
        weights = np.stack(solve_symmetric3_rows(*entries, *residual.T), axis=1)
    step = -np.einsum("pij,pi->pj", jac, weights)
    # a singular system (a singular J with no damping to speak of) gives no step: the row keeps
    # its iterate, and the reach iteration stops it as stalled
    return np.where(np.isfinite(step).all(axis=1, keepdims=True), step, 0.0)


def _solve_or_nan(gram, residual):
    try:
        return np.linalg.solve(gram, residual)
    except np.linalg.LinAlgError:
        return np.full(residual.shape, np.nan)


def limit_step(step: np.ndarray, largest: float = 0.5) -> np.ndarray:
    """Steps (P, n) scaled down to a norm of at most ``largest`` [rad]."""
    norm = np.linalg.norm(step, axis=1, keepdims=True)
    return step * np.minimum(1.0, largest / np.maximum(norm, 1e-300))


def fixed_base_ik(robot: FreeFlyingRobot, target, rotation, position, seeds, lower, upper,
                  iterations: int = 80, tol: float = 1e-10, target_rotation=None) -> np.ndarray:
    """Joint angles near ``seeds`` (P, n) putting the end effector on ``target``, base held fixed.

    Levenberg-Marquardt from each seed: minimum-norm damped steps of at most 0.5 rad, clipped to
    ``[lower, upper]``, accepted when they lower the residual (the damping then shrinks), else
    rejected (the damping grows). Rows that do not converge keep their best iterate: the caller
    measures the miss. With ``target_rotation`` (3, 3) the end-effector frame's attitude is
    asked too: six residuals (:func:`planner.model.kinematics.pose_residual`).
    """
    theta = np.clip(np.atleast_2d(np.asarray(seeds, dtype=float)), lower, upper)
    target = np.asarray(target, dtype=float)

    def state(rows_theta):
        """``(residual, Jacobian)`` of the rows: the position's 3, or a pose's 6."""
        if target_rotation is None:
            kin = arm_kinematics(robot, rows_theta, with_base=False, with_com=False)
            return ee_residual(rotation, position, kin.ee, target), rotation @ kin.ee_jacobian
        kin = arm_kinematics(robot, rows_theta, with_base=False, with_com=False,
                             with_orientation=True)
        res = pose_residual(rotation, position, kin, target, target_rotation)
        jac = np.concatenate([rotation @ kin.ee_jacobian, orientation_jacobian(
            res[:, 3:], rotation @ kin.ee_angular_jacobian)], axis=1)
        return res, jac

    damping = np.full(theta.shape[0], 1e-2)
    residual, jac = state(theta)
    norm = np.linalg.norm(residual, axis=1)
    for _ in range(iterations):
        active = np.flatnonzero((norm > tol) & (damping < 1e6))
        if active.size == 0:
            break
        step = damped_step(jac[active], residual[active], damping[active])
        trial = np.clip(theta[active] + limit_step(step), lower, upper)
        new_res, new_jac = state(trial)
        new_norm = np.linalg.norm(new_res, axis=1)
        better = new_norm < norm[active]
        take = active[better]
        theta[take], residual[take], norm[take] = trial[better], new_res[better], new_norm[better]
        jac[take] = new_jac[better]
        damping[take] = np.maximum(damping[take] / 3.0, 1e-6)
        damping[active[~better]] *= 4.0
    return theta
