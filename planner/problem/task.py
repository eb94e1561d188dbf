"""The planning task: where the system starts, where the end effector must go, and the limits.

The paper's target joint angles Theta_d come from inverse kinematics of the desired
end-effector position (:mod:`planner.model.ik`); ``Task.target_ik`` chooses how:

- ``"nearest"`` (the paper's, default): the IK solution nearest ``theta_0``, with the base held
  at its initial pose (:func:`planner.model.ik.solve_ik`).
- ``"min_base_offset"``: of all IK solutions with the base at its *desired* final pose, the one
  that puts the system centre of mass nearest where it is
  (:func:`planner.problem.target_ik.solve_ik_min_base_offset`; the momentum floor of
  :func:`planner.model.momentum.base_offset`). On the paper's case this lowers that floor from 39
  mm
  to 22 mm and the optimum of F (paper reach) from 13.68 to 7.08 (docs/paper-notes.md).

With ``reach = "exact"`` (the default) Theta_d is planned with the path
(:mod:`planner.dynamics.reach`) and this IK solution is only the search's start.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from planner.collision.environment import EnvironmentBody
from planner.collision.geometry import DEFAULT_CLEARANCE
from planner.core.errors import TaskError
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.core.ranges import (
    CLEARANCE_RANGE,
    DURATION_RANGE,
    MAX_BASE_ANGULAR_SPEED,
    MAX_BASE_SPEED,
    MAX_POSITION,
    check_range,
)
from planner.model.robot import FreeFlyingRobot
from planner.problem.limits import checked_limit, joint_limits, positive_number

#: Default motion duration t_f [s]; see docs/paper-notes.md ("Section 4 and 6", duration t_f).
DEFAULT_DURATION = 8.0
#: ``[task] duration`` asking for the time-optimal law along the planned path (TOPP-RA).
TIME_OPTIMAL = "min"
#: ``[task] duration`` asking for the least uniform scale of the planned path.
UNIFORM_MINIMUM = "min-uniform"
#: The ``[task] duration`` values asking for the least t_f; the search then runs at
#: :data:`DEFAULT_DURATION` and the plan is retimed after it (planner.solve.mintime).
MINIMUM_TIME = (TIME_OPTIMAL, UNIFORM_MINIMUM)


def minimum_time_mode(value) -> str | None:
    """A ``minimum_time`` setting as one of :data:`MINIMUM_TIME`, or None (the task's t_f).

    ``True`` is :data:`TIME_OPTIMAL` and ``False`` None (the setting was a bool before the
    uniform scale became ``"min-uniform"``).
    """
    if value is None or value is False:
        return None
    if value is True:
        return TIME_OPTIMAL
    if isinstance(value, str) and value in MINIMUM_TIME:
        return value
    raise TaskError(f"minimum_time must be one of {', '.join(map(repr, MINIMUM_TIME))} or None, "
                    f"got {value!r}")
#: Joint-rate and acceleration bounds of the paper eq. (6.1) [rad/s], [rad/s^2].
PAPER_RATE_LIMIT = np.deg2rad(60.0)
PAPER_ACCELERATION_LIMIT = np.deg2rad(60.0)
#: The ways to choose theta_d from a target position (see the module docstring).
TARGET_IK_METHODS = ("nearest", "min_base_offset")
#: How a plan reaches a target position: ``"exact"`` plans Theta_d with the path so that the end
#: effector ends on the target from the base pose the plan produces
#: (:mod:`planner.dynamics.reach`); ``"paper"`` is section 6: Theta_d by IK at the initial base
#: pose, then the correction motion of eqs. (6.8)-(6.9).
REACH_MODES = ("exact", "paper")
#: What ``desired_base_position`` / ``desired_base_quaternion_wxyz`` default to: ``"initial"``,
#: the initial base pose; ``"drift"``, where the free drift of the system (the arm locked at
#: Theta_0, a torque-free rigid body with the momentum of ``base_twist``) takes the base at t_f
#: (docs/momentum.md). At zero momentum the two are the same pose.
DESIRED_BASE_MODES = ("initial", "drift")


def checked_twist(value, error: type = TaskError, name: str = "base_twist") -> np.ndarray | None:
    """``[task] base_twist`` as a read-only array (6,), or None for None.

    Six finite numbers; the linear speed at most :data:`MAX_BASE_SPEED` m/s and the angular
    speed at most :data:`MAX_BASE_ANGULAR_SPEED` rad/s (:mod:`planner.core.ranges` argues them).
    """
    if value is None:
        return None
    try:
        twist = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise error(f"{name} must be 6 numbers [vx, vy, vz, wx, wy, wz], got {value!r}"
                    ) from None
    if twist.shape != (6,):
        raise error(f"{name} must have 6 values [vx, vy, vz, wx, wy, wz] (m/s, rad/s), "
                    f"got {twist.size}")
    if not np.all(np.isfinite(twist)):
        raise error(f"{name} must be finite, got {twist.tolist()}")
    speed, spin = float(np.linalg.norm(twist[:3])), float(np.linalg.norm(twist[3:]))
    if speed > MAX_BASE_SPEED:
        raise error(f"{name} linear speed {speed:g} m/s is above {MAX_BASE_SPEED:g} m/s "
                    "(a unit mistake? the twist is in m/s and rad/s)")
    if spin > MAX_BASE_ANGULAR_SPEED:
        raise error(f"{name} angular speed {spin:g} rad/s is above "
                    f"{MAX_BASE_ANGULAR_SPEED:g} rad/s (a unit mistake? the twist is in m/s and "
                    "rad/s, not deg/s)")
    twist.flags.writeable = False
    return twist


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


#: Largest ``approach_distance`` [m] (a straight final approach, not a second plan).
MAX_APPROACH_DISTANCE = 1.0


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
        Joint-rate bound |theta_dot_i| <= rate_limit_i [rad/s] eq. (6.1): one number for every
        joint, one per joint, or ``"urdf"`` for the URDF's ``<limit velocity>`` (resolved by
        :meth:`with_robot_limits`).
    acceleration_limit : float or ndarray (n,)
        Joint-acceleration bound [rad/s^2] eq. (6.1), one number or one per joint.
    desired_base_position : ndarray (3,)
        Base position wanted at t_f [m]; by default the initial one, or with
        ``desired_base = "drift"`` where the free drift takes the base (see ``desired_base``).
    desired_base_quaternion_wxyz : ndarray (4,)
        Base attitude wanted at t_f; by default as ``desired_base_position``.
    target_ik : str
        How theta_d is chosen for a target position with ``reach = "paper"``: ``"nearest"``
        (the paper's, default) or ``"min_base_offset"`` (see the module docstring).
    reach : str
        ``"exact"`` (default) or ``"paper"``: see :data:`REACH_MODES`.
    clearance : float
        Distance every checked pair of bodies should keep [m] (:mod:`planner.collision.geometry`).
    base_twist : ndarray (6,) or None
        Initial base twist ``[v, omega]`` with the arm at rest: the linear velocity of the base
        frame's origin [m/s] and the angular velocity [rad/s], both in the inertial frame. The
        momentum it gives is conserved along the plan (:mod:`planner.model.momentum`); None or
        zeros: the system at rest.
    desired_base : str
        :data:`DESIRED_BASE_MODES`: what the desired final base pose is when it is not given.
        With ``"drift"`` a desired pose not given stays None until :meth:`with_drift` fills it
        (:class:`planner.problem.problem.PlanningProblem` does, knowing the robot).
    target_orientation_wxyz : ndarray (4,) or None
        Desired attitude of the end-effector frame (``[robot] ee_frame``) in the inertial frame,
        unit quaternion, scalar first (stored normalized), beside ``target_position``: a pose
        target. Exact reach then holds for the pose (position and orientation); ``reach =
        "paper"`` and ``target_ik = "min_base_offset"`` are refused with it (their IK and
        correction are the position's). None: the position alone.
    environment : tuple of EnvironmentBody
        Bodies fixed in the inertial frame that every arm link keeps ``clearance`` from
        (``[[environment]]``, :mod:`planner.collision.environment`).
    approach_distance : float
        ``d`` [m], 0 (off) or in (0, 1]: the planned motion ends at the pre-grasp pose, the
        target pose moved by ``-d`` along the target frame's z axis (:attr:`reach_position`),
        and a straight approach segment (:mod:`planner.solve.approach`) then moves the end
        effector onto the target along that axis. Needs ``target_orientation_wxyz``.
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
    base_twist: np.ndarray | None = None
    desired_base: str = "initial"
    target_orientation_wxyz: np.ndarray | None = None
    environment: tuple = ()
    approach_distance: float = 0.0

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if self.target_orientation_wxyz is not None:
            set_("target_orientation_wxyz", _unit_quaternion("target_orientation_wxyz",
                                                             self.target_orientation_wxyz))
        environment = tuple(self.environment)
        if not all(isinstance(body, EnvironmentBody) for body in environment):
            raise TaskError("environment must be a tuple of EnvironmentBody")
        names = [body.name for body in environment]
        if len(set(names)) != len(names):
            raise TaskError(f"environment body names must be unique, got {names}")
        set_("environment", environment)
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
        set_("clearance", check_range("clearance", self.clearance, CLEARANCE_RANGE, TaskError,
                                      " m"))
        for name in ("rate_limit", "acceleration_limit"):
            set_(name, checked_limit(name, getattr(self, name), urdf=name == "rate_limit"))
        set_("base_twist", checked_twist(self.base_twist))
        if self.desired_base not in DESIRED_BASE_MODES:
            raise TaskError(f"desired_base must be one of "
                            f"{', '.join(map(repr, DESIRED_BASE_MODES))}, got "
                            f"{self.desired_base!r}")
        drift = self.desired_base == "drift"
        if self.desired_base_position is not None:
            set_("desired_base_position",
                 _vector("desired_base_position", self.desired_base_position, 3))
        elif not drift:
            set_("desired_base_position", self.base_position)
        if self.desired_base_quaternion_wxyz is not None:
            set_("desired_base_quaternion_wxyz", _unit_quaternion(
                "desired_base_quaternion_wxyz", self.desired_base_quaternion_wxyz))
        elif not drift:
            set_("desired_base_quaternion_wxyz", self.base_quaternion_wxyz)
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
        if self.target_orientation_wxyz is not None:
            self._check_orientation(set_)
        self._check_approach(set_)
        if self.target_joints is not None and self.target_ik != "nearest":
            raise TaskError(f"target_ik = '{self.target_ik}' chooses theta_d for a "
                            "target_position; with target_joints theta_d is given")

    @property
    def reach_position(self) -> np.ndarray | None:
        """Where the planned motion puts the end effector [m] (the exact reach's target).

        The target position, or with ``approach_distance`` d the pre-grasp point
        ``target - d z_t`` (z_t the target frame's z axis in the inertial frame), from which the
        approach segment moves onto the target.
        """
        if not self.approach_distance:
            return self.target_position
        return self.target_position - self.approach_distance * self.approach_axis

    @property
    def approach_axis(self) -> np.ndarray | None:
        """The target frame's z axis in the inertial frame (unit), with an approach; else None."""
        if not self.approach_distance:
            return None
        return quaternion_wxyz_to_rotation(self.target_orientation_wxyz)[:, 2].copy()

    def _check_approach(self, set_) -> None:
        """Check ``approach_distance``: 0, or in (0, 1] m with a target orientation."""
        d = self.approach_distance
        if (isinstance(d, bool) or not isinstance(d, (int, float, np.floating))
                or not np.isfinite(d) or not (d == 0 or 0 < d <= MAX_APPROACH_DISTANCE)):
            raise TaskError(f"approach_distance must be 0 (off) or a distance in (0, "
                            f"{MAX_APPROACH_DISTANCE:g}] m, got {d!r}")
        set_("approach_distance", float(d))
        if d and self.target_orientation_wxyz is None:
            raise TaskError("approach_distance moves the end effector along the target frame's "
                            "z axis: give target_orientation_wxyz (or target_frame) with it")
        if d and self.moving:
            raise TaskError("approach_distance needs the system at rest (no base_twist): the "
                            "approach segment's path assumes zero momentum")

    @property
    def moving(self) -> bool:
        """Whether the system has momentum (a non-zero ``base_twist``)."""
        return self.base_twist is not None and bool(np.any(self.base_twist != 0.0))

    @property
    def drift_pending(self) -> bool:
        """Whether part of the desired base pose waits for the free drift (:meth:`with_drift`)."""
        return self.desired_base_position is None or self.desired_base_quaternion_wxyz is None

    def with_drift(self, rotation=None, position=None) -> "Task":
        """The task with each desired base quantity not given set to the drift pose at t_f.

        ``rotation`` (3, 3) and ``position`` (3,) [m]: where the free drift takes the base
        (:func:`planner.problem.problem.resolve_drift` computes them). Without momentum the
        drift is no motion: the initial pose itself, and no pose need be given. A task whose
        desired pose is complete is returned as it is.
        """
        if not self.drift_pending:
            return self
        if not self.moving:
            rotation = position = None
        changes = {}
        if self.desired_base_position is None:
            changes["desired_base_position"] = (self.base_position if position is None
                                                else np.asarray(position, dtype=float))
        if self.desired_base_quaternion_wxyz is None:
            changes["desired_base_quaternion_wxyz"] = (
                self.base_quaternion_wxyz if rotation is None
                else rotation_to_quaternion_wxyz(np.asarray(rotation, dtype=float)))
        return dataclasses.replace(self, **changes)
    def _check_orientation(self, set_) -> None:
        """Check and normalize ``target_orientation_wxyz`` and what it may go with."""
        quat = _unit_quaternion("target_orientation_wxyz", self.target_orientation_wxyz)
        quat = np.array(quat / np.linalg.norm(quat))
        quat.flags.writeable = False
        set_("target_orientation_wxyz", quat)
        if self.target_position is None:
            raise TaskError("target_orientation_wxyz is the attitude of the end effector at "
                            "target_position: give a target_position with it (not "
                            "target_joints)")
        if self.reach == "paper":
            raise TaskError("reach = 'paper' corrects the end-effector position only (eqs. "
                            "(6.8)-(6.9)); a target_orientation_wxyz needs reach = 'exact'")
        if self.target_ik != "nearest":
            raise TaskError(f"target_ik = '{self.target_ik}' chooses theta_d for a "
                            "target_position alone; with target_orientation_wxyz use 'nearest'")

    def joint_limits(self, robot: FreeFlyingRobot):
        """The rate and acceleration limits of each joint.

        See :func:`planner.problem.limits.joint_limits`.
        """
        return joint_limits(self.rate_limit, self.acceleration_limit, robot)

    def with_robot_limits(self, robot: FreeFlyingRobot) -> "Task":
        """Return the task with ``rate_limit`` and ``acceleration_limit`` as per-joint arrays."""
        rate, acc = self.joint_limits(robot)
        return dataclasses.replace(self, rate_limit=rate, acceleration_limit=acc)

    def check_robot(self, robot: FreeFlyingRobot) -> None:
        """Raise :class:`TaskError` unless the joint data fit the robot and its limits."""
        n = robot.n_joints
        self.joint_limits(robot)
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
