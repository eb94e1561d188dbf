"""Reference integrators of the base motion: slow, and independent of the Magnus rollout.

What the tests and the benchmarks check the Magnus rollout against:

- :func:`rollout_stepwise`: a plain per-step loop on the manifold (exponential midpoint rule,
  one ``computeCentroidalMap`` per step): the baseline of ``bench.rollout`` / ``bench.plan``;
- :func:`reference_final_pose`: scipy's DOP853 (rtol 1e-11) on the quaternion + position ODE
  with the base twist from Pinocchio's centroidal map at every right-hand-side call: the
  accuracy reference of tests/test_rollout.py and ``bench.rollout``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.model.coupling import base_twists
from planner.model.robot import FreeFlyingRobot
from planner.paths.family import TrajectoryFamily


def reference_final_pose(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x,
                         initial_rotation, initial_position, rtol: float = 1e-11,
                         momentum=None, theta_final=None):
    """Final base pose ``(rotation (3, 3), position (3,))`` of path ``x`` by DOP853.

    ``dQ/dt = Omega(omega) Q / 2`` for the attitude quaternion (``omega`` the body angular
    velocity) and ``dp/dt = R(Q) v`` for the position, with the body twist ``[v, omega]`` of
    eq. (2.15) from the centroidal map; the quaternion is renormalized where it is read. With a
    ``momentum`` ``[P; L]`` (6,) in the inertial frame the twist solves
    ``A_b xi = R^T h - A_m theta_dot`` at the attitude of each call.
    """
    momentum = None if momentum is None else np.asarray(momentum, dtype=float)

    def rhs(t, y):
        theta, theta_dot = trajectory.evaluate(x, [t], derivatives=1, theta_final=theta_final)
        quat = y[:4] / np.linalg.norm(y[:4])
        rot = quaternion_wxyz_to_rotation(quat)
        body = None if momentum is None else np.concatenate([rot.T @ momentum[:3],
                                                             rot.T @ momentum[3:]])
        xi = base_twists(robot, theta[0], theta_dot[0], momentum=body)[0]
        ox, oy, oz = xi[3:]
        omega = np.array([[0, -ox, -oy, -oz], [ox, 0, oz, -oy], [oy, -oz, 0, ox],
                          [oz, oy, -ox, 0]])
        return np.concatenate([0.5 * omega @ y[:4], rot @ xi[:3]])

    y0 = np.concatenate([rotation_to_quaternion_wxyz(np.asarray(initial_rotation, float)),
                         np.asarray(initial_position, float)])
    sol = solve_ivp(rhs, (0.0, trajectory.duration), y0, method="DOP853", rtol=rtol,
                    atol=1e-13)
    quat = sol.y[:4, -1] / np.linalg.norm(sol.y[:4, -1])
    return quaternion_wxyz_to_rotation(quat), sol.y[4:, -1]


def rollout_stepwise(robot: FreeFlyingRobot, trajectory: TrajectoryFamily, x, q0,
                     steps: int, data: pin.Data | None = None) -> np.ndarray:
    """Reference rollout of one trajectory: a plain per-step loop on the manifold.

    Each step evaluates the joint state at the step midpoint, one ``computeCentroidalMap`` at
    the full configuration and one 6x6 solve, then ``q <- pin.integrate(q, h v)`` (the exponential
    midpoint rule, order 2). Slow by design: the baseline of ``bench.rollout`` and an independent
    check of :func:`rollout` in the tests.

    Returns
    -------
    ndarray, shape (steps + 1, nq)
        Configurations at the step boundaries.
    """
    model = robot.model
    data = model.createData() if data is None else data
    h = trajectory.duration / steps
    mid = (np.arange(steps) + 0.5) * h
    theta_mid, theta_dot_mid = (a[0] for a in trajectory.evaluate(x, mid, derivatives=1))
    theta_ends = trajectory.evaluate(x, np.arange(steps + 1) * h, derivatives=0)[0][0]
    out = np.empty((steps + 1, model.nq))
    q = np.array(q0, dtype=float)
    out[0] = q
    v = np.zeros(model.nv)
    for k in range(steps):
        q_mid = q.copy()
        q_mid[7:] = theta_mid[k]
        ag = pin.computeCentroidalMap(model, data, q_mid)
        v[:6] = np.linalg.solve(ag[:, :6], -ag[:, 6:] @ theta_dot_mid[k])
        v[6:] = 0.0
        q = pin.integrate(model, q, h * v)
        q[7:] = theta_ends[k + 1]
        out[k + 1] = q
    return out
