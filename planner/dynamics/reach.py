"""Exact reach: final joint angles that put the end effector on the target after the base moved.

A plan is a path shape ``b`` and a final configuration Theta_d. The base ends where momentum
takes it, ``(R_f, p_f) = rollout(b, Theta_d)``, and the end effector then sits at
``p_f + R_f f(Theta_d)`` (``f``: end-effector position in the base frame). :func:`reach_target`
finds, for each row, the Theta_d near a seed ``z`` that makes this *exactly* the target, so every
plan the optimizer evaluates ends on the target in the inertial frame:

1. kinematic IK from ``z`` with the base held at its initial pose (damped least squares,
   :func:`planner.model.ik.fixed_base_ik`; no rollout: the seed picks the IK branch and the
   point of the self-motion manifold);
2. a quasi-Newton iteration on the true residual ``r(Theta) = p_f + R_f f(Theta) - target``, one
   rollout per iteration. Momentum keeps the system centre of mass ``p_G`` still, so
   ``p_f = p_G - R_f c(Theta)`` (``c``: system CoM in the base frame) and
   ``dr = dphi x R_f (f - c) + R_f (J_f - J_c) dTheta`` with ``dphi`` the change of the base
   attitude (inertial rotation vector). The kinematic part is exact
   (:mod:`planner.model.kinematics`); the attitude's sensitivity ``B = dphi / dTheta_d``
   depends on the whole path. It starts as the instantaneous reaction ``R_f J_omega(Theta_d)``
   (what eq. (2.17)'s J* uses) and is refined by Broyden's rank-one secant update from the
   rotations the rollouts return, which makes the iteration
   superlinear (docs/paper-notes.md, "Exact reach", has the measured iteration counts).

The minimum-norm steps keep Theta_d near the seed, so the seed is a coordinate of the solution
set: the optimizer searches the IK branches and the self-motion by moving ``z``.

A pose target (``[task] target_orientation_wxyz``, the attitude ``R_t`` of the end-effector
frame) adds three residuals, the orientation error ``e = log(R_f R_e(Theta) R_t^T)``
(:func:`planner.model.kinematics.orientation_residual`), with
``de = J_l^-1(e) (B + R_f J_w) dTheta``: the base's turn and the arm's own angular Jacobian. A
6-DoF arm then has finitely many solutions (the seed picks the IK branch), a 7-DoF arm one
self-motion direction. The miss is the norm of all six (metres and radians).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.lie import rotation_vector
from planner.model.ik import damped_step, fixed_base_ik, limit_step
from planner.model.kinematics import arm_kinematics, orientation_jacobian, pose_residual
from planner.model.robot import FreeFlyingRobot

#: Default end-effector tolerance of the exact reach [m].
REACH_TOLERANCE = 1e-9
#: Rollouts per row at most (the first included).
MAX_ROLLOUTS = 10
#: End-effector tolerance of the coarse phase of :func:`reach_target` [m].
COARSE_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Reach:
    """Outcome of :func:`reach_target` for P rows.

    Attributes
    ----------
    joints : ndarray (P, n)
        Theta_d [rad].
    rotation, position : ndarray (P, 3, 3), (P, 3)
        The base pose at t_f that the rollout with these joints gives.
    miss : ndarray (P,)
        Distance of the end effector from the target at t_f [m], from that pose (with a target
        orientation the norm of the position [m] and orientation [rad] errors together).
    rollouts : ndarray (P,)
        Rollouts used per row.
    """

    joints: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    miss: np.ndarray
    rollouts: np.ndarray


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


@dataclass(frozen=True, eq=False)
class _Rows:
    """End effector (and attitude) of some rows, what :func:`pose_residual` reads."""

    ee: np.ndarray
    ee_rotation: np.ndarray | None = None


class _Iterate:
    """The quasi-Newton state of :func:`reach_target`, row by row (arrays over all P rows)."""

    def __init__(self, robot, target, theta, lower, upper, target_rotation=None):
        self.robot, self.target, self.target_rotation = robot, target, target_rotation
        self.theta, self.lower, self.upper = theta, lower, upper
        n_rows = theta.shape[0]
        self.pose = target_rotation is not None
        self.kin = arm_kinematics(robot, theta, with_orientation=self.pose)
        self.rot, self.pos = np.zeros((n_rows, 3, 3)), np.zeros((n_rows, 3))
        self.residual = np.zeros((n_rows, 6 if self.pose else 3))
        self.miss = np.full(n_rows, np.inf)
        self.rollouts = np.zeros(n_rows, dtype=int)
        self.sensitivity = None

    def observe(self, rows, rot, pos) -> None:
        """Record the final base poses of ``rows`` at their current joints."""
        self.rot[rows], self.pos[rows] = rot, pos
        self.residual[rows] = pose_residual(rot, pos, self._kin(rows), self.target,
                                            self.target_rotation)
        self.miss[rows] = np.linalg.norm(self.residual[rows], axis=1)
        self.rollouts[rows] += 1
        if self.sensitivity is None:  # B0: the instantaneous reaction of eq. (2.15)
            self.sensitivity = np.einsum("pij,pjk->pik", self.rot, self.kin.base_angular)

    def _kin(self, rows) -> _Rows:
        """The end effector (and its attitude, for a pose) of ``rows``."""
        kin = self.kin
        return _Rows(kin.ee[rows], kin.ee_rotation[rows] if self.pose else None)

    def step(self, rows, final_pose) -> None:
        """One quasi-Newton step of ``rows``: move Theta_d, roll out, update B (Broyden)."""
        kin, rot = self.kin, self.rot[rows]
        lever = np.einsum("pij,pj->pi", rot, kin.ee[rows] - kin.com[rows])
        jac = (rot @ (kin.ee_jacobian[rows] - kin.com_jacobian[rows])
               - _skew(lever) @ self.sensitivity[rows])
        if self.pose:  # the attitude rows: the base's turn B and the arm's own R_f J_w
            angular = self.sensitivity[rows] + rot @ kin.ee_angular_jacobian[rows]
            jac = np.concatenate([jac, orientation_jacobian(self.residual[rows, 3:], angular)],
                                 axis=1)
        step = limit_step(damped_step(jac, self.residual[rows], 1e-9))
        new_theta = np.clip(self.theta[rows] + step, self.lower, self.upper)
        step = new_theta - self.theta[rows]
        new_rot, new_pos = final_pose(rows, new_theta)
        # Broyden's rank-one update of B from the rotation this step really caused.
        turned = rotation_vector(new_rot @ rot.transpose(0, 2, 1))
        predicted = np.einsum("pij,pj->pi", self.sensitivity[rows], step)
        norm2 = np.maximum(np.einsum("pj,pj->p", step, step), 1e-300)
        self.sensitivity[rows] += (((turned - predicted) / norm2[:, None])[:, :, None]
                                   * step[:, None, :])
        self.theta[rows] = new_theta
        new_kin = arm_kinematics(self.robot, new_theta, with_base=False,
                                 with_orientation=self.pose)
        names = ("ee", "com", "ee_jacobian", "com_jacobian")
        for name in names + (("ee_rotation", "ee_angular_jacobian") if self.pose else ()):
            getattr(kin, name)[rows] = getattr(new_kin, name)
        self.observe(rows, new_rot, new_pos)

    def run(self, rows, final_pose, tol, iterations) -> None:
        """Steps until each row is within ``tol``, stalls (miss not halved) or runs out."""
        rows = rows[self.miss[rows] > tol]
        for _ in range(iterations):
            if rows.size == 0:
                return
            previous = self.miss[rows]
            self.step(rows, final_pose)
            miss = self.miss[rows]
            rows = rows[(miss > tol) & ((miss < 0.5 * previous) | (miss < 1e-4))]


def reach_target(robot: FreeFlyingRobot, final_pose, target, seeds, lower, upper,
                 initial_pose, tol: float = REACH_TOLERANCE,
                 max_rollouts: int = MAX_ROLLOUTS, coarse_pose=None,
                 target_rotation=None, branches=None) -> Reach:
    """Theta_d near each seed such that the plan ends with the end effector on ``target``.

    Parameters
    ----------
    robot : FreeFlyingRobot
    final_pose : callable
        ``final_pose(rows, theta_final) -> (rotation (m, 3, 3), position (m, 3))``: the base pose
        at t_f of the plans ``rows`` (indices into the batch) ending at ``theta_final`` (m, n).
    target : array_like (3,)
        End-effector target in the inertial frame [m].
    seeds : array_like (P, n)
        Starting joint angles [rad]: they choose the IK branch.
    lower, upper : ndarray (n,)
        Bounds for Theta_d (inside the joint limits) [rad].
    initial_pose : tuple
        ``(rotation (3, 3), position (3,))`` of the base at t = 0, for the kinematic start.
    tol : float
        End-effector tolerance [m].
    max_rollouts : int
        Rollouts of ``final_pose`` per row at most.
    coarse_pose : callable, optional
        A cheaper ``final_pose`` (a coarser rollout): the iteration first converges on it to
        :data:`COARSE_TOLERANCE`, learning B, then finishes on ``final_pose``.
    target_rotation : ndarray (3, 3), optional
        The end-effector frame's target attitude in the inertial frame: a pose target (six
        residuals; ``tol`` then bounds the norm of the position [m] and orientation [rad]
        errors together).
    branches : ndarray (k, n), optional
        Known solutions with the base at ``initial_pose`` (a pose's IK branches,
        :func:`planner.model.ik.ik_branches`): a seed whose kinematic IK does not converge
        starts from the branch nearest it instead, so that every seed leads to a branch.
    """
    target = np.asarray(target, dtype=float)
    theta = fixed_base_ik(robot, target, *initial_pose, seeds, lower, upper,
                          target_rotation=target_rotation)
    if branches is not None and len(branches):
        kin = arm_kinematics(robot, theta, with_base=False, with_com=False,
                             with_orientation=target_rotation is not None)
        failed = np.flatnonzero(np.linalg.norm(pose_residual(
            *initial_pose, kin, target, target_rotation), axis=1) >= 1e-6)
        if failed.size:
            start = np.clip(np.atleast_2d(np.asarray(seeds, dtype=float)), lower, upper)
            distance = np.linalg.norm(start[failed, None] - branches[None], axis=2)
            theta[failed] = branches[np.argmin(distance, axis=1)]
    state = _Iterate(robot, target, theta, lower, upper, target_rotation)
    rows = np.arange(theta.shape[0])
    # A seed whose kinematic IK fails is a point of no branch: one rollout, for its F.
    fixed = np.linalg.norm(pose_residual(*initial_pose, state.kin, target, target_rotation),
                           axis=1)
    good = rows[fixed < 1e-6]
    if coarse_pose is not None and good.size:
        state.observe(good, *coarse_pose(good, theta[good]))
        state.run(good, coarse_pose, max(tol, COARSE_TOLERANCE), 2 * max_rollouts)
        state.rollouts[:] = 0
    state.observe(rows, *final_pose(rows, state.theta))
    state.run(good, final_pose, tol, max_rollouts - 1)
    return Reach(joints=state.theta, rotation=state.rot, position=state.pos, miss=state.miss,
                 rollouts=state.rollouts)


def settle_reach(robot: FreeFlyingRobot, final_pose, target, theta, lower, upper,
                 tol: float = REACH_TOLERANCE, max_rollouts: int = MAX_ROLLOUTS,
                 target_rotation=None) -> Reach:
    """The quasi-Newton iteration of :func:`reach_target` from given Theta_d, no kinematic start.

    For joint angles already near the target (a few mm or less), e.g. the optimum of the refine
    stage on a cheaper rollout (:mod:`planner.solve.refine`): the minimum-norm steps move ``theta``
    only as far as the residual asks, so the plan's F barely changes. Parameters as for
    :func:`reach_target`, with ``theta`` (P, n) [rad] in place of the seeds.
    """
    theta = np.clip(np.atleast_2d(np.asarray(theta, dtype=float)), lower, upper)
    state = _Iterate(robot, np.asarray(target, dtype=float), theta.copy(), lower, upper,
                     target_rotation)
    rows = np.arange(theta.shape[0])
    state.observe(rows, *final_pose(rows, state.theta))
    state.run(rows, final_pose, tol, max_rollouts - 1)
    return Reach(joints=state.theta, rotation=state.rot, position=state.pos, miss=state.miss,
                 rollouts=state.rollouts)
