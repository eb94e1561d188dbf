"""Forward kinematics and Jacobians of the arm, many joint states at once: what every caller asks.

:func:`arm_kinematics` gives, with the base at the identity pose, the end effector ``f`` and the
system centre of mass ``c`` in the base frame and their joint Jacobians (the compiled loop of
:mod:`planner.model.kinematics_kernel` on the robot's :class:`planner.model.chain.Chain`;
Pinocchio, :func:`pinocchio_kinematics`, for a model the chain does not cover), and the base's
angular reaction (the angular rows of eq. (2.15)). The IK, the exact reach, the correction and
the problem's end-effector residual read it. :func:`ee_residual` is that residual,
``p + R f - target``, for a base pose ``(R, p)``; with a target orientation (``[task]
target_orientation_wxyz``) :func:`ee_orientation` adds the end effector's rotation and angular
Jacobian and :func:`orientation_residual` the orientation error, the log of the relative
rotation (:func:`pose_residual`: both, 6 values).

Pinocchio stays the independent reference (``tests/test_kinematics_kernel.py``) and, one
configuration at a time, the source of the result's sampled trajectory
(:meth:`planner.model.robot.FreeFlyingRobot.ee_position`) and of the paper's Theta_d
(:func:`planner.model.ik.solve_ik`): those numbers are pinned bit for bit, and the kernel agrees
with Pinocchio only to rounding.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.lie import left_jacobian_inverse, rotation_vector
from planner.model.chain import robot_chain
from planner.model.coupling import (
    UPPER_TRIANGLE,
    centroidal_maps,
    identity_base_configurations,
    solve_symmetric3_rows,
)
from planner.model.kinematics_kernel import joint_placements, kinematics
from planner.model.robot import FreeFlyingRobot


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
    ee_rotation, ee_angular_jacobian : ndarray (P, 3, 3), (P, 3, n) or None
        End-effector frame attitude in the base frame and its angular velocity (base frame) per
        unit joint rate [rad/rad] (``with_orientation=True``, :func:`ee_orientation`).
    """

    ee: np.ndarray
    com: np.ndarray
    ee_jacobian: np.ndarray
    com_jacobian: np.ndarray
    base_angular: np.ndarray | None
    ee_rotation: np.ndarray | None = None
    ee_angular_jacobian: np.ndarray | None = None


def arm_kinematics(robot: FreeFlyingRobot, theta, with_base: bool = True,
                   with_com: bool = True, with_orientation: bool = False) -> ArmKinematics:
    """:class:`ArmKinematics` at joint states ``theta`` (P, n).

    End effector and CoM from the compiled loop of :mod:`planner.model.kinematics_kernel`
    (Pinocchio one state at a time for a model it does not cover); the base's angular map from
    Pinocchio's centroidal map. ``with_com=False`` leaves ``com`` and ``com_jacobian`` zero,
    ``with_base=False`` ``base_angular`` None (the kinematic IK needs neither);
    ``with_orientation=True`` adds the end effector's attitude (:func:`ee_orientation`).
    """
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    chain = robot_chain(robot)
    if chain is None:
        kin = pinocchio_kinematics(robot, theta, with_base, with_com)
    else:
        ee, ee_jac, com, com_jac = kinematics(chain, theta, with_com)
        kin = ArmKinematics(ee=ee, com=com, ee_jacobian=ee_jac, com_jacobian=com_jac,
                            base_angular=_base_angular(robot, theta) if with_base else None)
    if not with_orientation:
        return kin
    rot, jac = ee_orientation(robot, theta)
    return dataclasses.replace(kin, ee_rotation=rot, ee_angular_jacobian=jac)


def ee_orientation(robot: FreeFlyingRobot, theta) -> tuple:
    """End-effector attitude ``R_e`` (P, 3, 3) and angular Jacobian (P, 3, n), base frame.

    Base at the identity pose: ``R_e = R_j R_frame`` for the frame's parent joint j, and the
    angular Jacobian's column of a revolute joint that carries the end effector is its world
    axis (zero for a prismatic joint): Pinocchio's ``LOCAL_WORLD_ALIGNED`` angular rows. The
    joint placements come from the compiled chain
    (:func:`planner.model.kinematics_kernel.joint_placements`), Pinocchio for a model the chain
    does not cover.
    """
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    chain = robot_chain(robot)
    frame_rot = robot.model.frames[robot.ee_frame_id].placement.rotation
    if chain is None:
        return _pinocchio_orientation(robot, theta)
    rot, _ = joint_placements(chain, theta)
    f = chain.ee_joint
    ee_rot = rot[:, f] @ frame_rot
    world_axes = np.einsum("bjik,jk->bji", rot, chain.axes)
    jac = np.zeros((theta.shape[0], 3, theta.shape[1]))
    for j in range(2, chain.n_joints):
        if chain.carries[j, f] and not chain.prismatic[j]:
            jac[:, :, chain.q_index[j]] = world_axes[:, j]
    return ee_rot, jac


def _pinocchio_orientation(robot: FreeFlyingRobot, theta: np.ndarray) -> tuple:
    """:func:`ee_orientation` with Pinocchio, one state at a time (any joint model)."""
    model, frame = robot.model, robot.ee_frame_id
    data = model.createData()
    rot, jac = np.empty((theta.shape[0], 3, 3)), np.empty((theta.shape[0], 3, theta.shape[1]))
    q = np.zeros(model.nq)
    q[6] = 1.0
    for i, row in enumerate(theta):
        q[7:] = row
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacement(model, data, frame)
        rot[i] = data.oMf[frame].rotation
        jac[i] = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[3:, 6:]
    return rot, jac


def com_in_base(robot: FreeFlyingRobot, theta) -> np.ndarray:
    """The system centre of mass (P, 3) in the base frame at joint states ``theta`` (P, n) [m].

    The CoM of :func:`arm_kinematics` without its Jacobians: the bodies' levers placed by the
    joint placements of the compiled kernel, weighted by their masses.
    """
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    chain = robot_chain(robot)
    if chain is None:
        return arm_kinematics(robot, theta, with_base=False).com
    rot, pos = joint_placements(chain, theta)
    bodies = np.einsum("bjik,jk->bji", rot, chain.levers) + pos
    return np.einsum("bji,j->bi", bodies, chain.masses) / chain.total_mass


def _base_angular(robot: FreeFlyingRobot, theta: np.ndarray) -> np.ndarray:
    """The angular rows of ``-A_b^-1 A_m`` (eq. (2.15)) at each state (P, 3, n).

    At the identity base pose ``A_b = [[m I, -m [c]x], [0, I_G]]``
    (:func:`planner.model.coupling.twists_from_maps`), so these rows are ``-I_G^-1 A_m[3:]``: one
    Pinocchio call per state, then one batched 3x3 solve.
    """
    ag = centroidal_maps(robot, identity_base_configurations(robot, theta))
    inertia = ag[:, 3:6, 3:6]
    entries = [inertia[:, i, j, None] for i, j in UPPER_TRIANGLE]
    angular = ag[:, 3:6, 6:]
    return -np.stack(solve_symmetric3_rows(*entries, *angular.transpose(1, 0, 2)), axis=1)


def pinocchio_kinematics(robot, theta, with_base: bool, with_com: bool) -> ArmKinematics:
    """:func:`arm_kinematics` with Pinocchio, one state at a time (any joint model).

    The fallback for a model :func:`planner.model.chain.chain_arrays` does not cover, and the
    independent reference the kernel is tested against.
    """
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


def ee_residual(rotation, position, ee_in_base, target) -> np.ndarray:
    """End-effector residual ``p + R f - target`` (P, 3) [m] for base poses ``(R, p)``.

    Parameters
    ----------
    rotation : ndarray (3, 3) or (P, 3, 3)
        Base attitude (base to inertial frame): one for every row, or one per row.
    position : ndarray (3,) or (P, 3)
        Base position in the inertial frame [m].
    ee_in_base : ndarray (P, 3)
        End-effector positions in the base frame, ``f`` of :func:`arm_kinematics` [m].
    target : array_like (3,)
        End-effector target in the inertial frame [m].

    A shared rotation is applied as one matrix product, per-row ones by ``einsum``: the two round
    differently, and each is the one its caller has always used (the plans are pinned bit for
    bit).
    """
    if np.ndim(rotation) == 2:
        return position + ee_in_base @ np.asarray(rotation).T - target
    return position + np.einsum("pij,pj->pi", rotation, ee_in_base) - target


def orientation_residual(rotation, ee_rotation, target_rotation) -> np.ndarray:
    """Orientation error ``log(R R_e R_t^T)`` (P, 3) [rad], a rotation vector (inertial frame).

    Parameters
    ----------
    rotation : ndarray (3, 3) or (P, 3, 3)
        Base attitude (base to inertial frame).
    ee_rotation : ndarray (P, 3, 3)
        End-effector attitude in the base frame (:func:`ee_orientation`).
    target_rotation : ndarray (3, 3)
        The target attitude of the end-effector frame in the inertial frame.

    Its norm is the angle between the end-effector frame and the target frame.
    """
    return rotation_vector(np.asarray(rotation) @ ee_rotation @ np.asarray(target_rotation).T)


def pose_residual(rotation, position, kin: ArmKinematics, target, target_rotation=None):
    """``[p + R f - target, log(R R_e R_t^T)]`` (P, 6), or the position part (P, 3) alone.

    The residual exact reach drives to zero: :func:`ee_residual`, then with a target attitude
    ``target_rotation`` (3, 3) :func:`orientation_residual` (``kin`` with its orientation).
    """
    residual = ee_residual(rotation, position, kin.ee, target)
    if target_rotation is None:
        return residual
    return np.concatenate([residual, orientation_residual(rotation, kin.ee_rotation,
                                                          target_rotation)], axis=1)


def orientation_jacobian(error, angular) -> np.ndarray:
    """Rows (P, 3, n) of the orientation error's Jacobian: ``J_l^-1(e) angular``.

    ``error`` (P, 3) is :func:`orientation_residual`; ``angular`` (P, 3, n) the inertial angular
    velocity of the end-effector frame per unit joint rate (``R J_w`` with the base held; with
    the base's own turn added under exact reach). :func:`planner.core.lie.left_jacobian_inverse`
    maps it to the change of the error's rotation vector.
    """
    return left_jacobian_inverse(error) @ angular
