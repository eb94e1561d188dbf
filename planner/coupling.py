"""Base/arm momentum coupling from Pinocchio's centroidal momentum matrix.

With zero total momentum, ``A_g(q) v = 0`` splits as ``A_b v_base + A_m theta_dot = 0``, so the
base twist is ``v_base = -A_b^{-1} A_m theta_dot = J_b(theta) theta_dot``. The base twist is
expressed in the base link frame (Pinocchio's free-flyer convention). ``A_g`` is expressed at the
system centre of mass with inertial axes; rotating or moving the base rotates both blocks alike, so
``J_b`` depends on the joint angles only and is computed with the base at the identity pose.
"""

from __future__ import annotations

import threading
from itertools import repeat

import numpy as np
import pinocchio as pin

from .robot import FreeFlyingRobot


def identity_base_configurations(robot: FreeFlyingRobot, theta: np.ndarray) -> np.ndarray:
    """Return configurations (N, nq) with the base at the identity pose and joints ``theta``."""
    theta = np.asarray(theta, dtype=float).reshape(-1, robot.n_joints)
    q = np.zeros((theta.shape[0], robot.model.nq))
    q[:, 6] = 1.0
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
            for rows in _ROW_BUFFERS.blocks(q)]
    if not maps:
        return np.empty((0, 6, model.nv))
    return (maps[0] if len(maps) == 1 else np.concatenate(maps)).reshape(q.shape[0], 6,
                                                                          model.nv)


def _solve_symmetric3_rows(a00, a01, a02, a11, a12, a22, b0, b1, b2):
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


def twists_from_maps(ag: np.ndarray, theta_dot: np.ndarray, mass: float) -> np.ndarray:
    """Solve ``A_b xi = -A_m theta_dot`` for maps ``ag`` (N, 6, 6 + n) at the identity base pose.

    There ``A_b = [[m I, -m [c]x], [0, I_G]]`` (c: CoM in the base frame, I_G: the system's
    inertia about its CoM), so the angular part comes from one symmetric 3x3 solve and the linear
    part follows: ``omega = -I_G^-1 h_ang``, ``v = -(h_lin + A_b[:3, 3:] omega) / m``.
    Returns (N, 6).
    """
    n_nodes, _, nv = ag.shape
    # C-contiguous operands: einsum's kernel (and so its rounding) depends on the layout.
    ag = np.ascontiguousarray(ag)
    theta_dot = np.ascontiguousarray(theta_dot, dtype=float)
    h = np.einsum("kij,kj->ki", ag[:, :, 6:], theta_dot).T  # A_m theta_dot, (6, N)
    # The entries of A_b used below, gathered once into contiguous rows: I_G (upper
    # triangle) then A_b[:3, 3:6] row by row.
    rows = ag.reshape(n_nodes, 6 * nv).T[_base_block_entries(nv)]
    omega = _solve_symmetric3_rows(*rows[:6], -h[3], -h[4], -h[5])
    lin = rows[6:]
    out = np.empty((6, n_nodes))
    for i in range(3):
        out[i] = -(h[i] + (lin[3 * i] * omega[0] + lin[3 * i + 1] * omega[1]
                           + lin[3 * i + 2] * omega[2])) / mass
        out[3 + i] = omega[i]
    return out.T


#: Joint states per ``computeCentroidalMap`` call in :func:`trajectory_twists`.
GROUP_SIZE = 8
#: Grouped models kept per thread (each with its Data: ~40 MB for the paper's arm).
_GROUPED_MODELS_KEPT = 3


def side_by_side(model: pin.Model, copies: int) -> pin.Model:
    """A model of ``copies`` copies of a free-floating ``model``, each on its own free flyer.

    Copy k's joints and frames are renamed ``<name>#k``; its configuration is entries
    ``k nq .. (k + 1) nq`` of the grouped configuration and its velocity ``k nv .. (k + 1) nv``.
    """
    def renamed(k):
        copy = pin.Model(model)
        for j in range(1, copy.njoints):
            copy.names[j] = f"{model.names[j]}#{k}"
        for i in range(len(copy.frames)):
            frame = copy.frames[i]
            frame.name = f"{model.frames[i].name}#{k}"
            copy.frames[i] = frame
        return copy

    grouped = renamed(0)
    for k in range(1, copies):
        grouped = pin.appendModel(grouped, renamed(k), 0, pin.SE3.Identity())
    for k in range(copies):
        for j in range(1, model.njoints):
            joint = grouped.joints[grouped.getJointId(f"{model.names[j]}#{k}")]
            if (joint.idx_q, joint.idx_v) != (k * model.nq + model.joints[j].idx_q,
                                              k * model.nv + model.joints[j].idx_v):
                raise RuntimeError("unexpected joint layout in pinocchio.appendModel")
    return grouped


def _signature(model: pin.Model) -> bytes:
    """What a grouped copy depends on and a caller might change in place: inertias, placements."""
    parts = [np.array([model.nq, model.nv, model.njoints], dtype=float)]
    parts += [model.inertias[j].toDynamicParameters() for j in range(model.njoints)]
    parts += [model.jointPlacements[j].homogeneous.ravel() for j in range(model.njoints)]
    return np.concatenate(parts).tobytes()


class _GroupedModels(threading.local):
    """Per thread: models of :data:`GROUP_SIZE` copies of recently used robots, with their Data.

    An entry is rebuilt when the robot's inertias or joint placements have changed since.
    """

    def __init__(self):
        self.entries = []

    def get(self, model: pin.Model):
        signature = _signature(model)
        for entry in self.entries:
            if entry[0] is model and entry[1] == signature:
                return entry[2], entry[3]
        grouped = side_by_side(model, GROUP_SIZE)
        entry = (model, signature, grouped, grouped.createData())
        self.entries = [entry] + [e for e in self.entries if e[0] is not model][
            :_GROUPED_MODELS_KEPT - 1]
        return entry[2], entry[3]


_GROUPED_MODELS = _GroupedModels()


def trajectory_twists(robot: FreeFlyingRobot, theta, theta_dot) -> np.ndarray:
    """Base twists along P trajectories, component-first: joint states (P, K, n) -> (6, P, K).

    Pinocchio evaluates :data:`GROUP_SIZE` joint states of one trajectory per call, on a model of
    as many copies of the robot side by side (:func:`side_by_side`), each at the identity base
    pose: the binding's cost per call (about 40% of a call for one state) is paid once per group.
    The copies' momenta are then taken about the CoM of the group rather than each its own, so
    the base block of the map is full, ``A_b = [[m I, L], [M, I']]`` with ``M = m [c - c_G]x``,
    and the angular velocity comes from its Schur complement
    ``S = I' - M L / m`` (the inertia about the copy's own CoM):
    ``omega = -S^-1 (h_ang - M h_lin / m)``, ``v = -(h_lin + L omega) / m``.

    A trajectory's groups hold only its own states (the last one padded with the robot at rest),
    so its result does not depend on the other trajectories of the batch.
    """
    theta = np.asarray(theta, dtype=float)
    n_traj, n_states, n = theta.shape
    model = robot.model
    g = GROUP_SIZE
    padded = -(-n_states // g) * g
    q = np.zeros((n_traj, padded, model.nq))
    q[..., 6] = 1.0
    q[:, :n_states, 7:] = theta
    rates = np.zeros((n_traj, padded, n))
    rates[:, :n_states] = theta_dot
    grouped, data = _GROUPED_MODELS.get(model)
    groups = q.reshape(-1, g * model.nq)
    centroidal_map = pin.computeCentroidalMap
    raw = [np.frombuffer(bytearray().join(map(centroidal_map, repeat(grouped), repeat(data),
                                              rows)), dtype=float)
           for rows in _ROW_BUFFERS.blocks(groups)]
    raw = (raw[0] if len(raw) == 1 else np.concatenate(raw)).reshape(-1, 6, g, model.nv)
    # A_m theta_dot, (6, groups, g) -> (6, N); operands of a fixed layout (see twists_from_maps).
    h = np.einsum("gikj,gkj->igk", raw[..., 6:], rates.reshape(-1, g, n)).reshape(6, -1)
    entry_rows, entry_cols = _GROUPED_ENTRIES
    entries = raw[:, entry_rows, :, entry_cols].reshape(len(entry_rows), -1)  # (27, N)
    xi = _twists_about_group_com(h, entries, robot.total_mass)
    return xi.reshape(6, n_traj, padded)[:, :, :n_states]


#: Entries (row, column) of the base block gathered by :func:`trajectory_twists`:
#: L = A_b[:3, 3:6], M = A_b[3:, :3] and I' = A_b[3:, 3:6], each row-major.
_GROUPED_ENTRIES = tuple(np.array(a) for a in zip(
    *([(i, 3 + j) for i in range(3) for j in range(3)]
      + [(3 + i, j) for i in range(3) for j in range(3)]
      + [(3 + i, 3 + j) for i in range(3) for j in range(3)])))


def _twists_about_group_com(h: np.ndarray, entries: np.ndarray, mass: float) -> np.ndarray:
    """The solve of :func:`trajectory_twists` on rows: h (6, N), entries (27, N) -> (6, N)."""
    n_nodes = h.shape[1]
    lin = entries[:9].reshape(3, 3, n_nodes)           # L
    cross = entries[9:18].reshape(3, 3, n_nodes) / mass  # M / m
    inertia = entries[18:].reshape(3, 3, n_nodes)      # I'
    schur = inertia - (cross[:, :, None] * lin[None]).sum(axis=1)
    rhs = h[3:] - (cross * h[None, :3]).sum(axis=1)
    omega = _solve_symmetric3_rows(schur[0, 0], schur[0, 1], schur[0, 2], schur[1, 1],
                                   schur[1, 2], schur[2, 2], -rhs[0], -rhs[1], -rhs[2])
    out = np.empty((6, n_nodes))
    out[3:] = omega
    out[:3] = -(h[:3] + (lin * out[None, 3:]).sum(axis=1)) / mass
    return out


def base_twists(robot: FreeFlyingRobot, theta, theta_dot, data: pin.Data | None = None):
    """Base twists ``[v, omega]`` in the base frame for joint states (..., n); returns (..., 6).

    One ``computeCentroidalMap`` call per joint state, then all solves in one vectorized pass.
    """
    theta = np.asarray(theta, dtype=float)
    theta_dot = np.asarray(theta_dot, dtype=float)
    lead = theta.shape[:-1]
    ag = centroidal_maps(robot, identity_base_configurations(robot, theta), data)
    xi = twists_from_maps(ag, theta_dot.reshape(-1, robot.n_joints), robot.total_mass)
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
