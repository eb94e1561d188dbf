"""The rollout's batched engine: base twists of many joint states, several per Pinocchio call.

The equations are those of :mod:`planner.model.coupling`; what this module adds is speed.
Pinocchio's Python binding costs about 40% of a ``computeCentroidalMap`` call per call, so
:func:`trajectory_twists` evaluates :data:`GROUP_SIZE` joint states at once on a model of as many
copies of the robot side by side (:func:`side_by_side`) and solves for the twists in vectorized
numpy. ``bench.rollout`` and ``bench.plan`` measure it against the one-state-per-call floor.
"""

from __future__ import annotations

import threading
from itertools import repeat

import numpy as np
import pinocchio as pin

from planner.core.lie import IDENTITY_WXYZ, wxyz_to_xyzw
from planner.model.coupling import solve_symmetric3_rows
from planner.model.robot import FreeFlyingRobot

#: Joint states per ``computeCentroidalMap`` call in :func:`trajectory_twists`.
GROUP_SIZE = 6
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


class _GroupedModels(threading.local):
    """Per thread: models of :data:`GROUP_SIZE` copies of recently used robots, with their Data.

    An entry is rebuilt when the robot's model has changed in place since (it keeps a copy of
    the model it was built from and compares with ``pin.Model.__eq__``, far cheaper than a
    signature of the model's arrays).
    """

    def __init__(self):
        self.entries = []

    def get(self, model: pin.Model):
        for entry in self.entries:
            if entry[0] is model and entry[1] == model:
                return entry[2], entry[3]
        grouped = side_by_side(model, GROUP_SIZE)
        entry = (model, pin.Model(model), grouped, grouped.createData())
        self.entries = [entry] + [e for e in self.entries if e[0] is not model][
            :_GROUPED_MODELS_KEPT - 1]
        return entry[2], entry[3]


_GROUPED_MODELS = _GroupedModels()


def grouped_model(model: pin.Model):
    """The model of :data:`GROUP_SIZE` copies of ``model`` side by side and its Data (cached)."""
    return _GROUPED_MODELS.get(model)


def grouped_maps(robot: FreeFlyingRobot, theta, theta_dot):
    """Centroidal maps of P trajectories' joint states, :data:`GROUP_SIZE` per Pinocchio call.

    Joint states (P, K, n) each, each trajectory padded to a multiple of the group size with
    the robot at rest, so that a trajectory's groups hold only its own states (its result does
    not depend on the other trajectories of the batch). Returns ``(maps, rates, padded)``:
    maps (G, 6, g, nv) with joint state i of the flattened (trajectory, padded node) list in
    slot ``i % g`` of group ``i // g``, each copy at the identity base pose; the rates (G g, n)
    of the same states; and the padded node count per trajectory.
    """
    theta = np.asarray(theta, dtype=float)
    n_traj, n_states, n = theta.shape
    model = robot.model
    g = GROUP_SIZE
    padded = -(-n_states // g) * g
    rates = np.zeros((n_traj, padded, n))
    rates[:, :n_states] = theta_dot
    grouped, data = grouped_model(model)
    centroidal_map = pin.computeCentroidalMap
    per_block = max(1, _BLOCK_GROUPS // (padded // g))  # trajectories per block of calls
    raw = []
    for first in range(0, n_traj, per_block):
        block = theta[first:first + per_block]
        groups = block.shape[0] * padded // g
        buffer, views = _GROUP_ROWS.get(model.nq, g, groups)
        # the joint columns of each copy; the base columns stay the identity pose, and the
        # padding states the robot at rest (theta = 0)
        joints = buffer[:groups].reshape(block.shape[0], padded, model.nq)[:, :, 7:]
        joints[:, :n_states] = block
        joints[:, n_states:] = 0.0
        raw.append(np.frombuffer(bytearray().join(map(centroidal_map, repeat(grouped),
                                                      repeat(data), views[:groups])),
                                 dtype=float))
    raw = (raw[0] if len(raw) == 1 else np.concatenate(raw)).reshape(-1, 6, g, model.nv)
    return raw, rates.reshape(-1, n), padded


#: Groups of joint states per block of Pinocchio calls in :func:`grouped_maps`.
_BLOCK_GROUPS = 1024


class _GroupRows(threading.local):
    """Per thread: buffers of grouped configurations and the lists of their row views.

    The base columns are set to the identity pose once; callers write the joint columns.
    A row view costs about a tenth of a ``computeCentroidalMap`` call to create.
    """

    def __init__(self):
        self.by_shape = {}

    def get(self, nq: int, copies: int, rows: int):
        """A buffer of at least ``rows`` rows of ``copies`` configurations of ``nq``, its views."""
        held = self.by_shape.get((nq, copies))
        if held is None or held[0].shape[0] < rows:
            size = max(rows, _BLOCK_GROUPS)
            buffer = np.zeros((size, copies * nq))
            buffer.reshape(size, copies, nq)[:, :, 3:7] = wxyz_to_xyzw(IDENTITY_WXYZ)
            held = self.by_shape[nq, copies] = (buffer, list(buffer))
        return held


_GROUP_ROWS = _GroupRows()


def trajectory_twists(robot: FreeFlyingRobot, theta, theta_dot) -> np.ndarray:
    """Base twists along P trajectories, component-first: joint states (P, K, n) -> (6, P, K).

    Pinocchio evaluates :data:`GROUP_SIZE` joint states of one trajectory per call, on a model of
    as many copies of the robot side by side (:func:`side_by_side`), each at the identity base
    pose: the binding's cost per call is paid once per group (:func:`grouped_maps`).
    The copies' momenta are then taken about the CoM of the group rather than each its own, so
    the base block of the map is full, ``A_b = [[m I, L], [M, I']]`` with ``M = m [c - c_G]x``,
    and the angular velocity comes from its Schur complement
    ``S = I' - M L / m`` (the inertia about the copy's own CoM):
    ``omega = -S^-1 (h_ang - M h_lin / m)``, ``v = -(h_lin + L omega) / m``.
    The rollout does the same per node in compiled code
    (:mod:`planner.dynamics.rollout_kernel`); this is the vectorized statement it is tested
    against.
    """
    n_traj, n_states, n = np.shape(theta)
    raw, rates, padded = grouped_maps(robot, theta, theta_dot)
    xi = grouped_twists(raw, rates, robot.total_mass)
    return xi.reshape(6, n_traj, padded)[:, :, :n_states]


def grouped_twists(raw: np.ndarray, rates: np.ndarray, mass: float,
                   momentum: np.ndarray | None = None) -> np.ndarray:
    """The base twists (6, N) of every state of :func:`grouped_maps`' ``(maps, rates)``.

    ``momentum`` (6, N), optional: each state's system momentum ``[P; L]`` (linear, angular
    about its own centre of mass) in base-frame axes; zero momentum by default.
    """
    g, n = raw.shape[2], rates.shape[1]
    # A_m theta_dot, (6, groups, g) -> (6, N); operands of a fixed layout (see twists_from_maps).
    h = np.einsum("gikj,gkj->igk", raw[..., 6:], rates.reshape(-1, g, n)).reshape(6, -1)
    entry_rows, entry_cols = _GROUPED_ENTRIES
    entries = raw[:, entry_rows, :, entry_cols].reshape(len(entry_rows), -1)  # (27, N)
    return _twists_about_group_com(h, entries, mass, momentum)


#: Entries (row, column) of the base block gathered by :func:`trajectory_twists`:
#: L = A_b[:3, 3:6], M = A_b[3:, :3] and I' = A_b[3:, 3:6], each row-major.
_GROUPED_ENTRIES = tuple(np.array(a) for a in zip(
    *([(i, 3 + j) for i in range(3) for j in range(3)]
      + [(3 + i, j) for i in range(3) for j in range(3)]
      + [(3 + i, 3 + j) for i in range(3) for j in range(3)])))


def _twists_about_group_com(h: np.ndarray, entries: np.ndarray, mass: float,
                            momentum: np.ndarray | None = None) -> np.ndarray:
    """The solve of :func:`trajectory_twists` on rows: h (6, N), entries (27, N) -> (6, N).

    With a ``momentum`` (6, N) ``[P; L]`` about each copy's own CoM (base axes), the map's
    momentum must equal it taken about the group's CoM, ``[P; L + (M / m) P]``: it is moved to
    the left side, ``h <- h - [P; L + (M / m) P]`` (the momentum ``A_g v = h_sys``, not zero).
    """
    n_nodes = h.shape[1]
    lin = entries[:9].reshape(3, 3, n_nodes)           # L
    cross = entries[9:18].reshape(3, 3, n_nodes) / mass  # M / m
    if momentum is not None:
        momentum = np.asarray(momentum, dtype=float)
        h = np.concatenate([h[:3] - momentum[:3],
                            h[3:] - momentum[3:] - (cross * momentum[None, :3]).sum(axis=1)])
    inertia = entries[18:].reshape(3, 3, n_nodes)      # I'
    schur = inertia - (cross[:, :, None] * lin[None]).sum(axis=1)
    rhs = h[3:] - (cross * h[None, :3]).sum(axis=1)
    omega = solve_symmetric3_rows(schur[0, 0], schur[0, 1], schur[0, 2], schur[1, 1],
                                   schur[1, 2], schur[2, 2], -rhs[0], -rhs[1], -rhs[2])
    out = np.empty((6, n_nodes))
    out[3:] = omega
    out[:3] = -(h[:3] + (lin * out[None, 3:]).sum(axis=1)) / mass
    return out
