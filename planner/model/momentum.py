"""What momentum conservation fixes: the system centre of mass, hence a floor on the base drift.

The paper's system starts at rest, so its linear momentum is zero for the whole motion and its
centre of mass never moves (eqs. (2.1)-(2.3)). With an initial base twist (``[task]
base_twist``, the arm at rest) the system has the momentum :func:`system_momentum` gives, which
no internal motion changes: the centre of mass moves uniformly, ``p_c(t) = p_c0 + (P / M) t``
(:func:`com_drift`), and the angular momentum about it stays fixed in the inertial frame. A final
joint configuration therefore decides where the base must end: :func:`base_offset` is that
distance from the desired base pose.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.model.robot import FreeFlyingRobot


def system_com(robot: FreeFlyingRobot, base_position, base_quaternion_wxyz, joints) -> np.ndarray:
    """Centre of mass of the whole system in the inertial frame [m]."""
    q = robot.configuration(base_position, base_quaternion_wxyz, joints)
    return pin.centerOfMass(robot.model, robot.model.createData(), q).copy()


def system_momentum(robot: FreeFlyingRobot, base_position, base_quaternion_wxyz, joints,
                    base_twist=None) -> np.ndarray:
    """The system momentum ``[P; L]`` (6,) of the base moving at ``base_twist``, the arm at rest.

    ``base_twist`` ``[v, omega]`` (6,): the linear velocity of the base frame's origin and the
    angular velocity, both in the inertial frame [m/s], [rad/s]; None or zeros give zeros.
    ``P`` [kg m/s] and ``L`` [kg m^2/s] (about the system centre of mass) are in the inertial
    frame: Pinocchio's centroidal momentum ``h_g = A_g(q) v`` with the free flyer's velocity
    in the base frame, ``v = [R^T v, R^T omega, 0]``.
    """
    if base_twist is None or not np.any(np.asarray(base_twist, dtype=float) != 0.0):
        return np.zeros(6)
    twist = np.asarray(base_twist, dtype=float).reshape(6)
    q = robot.configuration(base_position, base_quaternion_wxyz, joints)
    rot = pin.Quaternion(q[6], *q[3:6]).toRotationMatrix()
    v = np.zeros(robot.model.nv)
    v[:3], v[3:6] = rot.T @ twist[:3], rot.T @ twist[3:]
    hg = pin.computeCentroidalMomentum(robot.model, robot.model.createData(), q, v)
    return np.concatenate([hg.linear, hg.angular])


def com_drift(robot: FreeFlyingRobot, momentum, duration: float) -> np.ndarray:
    """How far the system CoM moves in ``duration`` [s]: ``(P / M) t`` (3,) [m]."""
    return np.asarray(momentum, dtype=float)[:3] * (float(duration) / robot.total_mass)


def base_offset(robot: FreeFlyingRobot, task, theta_final) -> float:
    """How far the base must end from its desired pose if the joints end at `theta_final` [m].

    Linear momentum is conserved, so the system CoM ends at ``p_c0 + (P / M) t_f`` (where it
    starts, at zero momentum). With the joints at `theta_final` and the base at its desired
    pose the CoM would be elsewhere; the distance is the base position error of any path that
    ends with the desired attitude exactly.
    """
    final = system_com(robot, task.desired_base_position, task.desired_base_quaternion_wxyz,
                       theta_final)
    return float(np.linalg.norm(final - expected_final_com(robot, task)))


def expected_final_com(robot: FreeFlyingRobot, task) -> np.ndarray:
    """Where momentum conservation puts the system CoM at t_f (3,) [m]."""
    start = system_com(robot, task.base_position, task.base_quaternion_wxyz, task.joint_initial)
    twist = getattr(task, "base_twist", None)
    if twist is None or not np.any(np.asarray(twist) != 0.0):
        return start
    momentum = system_momentum(robot, task.base_position, task.base_quaternion_wxyz,
                               task.joint_initial, twist)
    return start + com_drift(robot, momentum, task.duration)
