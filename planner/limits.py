"""The arm's own rate and acceleration limits, one per joint.

``rate_limit`` is one number for every joint (it overrides the URDF), a list with one number
per joint, or ``"urdf"``: each joint's ``<limit velocity>`` (Pinocchio's
``model.velocityLimit``, :attr:`planner.robot.FreeFlyingRobot.velocity_limit`; the Panda's
2.175 rad/s for joints 1-4 and 2.61 rad/s for 5-7). URDFs carry no acceleration limits, so
``acceleration_limit`` is a number or a list. The paper's 60 deg/s and 60 deg/s^2 of eq. (6.1)
are the defaults.
"""

from __future__ import annotations

import numpy as np

from .exceptions import TaskError
from .ranges import LIMIT_RANGE, check_range
from .robot import FreeFlyingRobot

#: ``rate_limit`` value meaning "each joint's URDF ``<limit velocity>``".
URDF_LIMIT = "urdf"


def positive_number(name, value) -> float:
    """``value`` as a float; :class:`TaskError` unless it is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise TaskError(f"{name} must be a number, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise TaskError(f"{name} must be a finite number > 0, got {value}")
    return float(value)


def checked_limit(name, value, urdf: bool):
    """A limit as given: a float > 0, a read-only array of floats > 0, or "urdf" if allowed."""
    if isinstance(value, str):
        if urdf and value == URDF_LIMIT:
            return value
        raise TaskError(f"{name} must be a number, a list with one number per joint"
                        + (f" or \"{URDF_LIMIT}\"" if urdf else "") + f", got {value!r}")
    if np.ndim(value) == 0:
        return check_range(name, positive_number(name, value), LIMIT_RANGE, TaskError)
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TaskError(f"{name} must be a list of numbers, got {value!r}") from None
    if arr.size == 0 or not np.all(np.isfinite(arr) & (arr > 0)):
        raise TaskError(f"{name} must hold finite numbers > 0, got {arr.tolist()}")
    for v in arr:
        check_range(name, float(v), LIMIT_RANGE, TaskError)
    arr.flags.writeable = False
    return arr


def joint_limits(rate_limit, acceleration_limit, robot: FreeFlyingRobot):
    """The limits of each joint of ``robot``: ``(rate (n,), acceleration (n,))``.

    A scalar applies to every joint; ``"urdf"`` takes the URDF's ``<limit velocity>``.

    Raises
    ------
    TaskError
        If a list does not have one value per joint, or ``"urdf"`` is asked and a joint of the
        URDF has no usable velocity limit.
    """
    n = robot.n_joints
    if isinstance(rate_limit, str):
        rate = np.asarray(robot.velocity_limit, dtype=float)
        bad = np.flatnonzero(~(np.isfinite(rate) & (rate > 0)))
        if bad.size:
            raise TaskError(f"rate_limit = \"{URDF_LIMIT}\" but joint {robot.joint_names[bad[0]]} "
                            f"of {robot.urdf_path.name} has <limit velocity={rate[bad[0]]:g}>; "
                            "give rate_limit as a number or a list")
    else:
        rate = np.broadcast_to(np.asarray(rate_limit, dtype=float), (n,)) \
            if np.ndim(rate_limit) == 0 else np.asarray(rate_limit, dtype=float)
    acc = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,)) \
        if np.ndim(acceleration_limit) == 0 else np.asarray(acceleration_limit, dtype=float)
    for name, value in (("rate_limit", rate), ("acceleration_limit", acc)):
        if value.shape != (n,):
            raise TaskError(f"{name} has {value.size} values but the robot has {n} joints "
                            f"({', '.join(robot.joint_names)}); give one number or {n}")
    rate, acc = np.array(rate), np.array(acc)
    rate.flags.writeable = False
    acc.flags.writeable = False
    return rate, acc


def bound_violation(values: np.ndarray, limit) -> np.ndarray:
    """Sum over joints of the peak excess of ``|values|`` over ``limit``; values (P, T, n)."""
    return np.maximum(np.abs(values).max(axis=1) - limit, 0.0).sum(axis=-1)


def violations(trajectory, task, shape: np.ndarray, theta_final=None, samples: int = 101):
    """``L_rate`` and ``L_acc`` (P,) of paths ``shape`` of ``trajectory`` on ``samples`` times.

    The sum over joints of the peak excess over ``task.rate_limit`` and
    ``task.acceleration_limit`` on a uniform grid of ``samples`` times over [0, t_f]. The
    rates and accelerations (a sine and a cosine per sample and joint for the paper's family:
    most of the cost) are computed only for the rows whose trigonometry-free bounds
    (:meth:`planner.trajectory.TrajectoryFamily.peak_derivative_bounds`) exceed a limit;
    every other row has zero violation, exactly what the full computation gives.
    """
    t = np.linspace(0.0, task.duration, samples)
    theta_final = None if theta_final is None else np.asarray(theta_final)
    rate_bound, acc_bound = trajectory.peak_derivative_bounds(shape, theta_final)
    # "not <=" so that a NaN bound sends the row to the full computation too.
    check = ~((rate_bound <= task.rate_limit).all(axis=1)
              & (acc_bound <= task.acceleration_limit).all(axis=1))
    rate, acc = np.zeros(shape.shape[0]), np.zeros(shape.shape[0])
    if check.any():
        rows = None if theta_final is None or theta_final.ndim == 1 else theta_final[check]
        _, rates, accs = trajectory.evaluate(shape[check], t, derivatives=2, theta_final=rows)
        rate[check] = bound_violation(rates, task.rate_limit)
        acc[check] = bound_violation(accs, task.acceleration_limit)
    return rate, acc
