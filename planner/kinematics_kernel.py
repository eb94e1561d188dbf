"""End effector and centre of mass with their Jacobians, many joint states, one compiled loop.

:func:`planner.reach.arm_kinematics` asks Pinocchio for them one state at a time (joint
Jacobians, CoM Jacobian, frame placement and frame Jacobian: four binding calls and their
arrays per state, about 5 us); the exact reach's iterations need them for every plan at every
step. For a chain of 1-DoF revolute or prismatic joints on the free flyer (every arm here) they
are a few products once the joint placements are known: with ``a_j`` the world axis and ``p_j``
the origin of joint j,

- the end-effector Jacobian column is ``a_j x (f - p_j)`` (revolute) or ``a_j`` (prismatic)
  for the joints that carry the end effector (Pinocchio's ``LOCAL_WORLD_ALIGNED`` linear rows);
- the CoM is ``sum_k m_k c_k / M`` and its Jacobian column ``sum_k m_k a_j x (c_k - p_j) / M``
  over the bodies k that joint j carries (or ``a_j sum_k m_k / M``, prismatic).

:func:`kinematics` computes them with the base at the identity pose;
``tests/test_kinematics_kernel.py`` checks them against Pinocchio to 1e-12 on every arm, an
unaligned, a negative and a prismatic axis included. :func:`kinematics_arrays` returns None for
a model it does not cover (the caller keeps Pinocchio).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin

from .compiled import CACHE, kernel_array


@dataclass(frozen=True, eq=False)
class KinematicsArrays:
    """A model's chain as flat arrays.

    Joints 2 .. J - 1 as in :mod:`planner.proxy_kernel`, plus each body's mass and CoM lever,
    ``carries[j, k]`` (joint j moves body k) and the end effector's parent joint and placement.
    """

    parents: np.ndarray
    q_index: np.ndarray
    prismatic: np.ndarray
    axes: np.ndarray
    fixed_rotation: np.ndarray
    fixed_translation: np.ndarray
    masses: np.ndarray
    levers: np.ndarray
    carries: np.ndarray
    ee_joint: int
    ee_rotation: np.ndarray
    ee_translation: np.ndarray
    total_mass: float


def kinematics_arrays(model: pin.Model, ee_frame_id: int) -> KinematicsArrays | None:
    """The arrays of ``model`` (a free flyer, then 1-DoF revolute/prismatic joints), or None."""
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
        return None
    axes = np.zeros((model.njoints, 3))
    prismatic = np.zeros(model.njoints, dtype=np.int64)
    q_index = np.zeros(model.njoints, dtype=np.int64)
    for j in range(2, model.njoints):
        joint = model.joints[j]
        short = joint.shortname()
        if joint.nq != 1 or joint.nv != 1:
            return None
        if short[:11] in ("JointModelR", "JointModelP") and short[11:] in ("X", "Y", "Z"):
            axes[j, "XYZ".index(short[11:])] = 1.0
            prismatic[j] = short[10] == "P"
        elif short in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
            axes[j] = np.asarray(joint.extract().axis, dtype=float)
            prismatic[j] = short.startswith("JointModelPrismatic")
        else:
            return None
        q_index[j] = joint.idx_q - 7
    parents = np.array([model.parents[j] for j in range(model.njoints)], dtype=np.int64)
    carries = np.zeros((model.njoints, model.njoints), dtype=np.bool_)
    for k in range(1, model.njoints):
        j = k
        while j > 0:
            carries[j, k] = True
            j = parents[j]
    frame = model.frames[ee_frame_id]
    return KinematicsArrays(
        parents=parents, q_index=q_index, prismatic=prismatic, axes=axes,
        fixed_rotation=np.array([model.jointPlacements[j].rotation
                                 for j in range(model.njoints)]),
        fixed_translation=np.array([model.jointPlacements[j].translation
                                    for j in range(model.njoints)]),
        masses=np.array([model.inertias[j].mass for j in range(model.njoints)]),
        levers=np.array([model.inertias[j].lever for j in range(model.njoints)]),
        carries=carries, ee_joint=int(frame.parentJoint),
        ee_rotation=np.array(frame.placement.rotation),
        ee_translation=np.array(frame.placement.translation),
        total_mass=float(pin.computeTotalMass(model)))


def kinematics(arrays: KinematicsArrays, theta: np.ndarray, with_com: bool = True) -> tuple:
    """``(ee (P, 3), ee_jacobian (P, 3, n), com (P, 3), com_jacobian (P, 3, n))`` at ``theta``.

    Base at the identity pose; ``with_com=False`` leaves the CoM parts zero.
    """
    theta = kernel_array(np.atleast_2d(theta))
    rows, n = theta.shape
    ee, com = np.empty((rows, 3)), np.zeros((rows, 3))
    ee_jac, com_jac = np.empty((rows, 3, n)), np.zeros((rows, 3, n))
    joints = arrays.parents.size
    _kinematics(theta, arrays.parents, arrays.q_index, arrays.prismatic, arrays.axes,
                arrays.fixed_rotation, arrays.fixed_translation, arrays.masses, arrays.levers,
                arrays.carries, arrays.ee_joint, arrays.ee_rotation, arrays.ee_translation,
                arrays.total_mass, bool(with_com), np.zeros((joints, 3, 3)),
                np.zeros((joints, 3)), np.zeros((joints, 3)), np.zeros((joints, 3)), ee, ee_jac,
                com, com_jac)
    return ee, ee_jac, com, com_jac


@numba.njit(cache=CACHE)
def _kinematics(theta, parents, q_index, prismatic, axes, fixed_rotation, fixed_translation,
                masses, levers, carries, ee_joint, ee_rotation, ee_translation, total_mass,
                with_com, rot, pos, world_axes, centres, ee, ee_jac,
                com, com_jac):  # pragma: no cover - compiled
    for i in range(3):
        rot[0, i, i] = rot[1, i, i] = 1.0
    joints = parents.size
    for s in range(theta.shape[0]):
        _placements(theta[s], parents, q_index, prismatic, axes, fixed_rotation,
                    fixed_translation, rot, pos)
        for j in range(joints):
            for i in range(3):
                world_axes[j, i] = (rot[j, i, 0] * axes[j, 0] + rot[j, i, 1] * axes[j, 1]
                                    + rot[j, i, 2] * axes[j, 2])
                centres[j, i] = pos[j, i] + (rot[j, i, 0] * levers[j, 0] + rot[j, i, 1]
                                             * levers[j, 1] + rot[j, i, 2] * levers[j, 2])
        f = ee_joint
        for i in range(3):
            ee[s, i] = pos[f, i] + (rot[f, i, 0] * ee_translation[0] + rot[f, i, 1]
                                    * ee_translation[1] + rot[f, i, 2] * ee_translation[2])
        for j in range(2, joints):
            c = q_index[j]
            _column(world_axes[j], pos[j], ee[s], prismatic[j], carries[j, f], 1.0,
                    ee_jac[s], c)
            if not with_com:
                continue
            for k in range(1, joints):
                if carries[j, k]:
                    _add_column(world_axes[j], pos[j], centres[k], prismatic[j],
                                masses[k] / total_mass, com_jac[s], c)
        if with_com:
            for i in range(3):
                acc = 0.0
                for k in range(1, joints):
                    acc += masses[k] * centres[k, i]
                com[s, i] = acc / total_mass


@numba.njit(cache=CACHE)
def _column(axis, origin, point, prismatic, carried, weight, jac, c):  # pragma: no cover
    """Set column ``c`` of ``jac`` (3, n) to the velocity of ``point`` per unit joint rate."""
    for i in range(3):
        jac[i, c] = 0.0
    if carried:
        _add_column(axis, origin, point, prismatic, weight, jac, c)


@numba.njit(cache=CACHE)
def _add_column(axis, origin, point, prismatic, weight, jac, c):  # pragma: no cover
    """Add ``weight`` times that velocity (``a x (point - origin)``, or ``a``) to column c."""
    if prismatic:
        for i in range(3):
            jac[i, c] += weight * axis[i]
        return
    d0, d1, d2 = point[0] - origin[0], point[1] - origin[1], point[2] - origin[2]
    jac[0, c] += weight * (axis[1] * d2 - axis[2] * d1)
    jac[1, c] += weight * (axis[2] * d0 - axis[0] * d2)
    jac[2, c] += weight * (axis[0] * d1 - axis[1] * d0)


@numba.njit(cache=CACHE)
def _placements(q, parents, q_index, prismatic, axes, fixed_rotation, fixed_translation, rot,
                pos):  # pragma: no cover - compiled
    """``oMi[j] = oMi[parent] M_j exp(axis q_j)`` for one state (Rodrigues for any axis)."""
    for j in range(2, parents.size):
        p = parents[j]
        for i in range(3):
            pos[j, i] = pos[p, i] + (rot[p, i, 0] * fixed_translation[j, 0] + rot[p, i, 1]
                                     * fixed_translation[j, 1] + rot[p, i, 2]
                                     * fixed_translation[j, 2])
        angle = q[q_index[j]]
        x, y, z = axes[j, 0], axes[j, 1], axes[j, 2]
        if prismatic[j]:
            sn, vc = 0.0, 0.0
        else:
            sn, vc = np.sin(angle), 1.0 - np.cos(angle)
        e = ((1.0 - vc * (y * y + z * z), vc * x * y - sn * z, vc * x * z + sn * y),
             (vc * x * y + sn * z, 1.0 - vc * (x * x + z * z), vc * y * z - sn * x),
             (vc * x * z - sn * y, vc * y * z + sn * x, 1.0 - vc * (x * x + y * y)))
        for i in range(3):
            f0 = (rot[p, i, 0] * fixed_rotation[j, 0, 0] + rot[p, i, 1] * fixed_rotation[j, 1, 0]
                  + rot[p, i, 2] * fixed_rotation[j, 2, 0])
            f1 = (rot[p, i, 0] * fixed_rotation[j, 0, 1] + rot[p, i, 1] * fixed_rotation[j, 1, 1]
                  + rot[p, i, 2] * fixed_rotation[j, 2, 1])
            f2 = (rot[p, i, 0] * fixed_rotation[j, 0, 2] + rot[p, i, 1] * fixed_rotation[j, 1, 2]
                  + rot[p, i, 2] * fixed_rotation[j, 2, 2])
            for k in range(3):
                rot[j, i, k] = f0 * e[0][k] + f1 * e[1][k] + f2 * e[2][k]
            if prismatic[j]:
                pos[j, i] += (f0 * x + f1 * y + f2 * z) * angle
