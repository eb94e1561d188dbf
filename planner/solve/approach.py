"""The straight final approach onto a pose target (``[task] approach_distance``).

With an approach distance d the planned motion ends at the pre-grasp pose, the target pose moved
by ``-d`` along the target frame's z axis (:attr:`planner.problem.task.Task.reach_position`),
reached exactly from the base pose the motion produces. This module builds the segment after
it: the end effector moves along the straight line onto the target with the orientation held,
on the rest-to-rest profile ``sigma(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` of the line.

The joint path is a member of the clamped B-spline family (:mod:`planner.paths.bspline`), so
the segment is a :class:`~planner.paths.segment.Segment` like the others: rolled out,
sampled, checked for collisions and limits and exported unchanged (result.json names its family
in the segment's entry). Its control points come from Newton iterations on the free-floating
kinematics at :data:`FIT_SAMPLES` instants ``tau_k`` of the line:

1. first guess: the pose IK of every point ``p(tau_k)`` with the base held at the start pose
   (:func:`planner.model.ik.fixed_base_ik`, each from the previous joints);
2. fit the interior control points to the joints (least squares; the three control points at
   each end are the start and end joints, so the segment starts and ends at rest);
3. roll the member out (momentum conservation, :func:`planner.dynamics.rollout.rollout`; at
   the end the converged final base pose the result reports,
   :func:`planner.dynamics.rollout.converged_final_pose`) and correct every sample's joints by
   the least-squares solution of ``J* dtheta = e_k``: ``e_k`` its end-effector pose error in the
   inertial frame, ``J*`` the generalized Jacobian (eq. (2.17),
   :func:`planner.model.coupling.generalized_jacobian`), which includes the base's reaction;

and back to 2 until the end's pose error is below :data:`FIXED_POINT_TOLERANCE` and the path's
stops improving. The end effector so ends on the target pose; along the way the deviation from
the axis is what the fit leaves, measured densely by :func:`approach_record`. With zero momentum
the base motion depends on the path only, so the duration is free: the shortest at which the
family's provable peak bounds keep the joint rate and acceleration limits (with a margin), at
least :data:`MIN_DURATION`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.lie import rotation_to_quaternion_wxyz
from planner.dynamics.rollout import Discretization, converged_final_pose, rollout
from planner.model.coupling import generalized_jacobian
from planner.model.ik import fixed_base_ik, inner_limits, unreachable
from planner.paths.bspline import BSplineFamily, basis_tables
from planner.paths.segment import APPROACH, Segment

#: Free control points per joint of the approach's B-spline.
CONTROL_POINTS = 24
#: Instants on the line where the IK is solved and the spline fitted.
FIT_SAMPLES = 241
#: The iterations stop once the end's pose error is below this [m + rad] and the path's
#: largest no longer halves.
FIXED_POINT_TOLERANCE = 1e-12
#: At most this many iterations.
MAX_ITERATIONS = 12
#: Shortest approach [s] (a duration the limits alone would make shorter).
MIN_DURATION = 0.5
#: The duration is this much above the shortest the peak bounds allow.
DURATION_MARGIN = 1.05
#: Instants of the dense check of the approach (:func:`approach_record`).
CHECK_SAMPLES = 2001


def line_profile(tau) -> np.ndarray:
    """``sigma(tau)``: the fraction of the line covered at normalized time tau (rest to rest)."""
    tau = np.asarray(tau, dtype=float)
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)


@dataclass(frozen=True)
class Approach:
    """Outcome of :func:`approach_segment`.

    Attributes
    ----------
    segment : Segment
        The approach (kind :data:`APPROACH`).
    iterations : int
        Fixed-point iterations used.
    """

    segment: Segment
    iterations: int


def approach_segment(problem, start_joints, start_rotation, start_position,
                     start_time: float) -> Approach:
    """The straight approach from the pre-grasp pose onto the target.

    Parameters
    ----------
    problem : PlanningProblem
        With ``task.approach_distance`` > 0 (and so a target orientation).
    start_joints : array_like (n,)
        Joints at the pre-grasp pose (the planned segment's end) [rad].
    start_rotation, start_position : array_like
        Base pose there (the planned segment's converged final pose).
    start_time : float
        When the approach starts [s].

    Raises
    ------
    UnreachableTargetError
        If a point of the line has no IK solution near the previous one.
    """
    robot, task = problem.robot, problem.task
    target_rotation = np.asarray(problem.target_rotation, dtype=float)
    rot0, pos0 = np.asarray(start_rotation, float), np.asarray(start_position, float)
    theta0 = np.asarray(start_joints, dtype=float)
    tau = np.linspace(0.0, 1.0, FIT_SAMPLES)
    line = task.reach_position + np.outer(line_profile(tau) * task.approach_distance,
                                          task.approach_axis)
    lower, upper = inner_limits(robot)
    # the first guess: the pose IK of the line with the base held at the start pose
    joints = _line_ik(robot, line, target_rotation, rot0, pos0, theta0, lower, upper)
    ((ends, basis_free),) = basis_tables(tau, 1.0, 0, CONTROL_POINTS)
    data = robot.model.createData()
    worst = np.inf
    for it in range(1, MAX_ITERATIONS + 1):
        family = BSplineFamily(theta0, joints[-1], problem.trajectory.lower,
                               problem.trajectory.upper, 1.0, control_points=CONTROL_POINTS)
        shape = _fit(joints, theta0, ends, basis_free)
        joints = family.evaluate(shape, tau, derivatives=0)[0][0]
        motion = rollout(robot, family, shape[None], rot0, pos0,
                         Discretization(steps=FIT_SAMPLES - 1,
                                        order=problem.discretization.order), record=True)
        rots, poss = motion.rotation[0].copy(), motion.position[0].copy()
        end = converged_final_pose(robot, family, shape, rot0, pos0, problem.discretization)
        rots[-1], poss[-1] = end.rotation, end.position
        # Newton step of every sample on its pose error through the generalized Jacobian
        # (eq. (2.17)): the joint change that moves the end effector there, base reaction
        # included; the start is the pre-grasp joints, held
        last, worst = worst, 0.0
        for k in range(1, tau.size):
            q = robot.configuration(poss[k], rotation_to_quaternion_wxyz(rots[k]), joints[k])
            error = _pose_error(robot, data, q, line[k], target_rotation)
            worst = max(worst, float(np.linalg.norm(error)))
            joints[k] = joints[k] + np.linalg.lstsq(generalized_jacobian(robot, q, data),
                                                    error, rcond=None)[0]
        # done when the end is on the target and the path no longer improves (its floor: how
        # well the planned segment reached the pre-grasp pose, which the approach starts from)
        if float(np.linalg.norm(error)) < FIXED_POINT_TOLERANCE and worst > 0.5 * last:
            break
    if not worst <= 1e-6:
        raise unreachable(task.target_position, worst)
    family = family.with_endpoints(theta0, joints[-1])
    shape = _fit(joints, theta0, ends, basis_free)
    family, shape = _timed(family, shape, task)
    return Approach(Segment(family, shape, family.theta_final, start_time, APPROACH), it)


def _line_ik(robot, line, target_rotation, rot, pos, theta0, lower, upper) -> np.ndarray:
    """Pose IK (T, n) of every point of ``line``, base held at ``rot, pos``, each from the last."""
    out = np.empty((line.shape[0], theta0.size))
    out[0] = theta0
    for k in range(1, line.shape[0]):
        theta = fixed_base_ik(robot, line[k], rot, pos, out[k - 1], lower, upper,
                              target_rotation=target_rotation)[0]
        miss = _pose_miss(robot, rot, pos, theta, line[k], target_rotation)
        if not miss <= 1e-6:
            raise unreachable(line[k], miss)
        out[k] = theta
    return out


def _pose_miss(robot, rot, pos, theta, point, target_rotation) -> float:
    """Position [m] plus orientation [rad] miss of the end-effector frame (Pinocchio)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data,
                                robot.configuration(pos, rotation_to_quaternion_wxyz(rot),
                                                    theta))
    frame = data.oMf[robot.ee_frame_id]
    return float(np.linalg.norm(frame.translation - point)
                 + np.linalg.norm(pin.log3(frame.rotation @ target_rotation.T)))


def _pose_error(robot, data, q, point, target_rotation) -> np.ndarray:
    """``[p_t - p_e; log(R_t R_e^T)]`` (6,) at ``q``: the pose error in the inertial frame."""
    pin.framesForwardKinematics(robot.model, data, q)
    frame = data.oMf[robot.ee_frame_id]
    return np.concatenate([point - frame.translation,
                           pin.log3(target_rotation @ frame.rotation.T)])


def _fit(joints, theta0, ends, basis_free) -> np.ndarray:
    """Interior control points (n K,) whose spline is nearest ``joints`` (T, n) at the samples.

    ``ends`` (2, T) are the summed bases of the three fixed control points at each end,
    ``basis_free`` (K, T) those of the interior ones (:func:`planner.paths.bspline.basis_tables`).
    """
    fixed = np.outer(ends[0], theta0) + np.outer(ends[1], joints[-1])
    free, *_ = np.linalg.lstsq(basis_free.T, joints - fixed, rcond=None)
    return free.T.reshape(-1)


def _timed(family: BSplineFamily, shape, task) -> tuple:
    """The same path on the shortest duration whose peak bounds keep the limits (margin)."""
    rate_limit, acc_limit = (np.asarray(v, dtype=float) for v in (task.rate_limit,
                                                                    task.acceleration_limit))
    rate, acc = (b[0] for b in family.peak_derivative_bounds(shape[None]))
    scale = family.duration * max(float(np.max(rate / rate_limit)),
                                  float(np.sqrt(np.max(acc / acc_limit))))
    duration = max(MIN_DURATION, DURATION_MARGIN * scale)
    return family.with_endpoints(family.theta_initial, family.theta_final, duration), shape


def approach_record(problem, segment: Segment, start_rotation, start_position) -> dict:
    """The approach checked densely: deviation from the axis, orientation held, the ends.

    At :data:`CHECK_SAMPLES` instants the base pose is rolled out from the approach's start and
    the end-effector frame placed by Pinocchio (``framesForwardKinematics``, not the planner's
    kinematics). ``max_axis_deviation`` is the largest distance of the end effector from the
    target's z axis [m], ``max_orientation_deviation_deg`` the largest angle of its frame from
    the target orientation, ``start_miss`` the distance from the pre-grasp point at the start
    [m]; ``distance`` [m], ``start_time`` and ``duration`` [s] describe the segment.
    """
    robot, task = problem.robot, problem.task
    motion = rollout(robot, segment.trajectory, segment.shape[None],
                     np.asarray(start_rotation, float), np.asarray(start_position, float),
                     Discretization(steps=CHECK_SAMPLES - 1, order=problem.discretization.order),
                     record=True, theta_final=segment.theta_final[None])
    theta = segment.evaluate(motion.times, derivatives=0)[0]
    data = robot.model.createData()
    target_rotation = np.asarray(problem.target_rotation, dtype=float)
    axis, goal = task.approach_axis, np.asarray(task.target_position, dtype=float)
    off, turn = np.empty(theta.shape[0]), np.empty(theta.shape[0])
    ee = np.empty((theta.shape[0], 3))
    for k in range(theta.shape[0]):
        q = robot.configuration(motion.position[0, k],
                                rotation_to_quaternion_wxyz(motion.rotation[0, k]), theta[k])
        pin.framesForwardKinematics(robot.model, data, q)
        frame = data.oMf[robot.ee_frame_id]
        ee[k] = frame.translation
        rel = frame.translation - goal
        off[k] = np.linalg.norm(rel - (rel @ axis) * axis)
        turn[k] = np.linalg.norm(pin.log3(frame.rotation @ target_rotation.T))
    return {"distance": task.approach_distance, "start_time": segment.start_time,
            "duration": segment.duration, "checked_instants": int(theta.shape[0]),
            "max_axis_deviation": float(off.max()),
            "max_orientation_deviation_deg": float(np.degrees(turn.max())),
            "start_miss": float(np.linalg.norm(ee[0] - task.reach_position)),
            "axis": axis.tolist(), "pregrasp_position": task.reach_position.tolist()}


__all__ = ["APPROACH", "Approach", "approach_record", "approach_segment", "line_profile"]
