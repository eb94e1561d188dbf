"""End effector and centre of mass with their Jacobians, many joint states, one compiled loop.

Pinocchio gives them one state at a time (:func:`planner.model.kinematics.pinocchio_kinematics`:
joint Jacobians, CoM Jacobian, frame placement and frame Jacobian, four binding calls and their
arrays per state); the exact reach's iterations need them for every plan at every step. For a
chain of 1-DoF revolute or prismatic joints on the free flyer (every arm here) they are a few
products once the joint placements are known: with ``a_j`` the world axis and ``p_j``
the origin of joint j,

- the end-effector Jacobian column is ``a_j x (f - p_j)`` (revolute) or ``a_j`` (prismatic)
  for the joints that carry the end effector (Pinocchio's ``LOCAL_WORLD_ALIGNED`` linear rows);
- the CoM is ``sum_k m_k c_k / M`` and its Jacobian column ``sum_k m_k a_j x (c_k - p_j) / M``
  over the bodies k that joint j carries (or ``a_j sum_k m_k / M``, prismatic).

The kernels read the chain as the flat arrays of :class:`planner.model.chain.Chain`. The joint
placements themselves, :func:`block_placements` (a block of states at once, states innermost, so
its loops vectorize), are shared with the capsule proxy (:mod:`planner.collision.proxy_kernel`).
:func:`kinematics` computes them with the base at the identity pose;
``tests/test_kinematics_kernel.py`` checks them against Pinocchio to 1e-12 on every arm, an
unaligned, a negative and a prismatic axis included. A model that
:func:`planner.model.chain.chain_arrays` does not cover keeps Pinocchio (the caller's fallback).

Reference twins (the convention of :mod:`planner.core.compiled`):

- :func:`planner.model.kinematics.arm_kinematics` runs :func:`kinematics`; twin Pinocchio, one
  state at a time: :func:`planner.model.kinematics.pinocchio_kinematics` (the same arguments);
  ``tests/test_kinematics_kernel.py``.
- :func:`block_placements` is run by :mod:`planner.collision.proxy_kernel`: checked through
  :func:`planner.collision.proxy.reference_distances`; ``tests/test_proxy_kernel.py``.
"""

from __future__ import annotations

import numba
import numpy as np

from planner.core.compiled import CACHE, kernel_array
from planner.model.chain import Chain

#: Joint states whose placements are computed together (:func:`block_placements`).
BLOCK = 32


def kinematics(chain: Chain, theta: np.ndarray, with_com: bool = True) -> tuple:
    """``(ee (P, 3), ee_jacobian (P, 3, n), com (P, 3), com_jacobian (P, 3, n))`` at ``theta``.

    Base at the identity pose; ``with_com=False`` leaves the CoM parts zero.
    """
    theta = kernel_array(np.atleast_2d(theta))
    rows, n = theta.shape
    ee, com = np.empty((rows, 3)), np.zeros((rows, 3))
    ee_jac, com_jac = np.empty((rows, 3, n)), np.zeros((rows, 3, n))
    joints, block = chain.parents.size, max(1, min(BLOCK, rows))
    rot = np.zeros((joints, 3, 3, block))
    rot[:2] = np.eye(3)[None, :, :, None]  # the universe and the free flyer: identity
    scratch = (rot, np.zeros((joints, 3, block)), np.empty((3, 3, block)), np.empty(block),
               np.empty(block), np.zeros((joints, 3)), np.zeros((joints, 3)))
    _kinematics(theta, chain.parents, chain.q_index, chain.prismatic, chain.aligned,
                chain.axes, chain.fixed_rotation, chain.fixed_translation, chain.masses,
                chain.levers, chain.carries, chain.ee_joint, chain.ee_translation,
                chain.total_mass, bool(with_com), scratch, ee, ee_jac, com, com_jac)
    return ee, ee_jac, com, com_jac


def joint_placements(chain: Chain, theta: np.ndarray) -> tuple:
    """Placements of every joint with the base at the identity pose, at states theta (B, n).

    ``oMi[j] = oMi[parent] M_j exp(axis theta_j)`` (:func:`block_placements`). Returns rotations
    (B, J, 3, 3) and translations (B, J, 3), J = ``chain.n_joints``; entries 0 (universe) and 1
    (the base) are the identity.
    """
    theta = kernel_array(np.atleast_2d(theta))
    rows, joints = theta.shape[0], chain.n_joints
    block = max(1, min(BLOCK, rows))
    rot = np.zeros((joints, 3, 3, block))
    rot[:2] = np.eye(3)[None, :, :, None]
    scratch = (rot, np.zeros((joints, 3, block)), np.empty((3, 3, block)), np.empty(block),
               np.empty(block))
    out_rot, out_pos = np.empty((rows, joints, 3, 3)), np.empty((rows, joints, 3))
    _placements(theta, chain.parents, chain.q_index, chain.prismatic, chain.aligned,
                chain.fixed_rotation, chain.fixed_translation, chain.axes, scratch, out_rot,
                out_pos)
    return out_rot, out_pos


@numba.njit(cache=CACHE)
def _placements(theta, parents, q_index, prismatic, aligned, fixed_rotation, fixed_translation,
                axes, scratch, out_rot, out_pos):  # pragma: no cover - compiled
    rot, pos, r_fixed, sines, cosines = scratch
    block = sines.size
    for first in range(0, theta.shape[0], block):
        count = min(block, theta.shape[0] - first)
        block_placements(theta, first, count, parents, q_index, prismatic, aligned,
                         fixed_rotation, fixed_translation, axes, rot, pos, r_fixed, sines,
                         cosines)
        for s in range(count):
            for j in range(parents.size):
                for i in range(3):
                    out_pos[first + s, j, i] = pos[j, i, s]
                    for k in range(3):
                        out_rot[first + s, j, i, k] = rot[j, i, k, s]


@numba.njit(cache=CACHE)
def _kinematics(theta, parents, q_index, prismatic, aligned, axes, fixed_rotation,
                fixed_translation, masses, levers, carries, ee_joint, ee_translation,
                total_mass, with_com, scratch, ee, ee_jac, com,
                com_jac):  # pragma: no cover - compiled
    rot, pos, r_fixed, sines, cosines, world_axes, centres = scratch
    joints, f, block = parents.size, ee_joint, sines.size
    for first in range(0, theta.shape[0], block):
        count = min(block, theta.shape[0] - first)
        block_placements(theta, first, count, parents, q_index, prismatic, aligned,
                         fixed_rotation, fixed_translation, axes, rot, pos, r_fixed, sines,
                         cosines)
        for b in range(count):
            s = first + b
            for j in range(joints):
                for i in range(3):
                    world_axes[j, i] = (rot[j, i, 0, b] * axes[j, 0] + rot[j, i, 1, b]
                                        * axes[j, 1] + rot[j, i, 2, b] * axes[j, 2])
                    centres[j, i] = pos[j, i, b] + (rot[j, i, 0, b] * levers[j, 0]
                                                    + rot[j, i, 1, b] * levers[j, 1]
                                                    + rot[j, i, 2, b] * levers[j, 2])
            for i in range(3):
                ee[s, i] = pos[f, i, b] + (rot[f, i, 0, b] * ee_translation[0] + rot[f, i, 1, b]
                                           * ee_translation[1] + rot[f, i, 2, b]
                                           * ee_translation[2])
            for j in range(2, joints):
                _column(world_axes[j], pos[j, :, b], ee[s], prismatic[j], carries[j, f], 1.0,
                        ee_jac[s], q_index[j])
                if with_com:
                    for k in range(1, joints):
                        if carries[j, k]:
                            _add_column(world_axes[j], pos[j, :, b], centres[k], prismatic[j],
                                        masses[k] / total_mass, com_jac[s], q_index[j])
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
def block_placements(theta, first, count, parents, q_index, prismatic, aligned,
                     fixed_rotation, fixed_translation, axes, rot, pos, r_fixed, sines,
                     cosines):  # pragma: no cover - compiled
    """Joint placements of states ``first .. first + count`` at the identity base.

    ``oMi[j] = oMi[parent] M_j exp(axis q_j)``, with the block's states along the last axis of
    ``rot`` (J, 3, 3, block) and ``pos`` (J, 3, block); ``r_fixed``, ``sines``, ``cosines`` are
    scratch space.
    """
    for j in range(2, parents.size):
        p = parents[j]
        for i in range(3):
            t0, t1, t2 = fixed_translation[j, 0], fixed_translation[j, 1], fixed_translation[j, 2]
            for s in range(count):
                pos[j, i, s] = pos[p, i, s] + (rot[p, i, 0, s] * t0 + rot[p, i, 1, s] * t1
                                               + rot[p, i, 2, s] * t2)
            for k in range(3):
                f0, f1, f2 = fixed_rotation[j, 0, k], fixed_rotation[j, 1, k], \
                    fixed_rotation[j, 2, k]
                for s in range(count):
                    r_fixed[i, k, s] = (rot[p, i, 0, s] * f0 + rot[p, i, 1, s] * f1
                                        + rot[p, i, 2, s] * f2)
        column = q_index[j]
        x, y, z = axes[j, 0], axes[j, 1], axes[j, 2]
        if prismatic[j]:
            for i in range(3):
                for s in range(count):
                    for k in range(3):
                        rot[j, i, k, s] = r_fixed[i, k, s]
                    pos[j, i, s] += (r_fixed[i, 0, s] * x + r_fixed[i, 1, s] * y
                                     + r_fixed[i, 2, s] * z) * theta[first + s, column]
            continue
        a = aligned[j]
        if a >= 0:  # the axis is +-e_a: exp(K angle) mixes two columns only
            u, v = (a + 1) % 3, (a + 2) % 3
            sign = x + y + z
            for s in range(count):
                sines[s] = np.sin(theta[first + s, column]) * sign
                cosines[s] = np.cos(theta[first + s, column])
            for i in range(3):
                for s in range(count):
                    fu, fv = r_fixed[i, u, s], r_fixed[i, v, s]
                    rot[j, i, a, s] = r_fixed[i, a, s]
                    rot[j, i, u, s] = cosines[s] * fu + sines[s] * fv
                    rot[j, i, v, s] = cosines[s] * fv - sines[s] * fu
            continue
        for s in range(count):
            angle = theta[first + s, column]
            sn, vc = np.sin(angle), 1.0 - np.cos(angle)
            # Rodrigues: exp(K angle) = I + sin K + (1 - cos) K^2 for the unit axis's K
            e00, e11, e22 = 1.0 - vc * (y * y + z * z), 1.0 - vc * (x * x + z * z), \
                1.0 - vc * (x * x + y * y)
            e01, e10 = vc * x * y - sn * z, vc * x * y + sn * z
            e02, e20 = vc * x * z + sn * y, vc * x * z - sn * y
            e12, e21 = vc * y * z - sn * x, vc * y * z + sn * x
            for i in range(3):
                a0, a1, a2 = r_fixed[i, 0, s], r_fixed[i, 1, s], r_fixed[i, 2, s]
                rot[j, i, 0, s] = a0 * e00 + a1 * e10 + a2 * e20
                rot[j, i, 1, s] = a0 * e01 + a1 * e11 + a2 * e21
                rot[j, i, 2, s] = a0 * e02 + a1 * e12 + a2 * e22
