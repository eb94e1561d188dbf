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

from planner.core.lie import (
    bracket_components,
    exp_se3,
    exp_se3_components,
    rotation_to_quaternion_wxyz,
    rotation_vector,
)
from planner.core.ranges import MAX_STEPS
from planner.dynamics.grouped import grouped_maps, grouped_twists, trajectory_twists
from planner.dynamics.rollout_kernel import (
    COLLOCATION_FAILED,
    COLLOCATION_ITERATIONS,
    COLLOCATION_TOLERANCE,
    GAUSS_TABLEAU,
    integrate,
    integrate_momentum,
)
from planner.model.robot import FreeFlyingRobot
from planner.paths.family import TrajectoryFamily

#: Magnus steps of :func:`dense_attitude_peak` per path (order 6: 1200 joint states per path;
#: the parabola through three samples misses a smooth peak by O(h^3)).
PEAK_STEPS = 400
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
            theta_final=None, momentum=None) -> BaseMotion:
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
    momentum : array_like (6,), optional
        The system momentum ``[P; L]`` in the inertial frame, L about the system centre of mass
        [kg m/s], [kg m^2/s] (:func:`planner.model.momentum.system_momentum`); zero by default.
        Non-zero, the steps are the Gauss collocation of
        :func:`planner.dynamics.rollout_kernel.integrate_momentum` (same nodes and order).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    disc = discretization
    theta, theta_dot = trajectory.evaluate_by_joint(x, disc.node_times(trajectory.duration),
                                                    derivatives=1, theta_final=theta_final)
    return rollout_states(robot, theta.transpose(0, 2, 1), theta_dot.transpose(0, 2, 1),
                          trajectory.duration, base_rotation, base_position, disc, record,
                          momentum)


def free_drift(robot: FreeFlyingRobot, joints, momentum, duration: float, base_rotation=None,
               base_position=None, discretization: Discretization = Discretization(),
               record: bool = True) -> BaseMotion:
    """The base of the system drifting freely with the arm locked at ``joints`` (n,).

    A torque-free rigid body: the composite body of the locked arm keeps its momentum, its CoM
    moves uniformly and it tumbles as Euler's equations say. The same integration as
    :func:`rollout`, with the joints still (zero momentum: the base stays where it is).
    Returns the :class:`BaseMotion` of one row over ``duration`` [s].
    """
    joints = np.asarray(joints, dtype=float).reshape(1, 1, -1)
    theta = np.broadcast_to(joints, (1, discretization.nodes, joints.shape[-1]))
    return rollout_states(robot, theta, np.zeros(theta.shape), duration, base_rotation,
                          base_position, discretization, record, momentum)


def rollout_states(robot: FreeFlyingRobot, theta, theta_dot, duration: float,
                   base_rotation=None, base_position=None,
                   discretization: Discretization = Discretization(), record: bool = False,
                   momentum=None) -> BaseMotion:
    """:func:`rollout` from the joint states at the quadrature nodes, (P, nodes, n) each."""
    disc = discretization
    n_part = theta.shape[0]
    momentum = nonzero_momentum(momentum)
    pose = np.empty((3, 4))
    pose[:, :3] = np.eye(3) if base_rotation is None else np.asarray(base_rotation, float)
    pose[:, 3] = np.zeros(3) if base_position is None else np.asarray(base_position, float)
    # a few trajectories at a time: their maps (0.6 kB per joint state) stay in the cache
    # between the Pinocchio calls that write them and the loop that reads them
    chunk = max(1, CHUNK_STATES // disc.nodes)
    if momentum is None:
        poses = [integrate(*grouped_maps(robot, theta[i:i + chunk], theta_dot[i:i + chunk]),
                           robot.total_mass, disc.steps, disc.order, duration / disc.steps,
                           pose, record) for i in range(0, n_part, chunk)]
    else:
        poses = [integrate_momentum(*grouped_maps(robot, theta[i:i + chunk],
                                                  theta_dot[i:i + chunk]),
                                    robot.total_mass, disc.steps, disc.order,
                                    duration / disc.steps, pose, momentum, record)
                 for i in range(0, n_part, chunk)]
    poses = poses[0] if len(poses) == 1 else np.concatenate(poses)  # (P, K + 1 or 1, 3, 4)
    return BaseMotion(times=disc.step_times(duration),
                      rotation=np.ascontiguousarray(poses[..., :3]),
                      position=np.ascontiguousarray(poses[..., 3]))


def nonzero_momentum(momentum) -> np.ndarray | None:
    """``momentum`` as a float array (6,), or None if it is None or zero (the Magnus path)."""
    if momentum is None:
        return None
    momentum = np.asarray(momentum, dtype=float).reshape(6)
    return momentum if np.any(momentum != 0.0) else None


def dexpinv_components(theta: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x + [theta, x]/2 + [theta, [theta, x]]/12 - ad_theta^4 x / 720`` on (6, ...) twists.

    The inverse derivative of the exponential for ``g' = g x``, ``g = g_k exp(theta)``:
    ``theta' = dexpinv(theta, x)``, the series truncated past the order of the 3-stage method.
    """
    ad1 = bracket_components(theta, x)
    ad2 = bracket_components(theta, ad1)
    ad4 = bracket_components(theta, bracket_components(theta, ad2))
    return x + 0.5 * ad1 + ad2 / 12.0 - ad4 / 720.0


def _recorded(times, rotations: list, positions: list, record: bool) -> BaseMotion:
    """The :class:`BaseMotion` of poses step by step (each (P, 3, 3), (P, 3)), or the last."""
    if not record:
        rotations, positions = rotations[-1:], positions[-1:]
    return BaseMotion(times=times, rotation=np.stack(rotations, axis=1),
                      position=np.stack(positions, axis=1))


def _collocation_rollout(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x, momentum,
                         base_rotation=None, base_position=None,
                         discretization: Discretization = Discretization(),
                         record: bool = False, theta_final=None) -> BaseMotion:
    """:func:`reference_rollout` of a system with momentum, in vectorized numpy.

    The Gauss collocation of :func:`planner.dynamics.rollout_kernel.integrate_momentum`.

    Each step iterates the stage exponents of all rows at once
    (:func:`planner.dynamics.grouped.grouped_twists` with the momentum in each stage's base
    axes, :func:`dexpinv_components`) until none moves by more than the kernel's tolerance.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    momentum = np.asarray(momentum, dtype=float).reshape(6)
    disc = discretization
    n_rows, m, h = x.shape[0], disc.nodes_per_step, trajectory.duration / disc.steps
    theta, theta_dot = trajectory.evaluate_by_joint(x, disc.node_times(trajectory.duration),
                                                    derivatives=1, theta_final=theta_final)
    raw, rates, padded = grouped_maps(robot, theta.transpose(0, 2, 1),
                                      theta_dot.transpose(0, 2, 1))
    g = raw.shape[2]
    a, b = GAUSS_TABLEAU[disc.order]
    rot = np.broadcast_to(np.eye(3) if base_rotation is None else base_rotation,
                          (n_rows, 3, 3)).astype(float)
    pos = np.broadcast_to(np.zeros(3) if base_position is None else base_position,
                          (n_rows, 3)).astype(float)
    out_rot, out_pos = [rot], [pos]
    previous = []  # the converged stages of the last two steps
    for k in range(disc.steps):
        nodes = (np.arange(n_rows)[:, None] * padded + k * m + np.arange(m)[None]).ravel()
        maps = raw[nodes // g, :, nodes % g][:, :, None, :]  # (P m, 6, 1, nv)
        # the start: the previous steps' stages, extrapolated linearly (as the kernel)
        stage = (np.zeros((6, n_rows, m)) if not previous else previous[-1].copy()
                 if len(previous) == 1 else 2.0 * previous[-1] - previous[-2])
        for _ in range(COLLOCATION_ITERATIONS):
            d_rot = exp_se3_components(stage)[0]  # (3, 3, P, m)
            stage_rot = np.einsum("pij,jkpm->pmik", rot, d_rot).reshape(-1, 3, 3)
            body = np.concatenate([np.einsum("nji,j->in", stage_rot, momentum[:3]),
                                   np.einsum("nji,j->in", stage_rot, momentum[3:])])
            xi = grouped_twists(maps, rates[nodes], robot.total_mass, body)
            derivative = dexpinv_components(stage, xi.reshape(6, n_rows, m))
            new = h * np.einsum("ij,cpj->cpi", a, derivative)
            change = np.abs(new - stage).max(axis=(0, 2))
            scale = np.maximum(np.abs(new).max(axis=(0, 2)), 1.0)
            stage = new
            if np.all(change <= COLLOCATION_TOLERANCE * scale):
                break
        previous = previous[-1:] + [stage]
        omega = h * np.einsum("j,cpj->cp", b, derivative)
        omega[:, change > COLLOCATION_FAILED * scale] = np.nan  # diverged: no pose
        d_rot, d_pos = exp_se3_components(omega)
        pos = pos + np.einsum("pij,jp->pi", rot, d_pos)
        rot = np.einsum("pij,jkp->pik", rot, d_rot)
        out_rot.append(rot)
        out_pos.append(pos)
    return _recorded(disc.step_times(trajectory.duration), out_rot, out_pos, record)


def reference_rollout(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x,
                      base_rotation=None, base_position=None,
                      discretization: Discretization = Discretization(), record: bool = False,
                      theta_final=None, momentum=None) -> BaseMotion:
    """:func:`rollout` in vectorized numpy: the reference twin of its compiled loop.

    Twists of all nodes (:func:`planner.dynamics.grouped.trajectory_twists`), Magnus exponents
    of all steps (:func:`magnus_components`), their exponentials
    (:func:`planner.core.lie.exp_se3_components`), composed step after step. The same
    arguments and result as :func:`rollout` (which
    :func:`planner.dynamics.rollout_kernel.integrate` computes node by node), equal to rounding.
    With a non-zero ``momentum``, the Gauss collocation of
    :func:`planner.dynamics.rollout_kernel.integrate_momentum`, step by step for all rows.
    """
    if nonzero_momentum(momentum) is not None:
        with np.errstate(all="ignore"):  # a diverged step is NaN, as in the kernel
            return _collocation_rollout(robot, trajectory, x, momentum, base_rotation,
                                        base_position, discretization, record, theta_final)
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
    return _recorded(disc.step_times(trajectory.duration), out_rot, out_pos, record)



#: What :func:`converged_final_pose` calls converged: a doubling of the steps moves the final
#: attitude by less than this [rad] and the final position by less than this [m].
CONVERGENCE_TOLERANCE = 1e-11


@dataclass(frozen=True, eq=False)
class ConvergedPose:
    """The final base pose of one path, its rollout refined until the steps no longer matter.

    Attributes
    ----------
    rotation : ndarray (3, 3)
    position : ndarray (3,) [m]
    steps : int
        Steps of the rollout it comes from.
    change_rad, change_m : float
        How far the last doubling of the steps moved the attitude [rad] and the position [m]
        (each <= :data:`CONVERGENCE_TOLERANCE` when :attr:`converged`).
    """

    rotation: np.ndarray
    position: np.ndarray
    steps: int
    change_rad: float
    change_m: float

    @property
    def converged(self) -> bool:
        """Whether the last doubling changed the pose by less than the tolerance."""
        return bool(max(self.change_rad, self.change_m) < CONVERGENCE_TOLERANCE)


def converged_final_pose(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x,
                         base_rotation=None, base_position=None,
                         discretization: Discretization = Discretization(), theta_final=None,
                         tol: float = CONVERGENCE_TOLERANCE, momentum=None) -> ConvergedPose:
    """The final base pose of the path ``x`` (m,) by :func:`rollout`, steps doubled to converge.

    Starts at four times ``discretization.steps`` and doubles until a doubling moves the final
    attitude (rotation angle) and position by less than ``tol`` each, or until
    :data:`~planner.core.ranges.MAX_STEPS`; the finer of the last two is returned. At order 6 a
    doubling divides the error by 64, so the returned pose is within about ``tol / 60`` of the
    exact one: what a saved plan's reported final values come from (the search keeps its own
    coarse rollout).
    """
    x = np.reshape(np.asarray(x, dtype=float), (1, -1))
    end = None if theta_final is None else np.reshape(theta_final, (1, -1))

    def pose(steps):
        motion = rollout(robot, trajectory, x, base_rotation, base_position,
                         Discretization(steps=steps, order=discretization.order),
                         theta_final=end, momentum=momentum)
        return motion.final_rotation[0], motion.final_position[0]

    steps = min(4 * discretization.steps, MAX_STEPS)
    rot, pos = pose(steps)
    change_rad = change_m = np.inf
    while steps < MAX_STEPS:
        steps = min(2 * steps, MAX_STEPS)
        rot_new, pos_new = pose(steps)
        change_rad = float(np.linalg.norm(rotation_vector(rot.T @ rot_new)))
        change_m = float(np.linalg.norm(pos_new - pos))
        rot, pos = rot_new, pos_new
        if max(change_rad, change_m) < tol:
            break
    return ConvergedPose(rot, pos, steps, change_rad, change_m)



@dataclass(frozen=True, eq=False)
class _Window:
    """The part ``[start, start + duration]`` of a family's time, as a family from 0 (duck-typed).

    What :func:`rollout` reads of a family (``duration``, ``evaluate_by_joint``), shifted, so a
    rollout can start at a pose along the motion instead of at t = 0.
    """

    family: TrajectoryFamily
    start: float
    duration: float

    def evaluate_by_joint(self, x, t, derivatives: int = 1, theta_final=None) -> tuple:
        return self.family.evaluate_by_joint(x, self.start + np.asarray(t, dtype=float),
                                             derivatives=derivatives, theta_final=theta_final)


def pose_between(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x, start: float,
                 end: float, rotation, position, max_step: float, order: int = 6,
                 theta_final=None, momentum=None) -> tuple:
    """Base pose ``(rotation (3, 3), position (3,))`` at family time ``end`` of the path ``x``.

    :func:`rollout` over ``[start, end]`` only, from the pose ``(rotation, position)`` the base
    has at ``start`` [s], in steps of at most ``max_step`` [s]: the pose at any time between
    two recorded ones, without rolling out from t = 0 again (the dense base peaks of
    :mod:`planner.results.outcome`).
    """
    span = float(end) - float(start)
    if span <= 0.0:
        return np.asarray(rotation, float), np.asarray(position, float)
    steps = min(max(2, int(np.ceil(span / max_step))), MAX_STEPS)
    motion = rollout(robot, _Window(trajectory, float(start), span),
                     np.reshape(np.asarray(x, float), (1, -1)), rotation, position,
                     Discretization(steps=steps, order=order),
                     theta_final=None if theta_final is None
                     else np.reshape(theta_final, (1, -1)), momentum=momentum)
    return motion.final_rotation[0], motion.final_position[0]


def attitude_half_sines(rotation, reference) -> np.ndarray:
    """``sin(phi / 2)`` (...,) of the rotation angle phi from ``reference`` to each ``rotation``.

    ``rotation`` (..., 3, 3) base attitudes, ``reference`` (3, 3) or broadcastable (the initial
    attitude): the norm of the vector part of the quaternion of ``reference^T R`` (w >= 0), a
    smooth function of R near the reference, unlike phi itself.
    """
    relative = np.einsum("...ji,...jk->...ik", np.asarray(reference, float),
                         np.asarray(rotation, float))
    return np.linalg.norm(rotation_to_quaternion_wxyz(relative)[..., 1:], axis=-1)


def dense_attitude_peak(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x,
                        base_rotation=None, reference=None, theta_final=None,
                        steps: int = PEAK_STEPS) -> tuple:
    """The largest base attitude change along each path, and the path time it occurs at.

    The attitude change is the angle of the rotation from ``reference`` (by default the
    path's initial attitude ``base_rotation``). Dense samples plus local maximization: the
    order-6 rollout records the attitude at ``steps + 1`` uniform times; around the largest
    sample, the peak of the parabola through it and its two neighbours (the attitude is
    smooth in t) is taken when it lies between them and is larger.

    Parameters
    ----------
    robot, trajectory, x, base_rotation, theta_final
        As :func:`rollout` (x (P, m) or (m,) path shapes).
    reference : array_like (3, 3), optional
        The attitude the change is measured from.
    steps : int
        Magnus steps of the dense rollout.

    Returns
    -------
    peak_deg : ndarray (P,)
        The peak rotation angle [deg].
    time : ndarray (P,)
        Where it occurs, in the trajectory's own time [s] (a retimed segment maps it with
        :meth:`planner.paths.segment.Segment.local_time`).
    """
    base = np.eye(3) if base_rotation is None else np.asarray(base_rotation, float)
    motion = rollout(robot, trajectory, x, base, None,
                     Discretization(steps=steps, order=6), record=True, theta_final=theta_final)
    ref = base if reference is None else np.asarray(reference, float)
    angle = 2.0 * np.arcsin(np.minimum(1.0, attitude_half_sines(motion.rotation, ref)))
    rows = np.arange(angle.shape[0])
    k = np.argmax(angle, axis=1)
    inner = np.clip(k, 1, steps - 1)
    a, b, c = angle[rows, inner - 1], angle[rows, inner], angle[rows, inner + 1]
    curvature = a - 2.0 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = np.where(curvature < 0, 0.5 * (a - c) / curvature, 0.0)
    vertex = b - 0.25 * (a - c) * offset
    h = trajectory.duration / steps
    use = (k == inner) & (np.abs(offset) <= 1.0) & (vertex > angle[rows, k])
    peak = np.where(use, vertex, angle[rows, k])
    time = np.where(use, (inner + offset) * h, k * h)
    return np.degrees(peak), time
