"""What momentum conservation fixes: the system centre of mass, hence a floor on the base drift.

The system starts at rest, so its linear momentum is zero for the whole motion and its centre of
mass never moves (eqs. (2.1)-(2.3)). A final joint configuration therefore decides where the base
must end: :func:`base_offset` is that distance from the desired base pose.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.model.robot import FreeFlyingRobot


def system_com(robot: FreeFlyingRobot, base_position, base_quaternion_wxyz, joints) -> np.ndarray:
    """Centre of mass of the whole system in the inertial frame [m]."""
    q = robot.configuration(base_position, base_quaternion_wxyz, joints)
    return pin.centerOfMass(robot.model, robot.model.createData(), q).copy()


def base_offset(robot: FreeFlyingRobot, task, theta_final) -> float:
    """How far the base must end from its desired pose if the joints end at `theta_final` [m].

    Linear momentum is zero, so the system CoM stays where it starts. With the joints at
    `theta_final` and the base at its desired pose the CoM would be elsewhere; the distance is
    the base position error of any path that ends with the desired attitude exactly.
    """
    start = system_com(robot, task.base_position, task.base_quaternion_wxyz, task.joint_initial)
    final = system_com(robot, task.desired_base_position, task.desired_base_quaternion_wxyz,
                       theta_final)
    return float(np.linalg.norm(final - start))
