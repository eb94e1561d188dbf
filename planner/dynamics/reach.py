"""Exact reach: final joint angles that put the end effector on the target after the base moved.

A plan is a path shape ``b`` and a final configuration Theta_d. The base ends where momentum
takes it, ``(R_f, p_f) = rollout(b, Theta_d)``, and the end effector then sits at
``p_f + R_f f(Theta_d)`` (``f``: end-effector position in the base frame). :func:`reach_target`
finds, for each row, the Theta_d near a seed ``z`` that makes this *exactly* the target, so every
plan the optimizer evaluates ends on the target in the inertial frame:

1. kinematic IK from ``z`` with the base held at its initial pose (damped least squares, no
   rollout: the seed picks the IK branch and the point of the self-motion manifold);
2. a quasi-Newton iteration on the true residual ``r(Theta) = p_f + R_f f(Theta) - target``, one
   rollout per iteration. Momentum keeps the system centre of mass ``p_G`` still, so
   ``p_f = p_G - R_f c(Theta)`` (``c``: system CoM in the base frame) and
   ``dr = dphi x R_f (f - c) + R_f (J_f - J_c) dTheta`` with ``dphi`` the change of the base
   attitude (inertial rotation vector). The kinematic part is exact (Pinocchio); the attitude's
   sensitivity ``B = dphi / dTheta_d`` depends on the whole path. It starts as the instantaneous
   reaction ``R_f J_omega(Theta_d)`` (what eq. (2.17)'s J* uses) and is refined by Broyden's
   rank-one secant update from the rotations the rollouts return, which makes the iteration
   superlinear (docs/paper-notes.md, "Exact reach", has the measured iteration counts).

The minimum-norm steps keep Theta_d near the seed, so the seed is a coordinate of the solution
set: the optimizer searches the IK branches and the self-motion by moving ``z``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.lie import rotation_vector
from planner.model.chain import robot_chain
from planner.model.coupling import (
    centroidal_maps,
    identity_base_configurations,
    solve_symmetric3_rows,
)
from planner.model.kinematics_kernel import kinematics
from planner.model.robot import FreeFlyingRobot

#: Default end-effector tolerance of the exact reach [m].
REACH_TOLERANCE = 1e-9
#: Rollouts per row at most (the first included).
MAX_ROLLOUTS = 10
#: End-effector tolerance of the coarse phase of :func:`reach_target` [m].
COARSE_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class ArmKinematics:
    """Kinematics of P joint states with the base at the identity pose (base-frame quantities).

    Attributes
    ----------
    ee, com : ndarray (P, 3)
        End-effector position ``f`` and system CoM ``c`` in the base frame [m].
    ee_jacobian, com_jacobian : ndarray (P, 3, n)
        Their derivatives with respect to the joint angles [m/rad].
    base_angular : ndarray (P, 3, n)
        Base angular velocity (base frame) per unit joint rate, the angular rows of eq. (2.15).
    """

    ee: np.ndarray
    com: np.ndarray
    ee_jacobian: np.ndarray
    com_jacobian: np.ndarray
    base_angular: np.ndarray | None


def arm_kinematics(robot: FreeFlyingRobot, theta, with_base: bool = True,
                   with_com: bool = True) -> ArmKinematics:
    """:class:`ArmKinematics` at joint states ``theta`` (P, n).

    End effector and CoM from the compiled loop of :mod:`planner.model.kinematics_kernel`
    (Pinocchio one state at a time for a model it does not cover); the base's angular map from
    Pinocchio's centroidal map. ``with_com=False`` leaves ``com`` and ``com_jacobian`` zero,
    ``with_base=False`` ``base_angular`` None (the kinematic IK needs neither).
    """
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    chain = robot_chain(robot)
    if chain is None:
        return _pinocchio_kinematics(robot, theta, with_base, with_com)
    ee, ee_jac, com, com_jac = kinematics(chain, theta, with_com)
    return ArmKinematics(ee=ee, com=com, ee_jacobian=ee_jac, com_jacobian=com_jac,
                         base_angular=_base_angular(robot, theta) if with_base else None)


def _base_angular(robot: FreeFlyingRobot, theta: np.ndarray) -> np.ndarray:
    """The angular rows of ``-A_b^-1 A_m`` (eq. (2.15)) at each state (P, 3, n).

    At the identity base pose ``A_b = [[m I, -m [c]x], [0, I_G]]``
    (:func:`planner.model.coupling.twists_from_maps`), so these rows are ``-I_G^-1 A_m[3:]``: one
    Pinocchio call per state, then one batched 3x3 solve.
    """
    ag = centroidal_maps(robot, identity_base_configurations(robot, theta))
    inertia = ag[:, 3:6, 3:6]
    entries = [inertia[:, i, j, None] for i, j in _UPPER_TRIANGLE]
    angular = ag[:, 3:6, 6:]
    return -np.stack(solve_symmetric3_rows(*entries, *angular.transpose(1, 0, 2)), axis=1)


_UPPER_TRIANGLE = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _pinocchio_kinematics(robot, theta, with_base: bool, with_com: bool) -> ArmKinematics:
    """:func:`arm_kinematics` with Pinocchio, one state at a time (any joint model)."""
    model = robot.model
    data = model.createData()
    n_rows, n = theta.shape
    ee, com = np.empty((n_rows, 3)), np.zeros((n_rows, 3))
    ee_jac, com_jac = np.empty((n_rows, 3, n)), np.zeros((n_rows, 3, n))
    q = np.zeros(model.nq)
    q[6] = 1.0
    frame = robot.ee_frame_id
    for i in range(n_rows):
        q[7:] = theta[i]
        pin.computeJointJacobians(model, data, q)
        if with_com:  # from the joint Jacobians just computed
            com_jac[i] = pin.jacobianCenterOfMass(model, data, True)[:, 6:]
            com[i] = data.com[0]
        pin.updateFramePlacement(model, data, frame)
        ee[i] = data.oMf[frame].translation
        ee_jac[i] = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
    return ArmKinematics(ee=ee, com=com, ee_jacobian=ee_jac, com_jacobian=com_jac,
                         base_angular=_base_angular(robot, theta) if with_base else None)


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
        Distance of the end effector from the target at t_f [m], from that pose.
    rollouts : ndarray (P,)
        Rollouts used per row.
    """

    joints: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    miss: np.ndarray
    rollouts: np.ndarray


def _damped_step(jac: np.ndarray, residual: np.ndarray, damping) -> np.ndarray:
    """Minimum-norm damped steps ``-J^T (J J^T + d^2 I)^-1 r``: (P, 3, n) -> (P, n).

    ``damping`` scalar or (P,); the symmetric 3x3 systems are solved entry by entry (the
    adjugate). A row whose system is singular gets a zero step.
    """
    gram = jac @ jac.transpose(0, 2, 1)
    d2 = np.asarray(damping, dtype=float) ** 2
    entries = [gram[:, i, j] + (d2 if i == j else 0.0) for i, j in _UPPER_TRIANGLE]
    with np.errstate(divide="ignore", invalid="ignore"):
        weights = np.stack(solve_symmetric3_rows(*entries, *residual.T), axis=1)
    step = -np.einsum("pij,pi->pj", jac, weights)
    # a singular system (a singular J with no damping to speak of) gives no step: the row keeps
    # its iterate, and the reach iteration stops it as stalled
    return np.where(np.isfinite(step).all(axis=1, keepdims=True), step, 0.0)


def _limit_step(step: np.ndarray, largest: float = 0.5) -> np.ndarray:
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
    residual = position + kin.ee @ rotation.T - target
    norm = np.linalg.norm(residual, axis=1)
    jac = rotation @ kin.ee_jacobian
    for _ in range(iterations):
        active = np.flatnonzero((norm > tol) & (damping < 1e6))
        if active.size == 0:
            break
        step = _damped_step(jac[active], residual[active], damping[active])
        trial = np.clip(theta[active] + _limit_step(step), lower, upper)
        new = arm_kinematics(robot, trial, with_base=False, with_com=False)
        new_res = position + new.ee @ rotation.T - target
        new_norm = np.linalg.norm(new_res, axis=1)
        better = new_norm < norm[active]
        take = active[better]
        theta[take], residual[take], norm[take] = trial[better], new_res[better], new_norm[better]
        jac[take] = rotation @ new.ee_jacobian[better]
        damping[take] = np.maximum(damping[take] / 3.0, 1e-6)
        damping[active[~better]] *= 4.0
    return theta


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


class _Iterate:
    """The quasi-Newton state of :func:`reach_target`, row by row (arrays over all P rows)."""

    def __init__(self, robot, target, theta, lower, upper):
        self.robot, self.target = robot, target
        self.theta, self.lower, self.upper = theta, lower, upper
        n_rows = theta.shape[0]
        self.kin = arm_kinematics(robot, theta)
        self.rot, self.pos = np.zeros((n_rows, 3, 3)), np.zeros((n_rows, 3))
        self.residual, self.miss = np.zeros((n_rows, 3)), np.full(n_rows, np.inf)
        self.rollouts = np.zeros(n_rows, dtype=int)
        self.sensitivity = None

    def observe(self, rows, rot, pos) -> None:
        """Record the final base poses of ``rows`` at their current joints."""
        self.rot[rows], self.pos[rows] = rot, pos
        self.residual[rows] = (pos + np.einsum("pij,pj->pi", rot, self.kin.ee[rows])
                               - self.target)
        self.miss[rows] = np.linalg.norm(self.residual[rows], axis=1)
        self.rollouts[rows] += 1
        if self.sensitivity is None:  # B0: the instantaneous reaction of eq. (2.15)
            self.sensitivity = np.einsum("pij,pjk->pik", self.rot, self.kin.base_angular)

    def step(self, rows, final_pose) -> None:
        """One quasi-Newton step of ``rows``: move Theta_d, roll out, update B (Broyden)."""
        kin, rot = self.kin, self.rot[rows]
        lever = np.einsum("pij,pj->pi", rot, kin.ee[rows] - kin.com[rows])
        jac = (rot @ (kin.ee_jacobian[rows] - kin.com_jacobian[rows])
               - _skew(lever) @ self.sensitivity[rows])
        step = _limit_step(_damped_step(jac, self.residual[rows], 1e-9))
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
        new_kin = arm_kinematics(self.robot, new_theta, with_base=False)
        for name in ("ee", "com", "ee_jacobian", "com_jacobian"):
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
                 max_rollouts: int = MAX_ROLLOUTS, coarse_pose=None) -> Reach:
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
    """
    target = np.asarray(target, dtype=float)
    theta = fixed_base_ik(robot, target, *initial_pose, seeds, lower, upper)
    state = _Iterate(robot, target, theta, lower, upper)
    rows = np.arange(theta.shape[0])
    # A seed whose kinematic IK fails is a point of no branch: one rollout, for its F.
    fixed = np.linalg.norm(initial_pose[1] + state.kin.ee @ initial_pose[0].T - target, axis=1)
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
                 tol: float = REACH_TOLERANCE, max_rollouts: int = MAX_ROLLOUTS) -> Reach:
    """The quasi-Newton iteration of :func:`reach_target` from given Theta_d, no kinematic start.

    For joint angles already near the target (a few mm or less), e.g. the optimum of the refine
    stage on a cheaper rollout (:mod:`planner.solve.refine`): the minimum-norm steps move ``theta``
    only as far as the residual asks, so the plan's F barely changes. Parameters as for
    :func:`reach_target`, with ``theta`` (P, n) [rad] in place of the seeds.
    """
    theta = np.clip(np.atleast_2d(np.asarray(theta, dtype=float)), lower, upper)
    state = _Iterate(robot, np.asarray(target, dtype=float), theta.copy(), lower, upper)
    rows = np.arange(theta.shape[0])
    state.observe(rows, *final_pose(rows, state.theta))
    state.run(rows, final_pose, tol, max_rollouts - 1)
    return Reach(joints=state.theta, rotation=state.rot, position=state.pos, miss=state.miss,
                 rollouts=state.rollouts)
