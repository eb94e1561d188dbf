"""The planning task: where the system starts, where the end effector must go, and the limits.

The target joint angles ``theta_d`` come from inverse kinematics of the desired end-effector
position. Two choices (``Task.target_ik``):

- ``"nearest"`` (the paper's, default): the IK solution nearest ``theta_0``, with the base held at
  its initial pose (:func:`solve_ik`).
- ``"min_base_offset"``: of all IK solutions with the base at its *desired* final pose, the one
  that puts the system centre of mass nearest where it is (:func:`solve_ik_min_base_offset`).
  Momentum conservation keeps the system CoM fixed, so a final configuration whose CoM is
  elsewhere cannot have the base at its desired pose: that CoM distance (:func:`base_offset`) is
  the base position error left when the final attitude is exact, whatever the path. The paper's
  arm is redundant for a position target, and on the paper's case this choice lowers that floor
  from 39 mm to 22 mm and the optimum of F from 13.68 to about 5.6 (docs/paper-notes.md).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import scipy.optimize

from .collision import DEFAULT_CLEARANCE
from .exceptions import TaskError, UnreachableTargetError
from .limits import checked_limit, joint_limits, positive_number
from .ranges import DURATION_RANGE, MAX_POSITION, check_range
from .robot import FreeFlyingRobot

#: Default motion duration t_f [s]; see docs/paper-notes.md ("Duration").
DEFAULT_DURATION = 8.0
#: Joint-rate and acceleration bounds of the paper (6.1) [rad/s], [rad/s^2].
PAPER_RATE_LIMIT = np.deg2rad(60.0)
PAPER_ACCELERATION_LIMIT = np.deg2rad(60.0)
#: The ways to choose theta_d from a target position (see the module docstring).
TARGET_IK_METHODS = ("nearest", "min_base_offset")
#: How a plan reaches a target position: ``"exact"`` plans Theta_d with the path so that the end
#: effector ends on the target from the base pose the plan produces (:mod:`planner.reach`);
#: ``"paper"`` is section 6: Theta_d by IK at the initial base pose, then the correction motion
#: of (6.8)-(6.9).
REACH_MODES = ("exact", "paper")


def _vector(name, value, size=None):
    arr = np.array(value, dtype=float).reshape(-1)
    if size is not None and arr.shape != (size,):
        raise TaskError(f"{name} must have {size} values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise TaskError(f"{name} must be finite, got {arr.tolist()}")
    arr.flags.writeable = False
    return arr


def _unit_quaternion(name, value):
    quat = _vector(name, value, 4)
    norm = float(np.linalg.norm(quat))
    if abs(norm - 1.0) > 1e-6:
        raise TaskError(f"{name} must be a unit quaternion [w, x, y, z]; its norm is {norm:.6g}")
    return quat


@dataclass(frozen=True, eq=False)
class Task:
    """A point-to-point task of the free-floating manipulator.

    Attributes
    ----------
    base_position : ndarray (3,)
        Initial origin of the base link frame in the inertial frame [m].
    base_quaternion_wxyz : ndarray (4,)
        Initial base attitude, unit quaternion, scalar first.
    joint_initial : ndarray (n,)
        Initial joint angles Theta_0 [rad].
    target_position : ndarray (3,) or None
        Desired end-effector position in the inertial frame [m].
    target_joints : ndarray (n,) or None
        Desired joint angles Theta_d [rad]; exactly one of the two targets is given.
    duration : float
        Motion duration t_f [s].
    rate_limit : float, ndarray (n,) or "urdf"
        Joint-rate bound |theta_dot_i| <= rate_limit_i [rad/s] (6.1): one number for every
        joint, one per joint, or ``"urdf"`` for the URDF's ``<limit velocity>`` (resolved by
        :meth:`with_robot_limits`).
    acceleration_limit : float or ndarray (n,)
        Joint-acceleration bound [rad/s^2] (6.1), one number or one per joint.
    desired_base_position : ndarray (3,)
        Base position wanted at t_f [m]; the initial one by default.
    desired_base_quaternion_wxyz : ndarray (4,)
        Base attitude wanted at t_f; the initial one by default.
    target_ik : str
        How theta_d is chosen for a target position with ``reach = "paper"``: ``"nearest"``
        (the paper's, default) or ``"min_base_offset"`` (see the module docstring).
    reach : str
        ``"exact"`` (default) or ``"paper"``: see :data:`REACH_MODES`.
    clearance : float
        Distance every checked pair of bodies should keep [m] (:mod:`planner.collision`).
    """

    base_position: np.ndarray
    base_quaternion_wxyz: np.ndarray
    joint_initial: np.ndarray
    target_position: np.ndarray | None = None
    target_joints: np.ndarray | None = None
    duration: float = DEFAULT_DURATION
    rate_limit: float | np.ndarray | str = float(PAPER_RATE_LIMIT)
    acceleration_limit: float | np.ndarray = float(PAPER_ACCELERATION_LIMIT)
    desired_base_position: np.ndarray | None = field(default=None)
    desired_base_quaternion_wxyz: np.ndarray | None = field(default=None)
    target_ik: str = "nearest"
    reach: str = "exact"
    clearance: float = DEFAULT_CLEARANCE

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        set_("base_position", _vector("base_position", self.base_position, 3))
        set_("base_quaternion_wxyz",
             _unit_quaternion("base_quaternion_wxyz", self.base_quaternion_wxyz))
        set_("joint_initial", _vector("joint_initial", self.joint_initial))
        if (self.target_position is None) == (self.target_joints is None):
            raise TaskError("give exactly one of target_position and target_joints")
        if self.target_position is not None:
            set_("target_position", _vector("target_position", self.target_position, 3))
        else:
            set_("target_joints", _vector("target_joints", self.target_joints,
                                          self.joint_initial.size))
        duration = positive_number("duration", self.duration)
        set_("duration", check_range("duration", duration, DURATION_RANGE, TaskError))
        if not (isinstance(self.clearance, (int, float, np.floating))
                and not isinstance(self.clearance, bool)
                and np.isfinite(self.clearance) and self.clearance >= 0):
            raise TaskError(f"clearance must be a finite number >= 0 m, got {self.clearance!r}")
        set_("clearance", float(self.clearance))
        for name in ("rate_limit", "acceleration_limit"):
            set_(name, checked_limit(name, getattr(self, name), urdf=name == "rate_limit"))
        set_("desired_base_position", self.base_position if self.desired_base_position is None
             else _vector("desired_base_position", self.desired_base_position, 3))
        set_("desired_base_quaternion_wxyz", self.base_quaternion_wxyz
             if self.desired_base_quaternion_wxyz is None
             else _unit_quaternion("desired_base_quaternion_wxyz",
                                   self.desired_base_quaternion_wxyz))
        for name in ("base_position", "target_position", "desired_base_position"):
            value = getattr(self, name)
            if value is not None and np.max(np.abs(value)) > MAX_POSITION:
                raise TaskError(f"{name} {value.tolist()} m is too far: positions must lie "
                                f"within +-{MAX_POSITION:g} m")
        if self.target_ik not in TARGET_IK_METHODS:
            raise TaskError(f"target_ik must be one of {', '.join(TARGET_IK_METHODS)}, got "
                            f"{self.target_ik!r}")
        if self.reach not in REACH_MODES:
            raise TaskError(f"reach must be one of {', '.join(REACH_MODES)}, got {self.reach!r}")
        if self.target_joints is not None and self.target_ik != "nearest":
            raise TaskError(f"target_ik = '{self.target_ik}' chooses theta_d for a "
                            "target_position; with target_joints theta_d is given")

    def joint_limits(self, robot: FreeFlyingRobot):
        """The rate and acceleration limits of each joint: :func:`planner.limits.joint_limits`."""
        return joint_limits(self.rate_limit, self.acceleration_limit, robot)

    def with_robot_limits(self, robot: FreeFlyingRobot) -> "Task":
        """Return the task with ``rate_limit`` and ``acceleration_limit`` as per-joint arrays."""
        rate, acc = self.joint_limits(robot)
        return dataclasses.replace(self, rate_limit=rate, acceleration_limit=acc)

    def check_robot(self, robot: FreeFlyingRobot) -> None:
        """Raise :class:`TaskError` unless the joint data fit the robot and its limits."""
        n = robot.n_joints
        self.joint_limits(robot)
        # Stopgap until planner.problem/report use with_robot_limits (issue 12, the lead's
        # wiring): per-joint limits would crash the objective ("urdf") or result.json (arrays).
        for name in ("rate_limit", "acceleration_limit"):
            if np.ndim(getattr(self, name)) != 0 or isinstance(getattr(self, name), str):
                raise TaskError(f"{name} = {_shown(getattr(self, name))}: per-joint limits are "
                                "not wired into the planner yet; give one number")
        for name in ("joint_initial", "target_joints"):
            value = getattr(self, name)
            if value is None:
                continue
            if value.size != n:
                raise TaskError(f"{name} has {value.size} values but the robot has {n} joints "
                                f"({', '.join(robot.joint_names)})")
            outside = np.flatnonzero((value <= robot.lower) | (value >= robot.upper))
            if outside.size:
                i = outside[0]
                raise TaskError(
                    f"{name} of {robot.joint_names[i]} is {value[i]:.6g} rad, outside the URDF "
                    f"limits ({robot.lower[i]:.6g}, {robot.upper[i]:.6g}) (open interval)")


def _shown(value) -> str:
    return repr(value) if isinstance(value, str) else str(np.asarray(value).tolist())


@dataclass(frozen=True)
class IKSolution:
    """Result of :func:`solve_ik`.

    Attributes
    ----------
    joints : ndarray (n,)
        Joint angles reaching the target [rad].
    residual : float
        Remaining end-effector position error [m].
    iterations : int
        Newton iterations used (of the successful start).
    """

    joints: np.ndarray
    residual: float
    iterations: int


def solve_ik(robot: FreeFlyingRobot, target_position, base_position, base_quaternion_wxyz,
             joint_start, tol: float = 1e-10, max_iter: int = 200, restarts: int = 8,
             seed: int = 0) -> IKSolution:
    """Joint angles that put the end effector at ``target_position`` with the base held fixed.

    Damped least squares (Levenberg–Marquardt) on the position residual, starting from
    ``joint_start`` (so the solution is the one nearest the start) and, if that fails, from
    seeded random configurations. Iterates are kept a small margin inside the joint limits.

    Parameters
    ----------
    robot : FreeFlyingRobot
    target_position : array_like (3,)
        Desired end-effector position in the inertial frame [m].
    base_position, base_quaternion_wxyz : array_like
        The (fixed) base pose.
    joint_start : array_like (n,)
        First guess [rad].

    Raises
    ------
    UnreachableTargetError
        If no start gets closer than 1e-6 m; the message says how far the closest point is.
    """
    model = robot.model
    data = model.createData()
    target = np.asarray(target_position, dtype=float)
    q = robot.configuration(base_position, base_quaternion_wxyz, joint_start)
    margin = 1e-6 * (robot.upper - robot.lower)
    lo, hi = robot.lower + margin, robot.upper - margin
    rng = np.random.default_rng(seed)
    starts = [np.asarray(joint_start, float)] + [rng.uniform(lo, hi) for _ in range(restarts)]
    best = None
    for theta in starts:
        theta = np.clip(np.array(theta, dtype=float), lo, hi)
        damping = 1e-3
        for it in range(1, max_iter + 1):
            q[7:] = theta
            pin.framesForwardKinematics(model, data, q)
            err = target - data.oMf[robot.ee_frame_id].translation
            res = float(np.linalg.norm(err))
            if res < tol:
                break
            pin.computeJointJacobians(model, data, q)
            jac = pin.getFrameJacobian(model, data, robot.ee_frame_id,
                                       pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping ** 2 * np.eye(3), err)
            theta = np.clip(theta + step, lo, hi)
        if best is None or res < best.residual:
            best = IKSolution(joints=theta.copy(), residual=res, iterations=it)
        if best.residual < tol:
            break
    if best.residual > 1e-6:
        raise UnreachableTargetError(
            f"target_position {np.round(target, 4).tolist()} m is out of reach: "
            f"the closest end-effector position found is {best.residual:.4g} m away",
            distance=best.residual)
    return best


def system_com(robot: FreeFlyingRobot, base_position, base_quaternion_wxyz, joints) -> np.ndarray:
    """Centre of mass of the whole system in the inertial frame [m]."""
    q = robot.configuration(base_position, base_quaternion_wxyz, joints)
    return pin.centerOfMass(robot.model, robot.model.createData(), q).copy()


def base_offset(robot: FreeFlyingRobot, task: Task, theta_final) -> float:
    """How far the base must end from its desired pose if the joints end at `theta_final` [m].

    Linear momentum is zero, so the system CoM stays where it starts. With the joints at
    `theta_final` and the base at its desired pose the CoM would be elsewhere; the distance is
    the base position error of any path that ends with the desired attitude exactly.
    """
    start = system_com(robot, task.base_position, task.base_quaternion_wxyz, task.joint_initial)
    final = system_com(robot, task.desired_base_position, task.desired_base_quaternion_wxyz,
                       theta_final)
    return float(np.linalg.norm(final - start))


def solve_ik_min_base_offset(robot: FreeFlyingRobot, task: Task, nearest: IKSolution,
                             starts: int = 24, seed: int = 0) -> IKSolution:
    """The IK solution, with the base at its desired pose, whose system CoM is nearest the start.

    Minimizes ``|c(theta) - c_0|^2`` (``c`` the system CoM with the base at the desired pose,
    ``c_0`` the system CoM at the start, which momentum conservation keeps) subject to the end
    effector on ``task.target_position``, inside the joint limits: SLSQP with analytic
    Jacobians from `nearest`, ``theta_0`` and `starts` seeded random configurations; each
    candidate is finished by :func:`solve_ik` and the one with the smallest offset (ties: the
    nearest ``theta_0``) is returned. Deterministic for a given `seed`.

    Parameters
    ----------
    robot : FreeFlyingRobot
    task : Task
        With a ``target_position``.
    nearest : IKSolution
        The paper's solution (:func:`solve_ik` from ``theta_0``); returned if nothing better is
        found.

    Returns
    -------
    IKSolution
    """
    model = robot.model
    data = model.createData()
    target = np.asarray(task.target_position, dtype=float)
    base = (task.desired_base_position, task.desired_base_quaternion_wxyz)
    goal = system_com(robot, task.base_position, task.base_quaternion_wxyz, task.joint_initial)
    margin = 1e-6 * (robot.upper - robot.lower)
    lo, hi = robot.lower + margin, robot.upper - margin
    cache: dict = {}

    def kinematics(theta):
        key = theta.tobytes()
        if key not in cache:
            q = robot.configuration(*base, theta)
            com = pin.centerOfMass(model, data, q).copy()
            com_jac = pin.jacobianCenterOfMass(model, data, q)[:, 6:].copy()
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            ee = data.oMf[robot.ee_frame_id].translation.copy()
            ee_jac = pin.getFrameJacobian(model, data, robot.ee_frame_id,
                                          pin.LOCAL_WORLD_ALIGNED)[:3, 6:].copy()
            cache.clear()
            cache[key] = (com, com_jac, ee, ee_jac)
        return cache[key]

    def offset2(theta):
        com, com_jac, _, _ = kinematics(theta)
        return float(np.sum((com - goal) ** 2)), 2.0 * com_jac.T @ (com - goal)

    constraint = {"type": "eq", "fun": lambda t: kinematics(t)[2] - target,
                  "jac": lambda t: kinematics(t)[3]}
    rng = np.random.default_rng(seed)
    candidates = [nearest.joints, task.joint_initial] + [rng.uniform(lo, hi)
                                                          for _ in range(starts)]
    best, best_key = nearest, (base_offset(robot, task, nearest.joints), 0.0)
    for start in candidates:
        found = scipy.optimize.minimize(
            offset2, np.clip(start, lo, hi), jac=True, method="SLSQP",
            bounds=scipy.optimize.Bounds(lo, hi), constraints=[constraint],
            options={"maxiter": 300, "ftol": 1e-14})
        try:  # finish on the target exactly (SLSQP meets the constraint only to ~1e-8)
            ik = solve_ik(robot, target, *base, found.x, restarts=0)
        except UnreachableTargetError:
            continue
        key = (round(base_offset(robot, task, ik.joints), 12),
               float(np.linalg.norm(ik.joints - task.joint_initial)))
        if key < best_key:
            best, best_key = ik, key
    return best
