"""Base/arm momentum coupling from Pinocchio's centroidal momentum matrix, equation by equation.

With zero total momentum, ``A_g(q) v = 0`` splits as ``A_b v_base + A_m theta_dot = 0``, so the
base twist is ``v_base = -A_b^{-1} A_m theta_dot = J_b(theta) theta_dot``. The base twist is
expressed in the base link frame (Pinocchio's free-flyer convention). ``A_g`` is expressed at the
system centre of mass with inertial axes; rotating or moving the base rotates both blocks alike, so
``J_b`` depends on the joint angles only and is computed with the base at the identity pose.

The readable, equation-level API: :func:`base_twists`, :func:`base_jacobian` (eq. (2.15)) and
:func:`generalized_jacobian` (eq. (2.17)), one joint state per Pinocchio call. The rollout's
batched engine, several states per call, is :mod:`planner.dynamics.grouped`.
"""

from __future__ import annotations

import threading
from itertools import repeat

import numpy as np
import pinocchio as pin

from planner.core.lie import IDENTITY_WXYZ, wxyz_to_xyzw
from planner.model.robot import FreeFlyingRobot


def identity_base_configurations(robot: FreeFlyingRobot, theta: np.ndarray) -> np.ndarray:
    """Return configurations (N, nq) with the base at the identity pose and joints ``theta``."""
    theta = np.asarray(theta, dtype=float).reshape(-1, robot.n_joints)
    q = np.zeros((theta.shape[0], robot.model.nq))
    q[:, 3:7] = wxyz_to_xyzw(IDENTITY_WXYZ)
    q[:, 7:] = theta
    return q


#: Rows per block of :func:`centroidal_maps` (the reusable row buffer holds this many).
_BLOCK_ROWS = 1 << 14


class _RowBuffers(threading.local):
    """Per-thread reusable configuration buffers and the list of their row views, by width.

    A row view costs about as much to create as a tenth of a ``computeCentroidalMap`` call;
    making them once and copying each batch into the buffer saves that on every call.
    """

    def __init__(self):
        self.by_width = {}

    def blocks(self, q: np.ndarray):
        """Yield, block by block, row views of a buffer holding consecutive rows of ``q``.

        Each block overwrites the buffer: consume it before asking for the next.
        """
        n_rows, width = q.shape
        if width not in self.by_width:
            buffer = np.empty((_BLOCK_ROWS, width))
            self.by_width[width] = (buffer, list(buffer))
        buffer, views = self.by_width[width]
        for start in range(0, n_rows, _BLOCK_ROWS):
            block = q[start:start + _BLOCK_ROWS]
            buffer[:block.shape[0]] = block
            yield views if block.shape[0] == _BLOCK_ROWS else views[:block.shape[0]]


_ROW_BUFFERS = _RowBuffers()


def row_blocks(q: np.ndarray):
    """Row views of ``q`` (N, width), block by block, in a reused per-thread buffer.

    Each block overwrites the buffer: consume it before asking for the next.
    """
    return _ROW_BUFFERS.blocks(q)


def centroidal_maps(robot: FreeFlyingRobot, q: np.ndarray, data: pin.Data | None = None):
    """Evaluate ``A_g(q)`` at each row of ``q`` (N, nq); returns (N, 6, 6 + n)."""
    model = robot.model
    data = model.createData() if data is None else data
    q = np.asarray(q, dtype=float)
    centroidal_map = pin.computeCentroidalMap
    # One binding call per row, each returning a fresh (6, nv) array; joining their bytes is the
    # cheapest way to stack them (np.array or np.concatenate of the list cost more, see
    # bench/rollout.py). A block is consumed before the next overwrites the row buffer.
    maps = [np.frombuffer(bytearray().join(map(centroidal_map, repeat(model), repeat(data),
                                               rows)), dtype=float)
            for rows in row_blocks(q)]
    if not maps:
        return np.empty((0, 6, model.nv))
    return (maps[0] if len(maps) == 1 else np.concatenate(maps)).reshape(q.shape[0], 6,
                                                                          model.nv)


#: The entries ``(i, j)`` of a symmetric 3x3 matrix that :func:`solve_symmetric3_rows` takes.
UPPER_TRIANGLE = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def solve_symmetric3_rows(a00, a01, a02, a11, a12, a22, b0, b1, b2):
    """Adjugate solve of a symmetric 3x3 system given entry by entry (arrays of one shape)."""
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    return ((c00 * b0 + c01 * b1 + c02 * b2) / det, (c01 * b0 + c11 * b1 + c12 * b2) / det,
            (c02 * b0 + c12 * b1 + c22 * b2) / det)


def _base_block_entries(nv: int) -> list:
    """Flat indices (in a row-major 6 x nv map) of I_G's upper triangle, then A_b[:3, 3:6]."""
    inertia = [(3, 3), (3, 4), (3, 5), (4, 4), (4, 5), (5, 5)]
    coupling = [(i, j) for i in range(3) for j in range(3, 6)]
    return [i * nv + j for i, j in inertia + coupling]


def twists_from_maps(ag: np.ndarray, theta_dot: np.ndarray, mass: float,
                     momentum: np.ndarray | None = None) -> np.ndarray:
    """Solve ``A_b xi = -A_m theta_dot`` for maps ``ag`` (N, 6, 6 + n) at the identity base pose.

    There ``A_b = [[m I, -m [c]x], [0, I_G]]`` (c: CoM in the base frame, I_G: the system's
    inertia about its CoM), so the angular part comes from one symmetric 3x3 solve and the linear
    part follows: ``omega = -I_G^-1 h_ang``, ``v = -(h_lin + A_b[:3, 3:] omega) / m``.
    With ``momentum`` (N, 6), the system momentum ``[P; L]`` of each state in base-frame axes
    (L about the system CoM), ``A_b xi = momentum - A_m theta_dot`` (``h`` less the momentum).
    Returns (N, 6).
    """
    n_nodes, _, nv = ag.shape
    # C-contiguous operands: einsum's kernel (and so its rounding) depends on the layout.
    ag = np.ascontiguousarray(ag)
    theta_dot = np.ascontiguousarray(theta_dot, dtype=float)
    h = np.einsum("kij,kj->ki", ag[:, :, 6:], theta_dot).T  # A_m theta_dot, (6, N)
    if momentum is not None:
        h = h - np.asarray(momentum, dtype=float).reshape(n_nodes, 6).T
    # The entries of A_b used below, gathered once into contiguous rows: I_G (upper
    # triangle) then A_b[:3, 3:6] row by row.
    rows = ag.reshape(n_nodes, 6 * nv).T[_base_block_entries(nv)]
    omega = solve_symmetric3_rows(*rows[:6], -h[3], -h[4], -h[5])
    lin = rows[6:]
    out = np.empty((6, n_nodes))
    for i in range(3):
        out[i] = -(h[i] + (lin[3 * i] * omega[0] + lin[3 * i + 1] * omega[1]
                           + lin[3 * i + 2] * omega[2])) / mass
        out[3 + i] = omega[i]
    return out.T


def base_twists(robot: FreeFlyingRobot, theta, theta_dot, data: pin.Data | None = None,
                momentum=None):
    """Base twists ``[v, omega]`` in the base frame for joint states (..., n); returns (..., 6).

    One ``computeCentroidalMap`` call per joint state, then all solves in one vectorized pass.
    ``momentum`` (..., 6), optional: the system momentum ``[P; L]`` in base-frame axes (L about
    the system CoM), zero by default: ``v_base = A_b^-1 (h - A_m theta_dot)``.
    """
    theta = np.asarray(theta, dtype=float)
    theta_dot = np.asarray(theta_dot, dtype=float)
    lead = theta.shape[:-1]
    ag = centroidal_maps(robot, identity_base_configurations(robot, theta), data)
    xi = twists_from_maps(ag, theta_dot.reshape(-1, robot.n_joints), robot.total_mass,
                          None if momentum is None else np.reshape(momentum, (-1, 6)))
    return xi.reshape(lead + (6,))


def base_jacobian(robot: FreeFlyingRobot, theta, data: pin.Data | None = None) -> np.ndarray:
    """``J_b(theta)`` (6, n): base twist in the base frame per unit joint rate (eq. (2.15))."""
    ag = centroidal_maps(robot, identity_base_configurations(robot, theta), data)[0]
    return -np.linalg.solve(ag[:, :6], ag[:, 6:])


def generalized_jacobian(robot: FreeFlyingRobot, q, data: pin.Data | None = None) -> np.ndarray:
    """The generalized Jacobian ``J*`` (6, n) of eq. (2.17) at configuration ``q``.

    ``[v_e; omega_e] = J* theta_dot`` for a system with zero momentum, with the end-effector
    velocity (linear velocity of the end-effector frame origin, angular velocity) expressed in
    the inertial frame.
    """
    model = robot.model
    data = model.createData() if data is None else data
    q = np.asarray(q, dtype=float)
    ag = pin.computeCentroidalMap(model, data, q).copy()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jac = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    coupling = -np.linalg.solve(ag[:, :6], ag[:, 6:])
    return jac[:, 6:] + jac[:, :6] @ coupling
