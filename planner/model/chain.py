"""The kinematic chain of a free-floating robot as flat arrays: what every compiled kernel reads.

A Pinocchio model of a free flyer followed by 1-DoF revolute or prismatic joints (every arm
here) is, for forward kinematics, a few arrays per joint: its parent, the column of its state,
its kind, its axis and its fixed placement in the parent; for the centre of mass, each body's
mass and lever. :func:`chain_arrays` flattens a model into a :class:`Chain` once; the
forward-kinematics kernel (:mod:`planner.model.kinematics_kernel`) and the capsule proxy's
kernel (:mod:`planner.collision.proxy_kernel`) both take it. :func:`robot_chain` keeps the
chains of recently used robots (redone if a model is changed in place).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True, eq=False)
class Chain:
    """A model's chain as flat arrays, indexed by Pinocchio joint (0 universe, 1 free flyer).

    Attributes
    ----------
    parents : ndarray (J,) of int
        Parent joint of each joint.
    q_index : ndarray (J,) of int
        Column of the joint's state in ``theta`` (joints 2 .. J - 1).
    prismatic : ndarray (J,) of int
        1 for a prismatic joint, 0 for a revolute one.
    aligned : ndarray (J,) of int
        ``a`` in 0-2 if the joint axis is ``+-e_a`` (:func:`aligned_axes`), else -1.
    axes : ndarray (J, 3)
        Unit joint axes in the joint frame.
    fixed_rotation, fixed_translation : ndarray (J, 3, 3), (J, 3)
        Placement of each joint in its parent (``model.jointPlacements``).
    masses : ndarray (J,)
        Mass of each body [kg].
    levers : ndarray (J, 3)
        Centre of mass of each body in its joint frame [m].
    carries : ndarray (J, J) of bool
        ``carries[j, k]``: joint j moves body k.
    ee_joint : int
        Parent joint of the end-effector frame (0 when no frame was given).
    ee_translation : ndarray (3,)
        Position of the end-effector frame in that joint's frame [m].
    total_mass : float
        Mass of the whole system [kg].
    """

    parents: np.ndarray
    q_index: np.ndarray
    prismatic: np.ndarray
    aligned: np.ndarray
    axes: np.ndarray
    fixed_rotation: np.ndarray
    fixed_translation: np.ndarray
    masses: np.ndarray
    levers: np.ndarray
    carries: np.ndarray
    ee_joint: int
    ee_translation: np.ndarray
    total_mass: float

    @property
    def n_joints(self) -> int:
        """Number J of Pinocchio joints, the universe and the free flyer included."""
        return int(self.parents.size)


def joint_axis(joint) -> tuple | None:
    """``(kind, unit axis)`` of a 1-DoF joint model, kind "R" (revolute) or "P"; else None."""
    short = joint.shortname()
    if joint.nq != 1 or joint.nv != 1:
        return None
    if short[:11] in ("JointModelR", "JointModelP") and short[11:] in ("X", "Y", "Z"):
        axis = np.zeros(3)
        axis["XYZ".index(short[11:])] = 1.0
        return short[10], axis
    if short in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        return short[10], np.asarray(joint.extract().axis, dtype=float)
    return None


def aligned_axes(axes: np.ndarray) -> np.ndarray:
    """Per joint, a in 0-2 if its axis is +-e_a (two columns mix), else -1 (Rodrigues)."""
    return np.array([int(np.argmax(np.abs(a))) if np.count_nonzero(a) == 1 else -1
                     for a in axes], dtype=np.int64)


def unsupported_joint(model: pin.Model) -> str | None:
    """Why :func:`chain_arrays` cannot flatten ``model`` (the joint that stops it), or None."""
    if model.njoints < 2:
        return "a model without a root joint"
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        return f"root joint type {model.joints[1].shortname()} (not a free flyer)"
    for j in range(2, model.njoints):
        if joint_axis(model.joints[j]) is None:
            return f"joint type {model.joints[j].shortname()}"
    return None


def chain_arrays(model: pin.Model, ee_frame_id: int | None = None) -> Chain | None:
    """The :class:`Chain` of ``model`` (a free flyer, then 1-DoF revolute/prismatic joints).

    None for a model it does not cover (:func:`unsupported_joint` says why). Without
    ``ee_frame_id`` the end-effector fields are the universe's origin.
    """
    if unsupported_joint(model) is not None:
        return None
    axes = np.zeros((model.njoints, 3))
    prismatic = np.zeros(model.njoints, dtype=np.int64)
    q_index = np.zeros(model.njoints, dtype=np.int64)
    for j in range(2, model.njoints):
        kind, axes[j] = joint_axis(model.joints[j])
        prismatic[j] = kind == "P"
        q_index[j] = model.joints[j].idx_q - 7
    parents = np.array([model.parents[j] for j in range(model.njoints)], dtype=np.int64)
    carries = np.zeros((model.njoints, model.njoints), dtype=np.bool_)
    for k in range(1, model.njoints):
        j = k
        while j > 0:
            carries[j, k] = True
            j = parents[j]
    if ee_frame_id is None:
        ee_joint, ee_translation = 0, np.zeros(3)
    else:
        frame = model.frames[ee_frame_id]
        ee_joint, ee_translation = int(frame.parentJoint), np.array(frame.placement.translation)
    return Chain(
        parents=parents, q_index=q_index, prismatic=prismatic, aligned=aligned_axes(axes),
        axes=axes,
        fixed_rotation=np.array([model.jointPlacements[j].rotation
                                 for j in range(model.njoints)]),
        fixed_translation=np.array([model.jointPlacements[j].translation
                                    for j in range(model.njoints)]),
        masses=np.array([model.inertias[j].mass for j in range(model.njoints)]),
        levers=np.array([model.inertias[j].lever for j in range(model.njoints)]),
        carries=carries, ee_joint=ee_joint, ee_translation=ee_translation,
        total_mass=float(pin.computeTotalMass(model)))


class _ChainCache(threading.local):
    """Per thread: the chains of recently used robots (redone if a model changes)."""

    def __init__(self):
        self.entries = []

    def get(self, robot) -> Chain | None:
        model = robot.model
        for entry in self.entries:
            if entry[0] is model and entry[1] == model and entry[2] == robot.ee_frame_id:
                return entry[3]
        entry = (model, pin.Model(model), robot.ee_frame_id,
                 chain_arrays(model, robot.ee_frame_id))
        self.entries = [entry] + [e for e in self.entries if e[0] is not model][:2]
        return entry[3]


_CHAINS = _ChainCache()


def robot_chain(robot) -> Chain | None:
    """The :class:`Chain` of ``robot`` (a FreeFlyingRobot) and its end effector, or None.

    Built once per model (per thread); a model changed in place since is flattened again.
    """
    return _CHAINS.get(robot)
