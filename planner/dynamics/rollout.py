"""Base pose along joint trajectories: momentum-conserving rollout on SE(3).

The base twist in the base frame, ``xi(t) = J_b(theta(t)) theta_dot(t)``, depends on the joint
trajectory only (see :mod:`planner.model.coupling`), so the whole rollout is: evaluate the
closed-form joint trajectories at the quadrature nodes of every step, get all base twists in one
batched pass (:func:`planner.dynamics.grouped.trajectory_twists`, several joint states per
Pinocchio call), then integrate ``g' = g xi^`` on SE(3) with a Magnus integrator
(Gauss-Legendre nodes):

- order 4, two nodes per step: ``Omega = h/2 (A1 + A2) + sqrt(3)/12 h^2 [A1, A2]``;
- order 6, three nodes per step (Blanes, Casas & Ros, 2000).

Each step is ``g_{k+1} = g_k exp(Omega_k)``: the pose stays on SE(3) exactly, and the scheme
has the stated order for this left-invariant equation (xi is a body twist). The integration
is vectorized over particles; the steps themselves are a short loop of batched 3x3 products.

After Pinocchio (:func:`planner.dynamics.grouped.grouped_maps`), the twist solve, the Magnus step,
its exponential and the composition run node by node in one compiled loop
(:func:`planner.dynamics.rollout_kernel.integrate`); :func:`reference_rollout` is the same in
vectorized numpy (:func:`magnus_components`, :func:`planner.dynamics.grouped.trajectory_twists`),
its reference twin, which the tests compare it with. Every trajectory goes through the same
operations whatever the batch, so a row's result does not depend on the rows beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.lie import bracket_components, exp_se3, exp_se3_components, rotation_vector
from planner.core.ranges import MAX_STEPS
from planner.dynamics.grouped import grouped_maps, trajectory_twists
from planner.dynamics.rollout_kernel import integrate
from planner.model.robot import FreeFlyingRobot
from planner.paths.family import TrajectoryFamily

#: Joint states whose centroidal maps are computed and integrated together (:func:`rollout`).
CHUNK_STATES = 512
_GAUSS_NODES = {
    4: np.array([0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0]),
    6: np.array([0.5 - np.sqrt(15.0) / 10.0, 0.5, 0.5 + np.sqrt(15.0) / 10.0]),
}


@dataclass(frozen=True)
class Discretization:
    """Time discretization of the rollout.

    Attributes
    ----------
    steps : int
        Number of Magnus steps over [0, t_f].
    order : int
        4 (two joint states per step) or 6 (three per step).
    """

    steps: int = 28
    order: int = 6

    def __post_init__(self):
        if self.order not in _GAUSS_NODES:
            raise ValueError(f"Magnus order must be 4 or 6, got {self.order}")
        if int(self.steps) != self.steps or self.steps < 1:
            raise ValueError(f"steps must be a positive integer, got {self.steps}")
        if self.steps > MAX_STEPS:  # memory: see planner.core.ranges
            raise ValueError(f"steps must be at most {MAX_STEPS}, got {self.steps}")

    @property
    def nodes_per_step(self) -> int:
        """Joint states (Pinocchio calls) per step."""
        return len(_GAUSS_NODES[self.order])

    @property
    def nodes(self) -> int:
        """Joint states (Pinocchio calls) per rollout."""
        return self.steps * self.nodes_per_step

    def step_times(self, duration: float) -> np.ndarray:
        """Step boundaries, shape (steps + 1,) [s]."""
        return np.linspace(0.0, duration, self.steps + 1)

    def node_times(self, duration: float) -> np.ndarray:
        """Quadrature nodes of all steps, shape (steps * nodes_per_step,) [s]."""
        h = duration / self.steps
        starts = np.arange(self.steps) * h
        return (starts[:, None] + h * _GAUSS_NODES[self.order][None, :]).ravel()


def magnus_components(nodes, h: float, order: int) -> np.ndarray:
    """Magnus step ``Omega`` for ``g' = g xi^`` from component-first body twists at the nodes.

    ``nodes[j]`` is the twist (6, ...) at Gauss-Legendre node j of the step of length ``h``
    [s]; ``order`` 4 uses two nodes, 6 three (Blanes, Casas & Ros, 2000).
    """
    if order == 4:
        a1, a2 = nodes
        return (0.5 * h) * (a1 + a2) + ((np.sqrt(3.0) / 12.0) * h * h) * bracket_components(a1, a2)
    # The formula for Y' = A Y applied to -A, negated: g' = g A <=> (g^-1)' = -A g^-1.
    a1, a2, a3 = (-a for a in nodes)
    b1 = h * a2
    b2 = (np.sqrt(15.0) * h / 3.0) * (a3 - a1)
    b3 = (10.0 * h / 3.0) * (a3 - 2.0 * a2 + a1)
    c1 = bracket_components(b1, b2)
    c2 = -(1.0 / 60.0) * bracket_components(b1, 2.0 * b3 + c1)
    omega = b1 + b3 / 12.0 + (1.0 / 240.0) * bracket_components(-20.0 * b1 - b3 + c1, b2 + c2)
    return -omega


@dataclass(frozen=True, eq=False)
class BaseMotion:
    """Base poses produced by a rollout.

    Attributes
    ----------
    times : ndarray, shape (K + 1,)
        Step boundaries [s].
    rotation : ndarray, shape (P, K + 1, 3, 3) or (P, 1, 3, 3)
        Base attitude (base frame to inertial frame) at the recorded times.
    position : ndarray, shape (P, K + 1, 3) or (P, 1, 3)
        Origin of the base link frame in the inertial frame [m].
    """

    times: np.ndarray
    rotation: np.ndarray
    position: np.ndarray

    @property
    def final_rotation(self) -> np.ndarray:
        """Base attitude at t_f, shape (P, 3, 3)."""
        return self.rotation[:, -1]

    @property
    def final_position(self) -> np.ndarray:
        """Base position at t_f, shape (P, 3) [m]."""
        return self.position[:, -1]

    def at(self, times) -> tuple:
        """Base poses ``(rotation (P, T, 3, 3), position (P, T, 3))`` at ``times`` (T,) [s].

        Between the recorded step boundaries the attitude turns at a constant rate about the
        step's rotation vector (geodesic on SO(3)) and the position moves linearly (a recorded
        rollout, ``record=True``; times clipped to its span).
        """
        times = np.clip(np.asarray(times, dtype=float), self.times[0], self.times[-1])
        k = np.clip(np.searchsorted(self.times, times, side="right") - 1, 0,
                    self.times.size - 2)
        s = (times - self.times[k]) / (self.times[k + 1] - self.times[k])
        r0, r1 = self.rotation[:, k], self.rotation[:, k + 1]
        turn = rotation_vector(np.einsum("ptji,ptjk->ptik", r0, r1)) * s[None, :, None]
        step, _ = exp_se3(np.concatenate([np.zeros_like(turn), turn], axis=-1))
        position = self.position[:, k] + s[None, :, None] * (self.position[:, k + 1]
                                                             - self.position[:, k])
        return np.einsum("ptij,ptjk->ptik", r0, step), position


def rollout(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x,
            base_rotation=None, base_position=None,
            discretization: Discretization = Discretization(), record: bool = False,
            theta_final=None) -> BaseMotion:
    """Integrate the base pose along the joint trajectories of many coefficient vectors at once.

    Parameters
    ----------
    robot : FreeFlyingRobot
        The system.
    trajectory : TrajectoryFamily
        Boundary conditions and duration.
    x : array_like, shape (P, 2n) or (2n,)
        Normalized coefficients, one row per trajectory.
    base_rotation : array_like, shape (3, 3), optional
        Initial base attitude (identity by default).
    base_position : array_like, shape (3,), optional
        Initial base position [m] (origin by default).
    discretization : Discretization
        Steps and order of the Magnus integrator.
    record : bool
        Keep the pose at every step boundary, not only the final one.
    theta_final : array_like (P, n), optional
        Per-row final joint angles Theta_d (the trajectory's own by default).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    n_part = x.shape[0]
    disc = discretization
    duration = trajectory.duration
    theta, theta_dot = trajectory.evaluate_by_joint(x, disc.node_times(duration), derivatives=1,
                                                    theta_final=theta_final)
    theta, theta_dot = theta.transpose(0, 2, 1), theta_dot.transpose(0, 2, 1)
    pose = np.empty((3, 4))
    pose[:, :3] = np.eye(3) if base_rotation is None else np.asarray(base_rotation, float)
    pose[:, 3] = np.zeros(3) if base_position is None else np.asarray(base_position, float)
    # a few trajectories at a time: their maps (0.6 kB per joint state) stay in the cache
    # between the Pinocchio calls that write them and the loop that reads them
    chunk = max(1, CHUNK_STATES // disc.nodes)
    poses = [integrate(*grouped_maps(robot, theta[i:i + chunk], theta_dot[i:i + chunk]),
                       robot.total_mass, disc.steps, disc.order, duration / disc.steps, pose,
                       record) for i in range(0, n_part, chunk)]
    poses = poses[0] if len(poses) == 1 else np.concatenate(poses)  # (P, K + 1 or 1, 3, 4)
    return BaseMotion(times=disc.step_times(duration),
                      rotation=np.ascontiguousarray(poses[..., :3]),
                      position=np.ascontiguousarray(poses[..., 3]))


def reference_rollout(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x,
                      base_rotation=None, base_position=None,
                      discretization: Discretization = Discretization(), record: bool = False,
                      theta_final=None) -> BaseMotion:
    """:func:`rollout` in vectorized numpy: the reference twin of its compiled loop.

    Twists of all nodes (:func:`planner.dynamics.grouped.trajectory_twists`), Magnus exponents
    of all steps (:func:`magnus_components`), their exponentials
    (:func:`planner.core.lie.exp_se3_components`), composed step after step. The same
    arguments and result as :func:`rollout` (which
    :func:`planner.dynamics.rollout_kernel.integrate` computes node by node), equal to rounding.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    disc = discretization
    theta, theta_dot = trajectory.evaluate_by_joint(x, disc.node_times(trajectory.duration),
                                                    derivatives=1, theta_final=theta_final)
    xi = trajectory_twists(robot, theta.transpose(0, 2, 1), theta_dot.transpose(0, 2, 1))
    m = disc.nodes_per_step
    xi = xi.reshape(6, x.shape[0], disc.steps, m)
    d_rot, d_pos = exp_se3_components(magnus_components(
        [xi[..., j] for j in range(m)], trajectory.duration / disc.steps, disc.order))
    rot = np.broadcast_to(np.eye(3) if base_rotation is None else base_rotation,
                          (x.shape[0], 3, 3)).astype(float)
    pos = np.broadcast_to(np.zeros(3) if base_position is None else base_position,
                          (x.shape[0], 3)).astype(float)
    out_rot, out_pos = [rot], [pos]
    for k in range(disc.steps):
        pos = pos + np.einsum("pij,jp->pi", rot, d_pos[:, :, k])
        rot = np.einsum("pij,jkp->pik", rot, d_rot[:, :, :, k])
        out_rot.append(rot)
        out_pos.append(pos)
    if not record:
        out_rot, out_pos = out_rot[-1:], out_pos[-1:]
    return BaseMotion(times=disc.step_times(trajectory.duration),
                      rotation=np.stack(out_rot, axis=1), position=np.stack(out_pos, axis=1))

