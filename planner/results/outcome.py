"""What a plan does when executed: its motion segments, sampled, and the state at the end.

With exact reach (the default) the motion is one segment that ends on the target. With
``reach = "paper"`` it is the paper's section 6: the planned motion to Theta_d (IK at the initial
base pose), then the end-effector correction of eqs. (6.8)-(6.9) as a second segment of the same
duration (:mod:`planner.solve.correction`). The outcome reports the state at the end of
*everything* the user executes: the final base pose and its errors, F and its terms, the peak base
disturbance along the way, and how far the end effector ends from the target.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize_scalar

from planner.collision.clearance import DENSE_SAMPLES
from planner.core.errors import TaskError, UnreachableTargetError
from planner.core.lie import rotation_to_quaternion_wxyz
from planner.dynamics.rollout import (
    Discretization,
    converged_final_pose,
    free_drift,
    pose_between,
    rollout,
)
from planner.model.ik import ik_branches, same_branch
from planner.paths.segment import APPROACH, CORRECTION, PLAN, Segment
from planner.problem.limits import check_limits
from planner.problem.objective import attitude_degrees, combine, quaternion_error
from planner.problem.problem import drift_discretization
from planner.solve.approach import approach_record, approach_segment
from planner.solve.correction import correct_end_effector
from planner.solve.mintime import time_optimal

#: Intervals per segment of the sampled trajectory in result.json.
TRAJECTORY_INTERVALS = 200
#: A plan whose end effector ends farther than this from the target has not reached it [m].
REACHED_TOLERANCE = 1e-6
#: A plan whose end-effector frame ends turned farther than this from a target orientation
#: has not reached it [rad].
REACHED_ORIENTATION_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Outcome:
    """The executed plan.

    Attributes
    ----------
    segments : tuple of Segment
    samples : dict of ndarray
        ``t``, ``joints``, ``joint_rates``, ``joint_accelerations``, ``base_position``,
        ``base_quaternion_wxyz``, ``ee_position``, ``com_position``, ``segment`` over all
        segments.
    terms : dict of float
        Each term of F at the end of everything.
    fitness : float
    quaternion_error, position_error : ndarray (4,), (3,)
        Final base errors from the desired pose (eq. (3.15)).
    base_final : dict
        ``position`` and ``quaternion_wxyz`` of the base at the end (for one segment, the
        objective's own rollout, so the errors and F match it exactly).
    target : ndarray (3,)
        End-effector target in the inertial frame [m].
    ee_miss : float
        End-effector distance from the target at the end [m].
    first_motion : dict
        The first segment's own final state (the paper's figures), before any correction.
    correction : dict or None
        What the correction did (paper reach), ``{"failed": reason}`` if it failed.
    collision : PathClearance or None
        The exact (coal) check of every segment on a dense grid: where the motion comes
        closest to a collision (None without collision geometry).
    limits : LimitCheck or None
        The peak joint rates and accelerations over every segment, checked densely and
        bounded provably (:func:`planner.problem.limits.check_limits`).
    ee_final : ndarray (3,) or None
        End-effector position at the end [m], from the converged final base pose.
    peak : dict or None
        :meth:`base_peak`, maximized densely (:func:`dense_base_peak`); None: over the samples.
    final_steps : tuple of int
        Rollout steps of each segment's converged final pose (:func:`converged_poses`).
    ee_orientation_error : float or None
        With a target orientation, the angle between the end-effector frame at the end and the
        target frame [rad] (Pinocchio, from the sampled final base pose and joints); else None.
    ik_branches : dict or None
        With a target orientation, the pose's IK branches (:func:`ik_branch_record`).
    approach : dict or None
        With ``[task] approach_distance``: the approach segment checked densely
        (:func:`planner.solve.approach.approach_record`, plus its fixed point's
        ``iterations``), or ``{"failed": reason}``; None when off.
    """

    segments: tuple
    samples: dict
    terms: dict
    fitness: float
    quaternion_error: np.ndarray
    position_error: np.ndarray
    base_final: dict
    target: np.ndarray
    ee_miss: float
    first_motion: dict
    correction: dict | None
    collision: object = None
    limits: object = None
    ee_final: np.ndarray | None = None
    peak: dict | None = None
    final_steps: tuple = ()
    ee_orientation_error: float | None = None
    ik_branches: dict | None = None
    approach: dict | None = None

    @property
    def collision_free(self) -> bool | None:
        """Whether no checked pair touches anywhere along the motion (None: not checked)."""
        return None if self.collision is None else self.collision.collision_free

    @property
    def clearance_kept(self) -> bool | None:
        """Whether every checked pair kept its clearance threshold throughout (None: unchecked).

        The threshold is ``[task] clearance``, or a pair's start distance if it starts closer
        (:attr:`PlanningProblem.mesh_thresholds`); checked by coal on the meshes.
        """
        return None if self.collision is None else self.collision.kept

    @property
    def reached(self) -> bool:
        """Whether the end effector ends within :data:`REACHED_TOLERANCE` of the target.

        With a target orientation also within :data:`REACHED_ORIENTATION_TOLERANCE` of it.
        """
        turned = self.ee_orientation_error
        return bool(self.ee_miss <= REACHED_TOLERANCE
                    and (turned is None or turned <= REACHED_ORIENTATION_TOLERANCE))

    @property
    def ee_orientation_error_deg(self) -> float | None:
        """:attr:`ee_orientation_error` in degrees (None without a target orientation)."""
        turned = self.ee_orientation_error
        return None if turned is None else float(np.degrees(turned))

    @property
    def attitude_deg(self) -> float:
        """Final base attitude change from the desired attitude [deg]."""
        return float(attitude_degrees(np.linalg.norm(self.quaternion_error[1:])))

    def base_peak(self) -> dict:
        """Largest base disturbance along the motion, from the initial (or drifting) pose.

        ``attitude_deg`` (rotation angle [deg]) and ``position`` [m], each with the time [s]
        at which it occurs (``attitude_t``, ``position_t``): maximized densely by
        :func:`finish` (:func:`dense_base_peak`), or over the sampled trajectory. With
        ``desired_base = "drift"`` and momentum, the disturbance at each instant is measured
        from where the free drift has the base then (``samples["drift_position"]``,
        ``samples["drift_quaternion_wxyz"]``): what the arm's motion did, not the drift itself.
        """
        if self.peak is not None:
            return dict(self.peak)
        return sampled_base_peak(self.samples)


def _reference(samples) -> tuple:
    """The base poses the disturbance is measured from: the drift's, or the initial pose."""
    if "drift_position" in samples:
        return samples["drift_quaternion_wxyz"], samples["drift_position"]
    return samples["base_quaternion_wxyz"][0], samples["base_position"][0]


def sampled_base_peak(samples) -> dict:
    """:meth:`Outcome.base_peak` over the samples alone (their largest values)."""
    angle, dist = _disturbance(samples["base_quaternion_wxyz"], samples["base_position"],
                               *_reference(samples))
    i, j = int(np.argmax(angle)), int(np.argmax(dist))
    t = samples["t"]
    return {"attitude_deg": float(angle[i]), "attitude_t": float(t[i]),
            "position": float(dist[j]), "position_t": float(t[j])}


def _disturbance(quat, position, quat0, position0) -> tuple:
    """Rotation angle [deg] and distance [m] of base poses (T, 4), (T, 3) from reference poses.

    The reference ``quat0``, ``position0``: one pose (4,), (3,) or one per pose (T, 4), (T, 3).
    """
    quat, position = np.atleast_2d(quat), np.atleast_2d(position)
    angle = attitude_degrees(np.linalg.norm(
        quaternion_error(np.atleast_2d(np.asarray(quat0, float)), quat)[:, 1:], axis=1))
    return angle, np.linalg.norm(position - np.asarray(position0, float), axis=1)


def plan_segments(plan, ev=None) -> tuple:
    """The segments the user executes, and the correction record (paper reach) or None.

    With a time law (:attr:`Plan.retiming`, ``duration = "min"``) the planned segment runs on
    it, and the correction on its own time-optimal law.

    ``ev`` is :meth:`Plan.evaluation` if the caller has it already.
    """
    problem = plan.problem
    task = problem.task
    shape = plan.x[:problem.shape_dimension]
    ev = plan.evaluation() if ev is None else ev
    theta_d = np.array(ev.theta_final[0])
    first = Segment(problem.trajectory, shape, theta_d, 0.0, PLAN, plan.retiming)
    if problem.exact_reach and task.approach_distance:
        return _with_approach(problem, first)
    if problem.exact_reach or task.moving:
        # with momentum the paper's correction (zero momentum, eqs. (6.8)-(6.9)) does not apply:
        # a joint target is the planned motion alone
        return (first,), None
    try:
        corr = correct_end_effector(problem, ev.base_rotation[0], ev.base_position[0],
                                    _target(problem, theta_d))
    except (UnreachableTargetError, TaskError) as exc:
        # a plan that throws the base far away (e.g. absurd --coefficients): no correction
        return (first,), {"failed": str(exc)}
    move = problem.trajectory.with_endpoints(theta_d, corr.joints)
    law = None if plan.retiming is None else time_optimal(
        move, move.neutral_shape(), task.rate_limit, task.acceleration_limit, corr.joints)
    second = Segment(move, move.neutral_shape(), corr.joints, first.duration, CORRECTION, law)
    return (first, second), {"joints": corr.joints.tolist(), "iterations": corr.iterations}


def _with_approach(problem, first) -> tuple:
    """The planned segment to the pre-grasp pose and the approach onto the target after it.

    The record (in the correction's slot of :func:`plan_segments`; :func:`finish` moves it to
    :attr:`Outcome.approach`) is ``{"iterations": ...}`` of the approach's fixed point, or
    ``{"failed": reason}`` with the planned segment alone if no approach was found.
    """
    start = converged_poses(problem, (first,))[0]
    try:
        found = approach_segment(problem, first.theta_final, start.rotation, start.position,
                                 first.duration)
    except (UnreachableTargetError, TaskError) as exc:
        return (first,), {"failed": str(exc)}
    return (first, found.segment), {"iterations": found.iterations}


def _approach_record(problem, segments, poses, record) -> dict | None:
    """:attr:`Outcome.approach`: the dense check of the approach segment, or None (off)."""
    if record is None or "failed" in record:
        return record
    k = next(i for i, seg in enumerate(segments) if seg.kind == APPROACH)
    start = poses[k - 1]
    return {**approach_record(problem, segments[k], start.rotation, start.position), **record}


def _target(problem, theta_d) -> np.ndarray:
    """The target: given, or where a joint target puts the end effector from the initial base.

    With momentum, from the base where the free drift has it at t_f (the desired base of
    ``desired_base = "drift"``): the arm that never moves reaches it.
    """
    task, robot = problem.task, problem.robot
    if task.target_position is not None:
        return np.asarray(task.target_position, dtype=float)
    if task.moving:
        rot, pos = problem.predicted_base
        return robot.ee_position(robot.configuration(pos, rotation_to_quaternion_wxyz(rot),
                                                     theta_d))
    return robot.ee_position(robot.configuration(task.base_position, task.base_quaternion_wxyz,
                                                 theta_d))


def sample_segments(problem, segments, intervals: int = TRAJECTORY_INTERVALS) -> dict:
    """Joint and base states at ``intervals + 1`` times per segment, end to end.

    The times are uniform, or for a retimed segment (:attr:`Segment.retiming`) those at which
    the path parameter is uniform: the base pose depends on the path only, so it is the path's
    own rollout, at the times the retimed motion passes there.
    """
    robot, task = problem.robot, problem.task
    rot, pos = problem.initial_rotation, np.asarray(task.base_position, dtype=float)
    parts = []
    for k, seg in enumerate(segments):
        fine = Discretization(steps=intervals, order=problem.discretization.order)
        end = seg.theta_final[None]
        motion = rollout(robot, seg.trajectory, seg.shape[None], rot, pos, fine, record=True,
                         theta_final=end, momentum=problem.rollout_momentum)
        # a retimed segment is sampled where the path's rollout has its steps (uniform in s)
        t = seg.local_time(motion.times)
        theta, rate, acc = seg.evaluate(t)
        part = {"t": seg.start_time + t, "joints": theta, "joint_rates": rate,
                "joint_accelerations": acc, "base_position": motion.position[0],
                "base_quaternion_wxyz": rotation_to_quaternion_wxyz(motion.rotation[0]),
                "segment": np.full(t.size, k)}
        parts.append({key: v[1:] for key, v in part.items()} if k else part)
        rot, pos = motion.rotation[0, -1], motion.position[0, -1]
    samples = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    if task.moving and task.desired_base == "drift":
        # the reference of base_peak: the free drift at the same instants (one segment: the
        # momentum task is exact reach at a fixed duration, so the times are uniform)
        drift = problem.drift(Discretization(steps=intervals, order=6))
        samples["drift_position"] = drift.position[0]
        samples["drift_quaternion_wxyz"] = rotation_to_quaternion_wxyz(drift.rotation[0])
    data = robot.model.createData()
    ee, com = [], []
    for p, quat, theta in zip(samples["base_position"], samples["base_quaternion_wxyz"],
                              samples["joints"]):
        q = robot.configuration(p, quat, theta)
        ee.append(robot.ee_position(q, data))
        com.append(pin.centerOfMass(robot.model, data, q).copy())
    samples["ee_position"], samples["com_position"] = np.array(ee), np.array(com)
    return samples


def _first_motion(problem, ev, target, pose) -> dict:
    """The first segment's own end: its converged final ``pose`` (:func:`converged_poses`)."""
    rot, pos = pose.rotation, pose.position
    quat = rotation_to_quaternion_wxyz(rot)
    robot = problem.robot
    ee = robot.ee_position(robot.configuration(pos, quat, ev.theta_final[0]))
    terms = _with_final_pose({k: float(v[0]) for k, v in ev.terms.items()},
                             *_final_errors(problem.task, quat, pos))
    return {"fitness": _fitness(terms, problem.weights), "terms": terms,
            "base_final": {"position": pos.tolist(), "quaternion_wxyz": quat.tolist()},
            "attitude_deg": float(attitude_degrees(terms["attitude"])),
            "position_error": float(terms["position"]),
            "ee_final": ee.tolist(), "ee_miss": float(np.linalg.norm(ee - target))}


def _final_errors(task, quat, pos) -> tuple:
    """Base errors ``(dquat (4,), dpos (3,))`` of a final pose from the desired (eq. (3.15))."""
    return (quaternion_error(task.desired_base_quaternion_wxyz, quat),
            np.asarray(pos) - task.desired_base_position)


def _with_final_pose(terms: dict, dquat, dpos) -> dict:
    """``terms`` with the attitude and position terms of the final base errors."""
    return {**terms, "attitude": float(np.linalg.norm(dquat[1:])),
            "position": float(np.linalg.norm(dpos))}


def _fitness(terms: dict, weights) -> float:
    return float(combine({k: np.array([v]) for k, v in terms.items()}, weights)[0])


def orientation_error(problem, quat, pos, theta) -> float | None:
    """The end-effector frame's angle from the target orientation at the end [rad], or None.

    Pinocchio's frame placement at the final base pose ``quat`` (wxyz), ``pos`` (the converged
    one, :func:`converged_poses`) and joints ``theta``, the angle of ``R_e R_t^T``
    (``pin.log3``): independent of the planner's kinematics.
    """
    if problem.target_rotation is None:
        return None
    robot = problem.robot
    data = robot.model.createData()
    q = robot.configuration(pos, quat, theta)
    pin.framesForwardKinematics(robot.model, data, q)
    turn = data.oMf[robot.ee_frame_id].rotation @ np.asarray(problem.target_rotation).T
    return float(np.linalg.norm(pin.log3(turn)))


def ik_branch_record(problem, base_final: dict, theta_d) -> dict | None:
    """The IK branches of a pose target: how many, and which one the plan ends on.

    ``initial_base``: branches with the base at its initial pose (those the search's seeds of
    Theta_d lead to, :attr:`PlanningProblem.pose_branches`); ``final_base``: those with the base
    where the plan leaves it (:func:`planner.model.ik.ik_branches`), ``kept`` the index among
    them of the plan's Theta_d (None if it is none of them). The counts are None for a
    redundant arm (``redundancy`` = n - 6 > 0: self-motion manifolds, not points). None
    without a target orientation.
    """
    if problem.target_rotation is None:
        return None
    robot, task = problem.robot, problem.task
    redundancy = robot.n_joints - 6
    record = {"initial_base": None, "final_base": None, "kept": None, "redundancy": redundancy}
    if redundancy != 0:
        return record
    found = ik_branches(robot, task.reach_position, task.target_orientation_wxyz,
                        base_final["position"], base_final["quaternion_wxyz"])
    kept = next((i for i, b in enumerate(found) if same_branch(robot, theta_d, b)), None)
    branches = problem.pose_branches
    record.update({"initial_base": None if branches is None else int(len(branches)),
                   "final_base": int(len(found)), "kept": kept})
    return record


def check_collisions(problem, segments):
    """The closest approach over all segments (exact check, dense and refined), or None.

    Each pair is held to its :attr:`PlanningProblem.mesh_thresholds` (the start is that of the
    whole motion); the minima below them, from every segment, are the result's ``below``.
    """
    term = problem.clearance_term
    if term is None:
        return None
    worst, below = None, []
    rot, pos = problem.initial_rotation, np.asarray(problem.task.base_position, dtype=float)
    for seg in segments:
        base = None
        if term.environment_check is not None:  # the base pose at each checked time
            dense = Discretization(steps=DENSE_SAMPLES - 1, order=problem.discretization.order)
            motion = rollout(problem.robot, seg.trajectory, seg.shape[None], rot, pos, dense,
                             record=True, theta_final=seg.theta_final[None],
                             momentum=problem.rollout_momentum)
            base = (motion.position[0], rotation_to_quaternion_wxyz(motion.rotation[0]))
            rot, pos = motion.rotation[0, -1], motion.position[0, -1]
        found = term.check_path(seg.trajectory, seg.shape, samples=DENSE_SAMPLES,
                                theta_final=seg.theta_final, thresholds=problem.mesh_thresholds,
                                base=base, environment_thresholds=problem.environment_thresholds)
        shift = [dataclasses.replace(m, t=float(seg.local_time(m.t)) + seg.start_time)
                 for m in found.below]
        below += shift
        found = dataclasses.replace(found, t=float(seg.local_time(found.t)) + seg.start_time)
        if worst is None or found.min_distance < worst.min_distance:
            worst = found
    below.sort(key=lambda m: -m.shortfall)
    return dataclasses.replace(worst, below=tuple(below))


def converged_poses(problem, segments) -> tuple:
    """Each segment's final base pose, rolled out until its steps no longer matter.

    :func:`planner.dynamics.rollout.converged_final_pose` of each segment's path (the base
    motion depends on the path only, so a time law does not enter), each from the previous
    one's end: within about 1e-12 rad and 1e-12 m of the exact motion, where the search's own
    rollout (``[rollout] steps``) is within its validated 1e-8 rad. What the reported final
    attitude, base position error and end-effector miss come from.
    """
    rot, pos = problem.initial_rotation, np.asarray(problem.task.base_position, dtype=float)
    poses = []
    for seg in segments:
        found = converged_final_pose(problem.robot, seg.trajectory, seg.shape, rot, pos,
                                     problem.discretization, theta_final=seg.theta_final,
                                     momentum=problem.rollout_momentum)
        poses.append(found)
        rot, pos = found.rotation, found.position
    return tuple(poses)


#: Sampled local maxima of each base disturbance that :func:`dense_base_peak` refines.
PEAK_CANDIDATES = 4
#: Time tolerance of the refinement of a base peak [s] (the peak value is then exact to
#: O(PEAK_TIME_TOLERANCE^2), far below 1e-10).
PEAK_TIME_TOLERANCE = 1e-9


def _local_maxima(values) -> np.ndarray:
    """Indices of the largest :data:`PEAK_CANDIDATES` local maxima of ``values`` (ends too)."""
    left = np.concatenate([[-np.inf], values[:-1]])
    right = np.concatenate([values[1:], [-np.inf]])
    idx = np.flatnonzero((values >= left) & (values >= right))
    return idx[np.argsort(values[idx])[::-1][:PEAK_CANDIDATES]]


def dense_base_peak(problem, segments, samples, poses) -> dict:
    """:meth:`Outcome.base_peak` maximized densely, not only over the samples.

    Each segment's largest sampled local maxima of the attitude change and of the distance
    from the initial pose are refined by a bounded scalar maximization (Brent) between the
    neighbouring samples. Each trial pose is rolled out from the segment's start
    (:func:`planner.dynamics.rollout.pose_between`, in steps no longer than those of the
    segment's converged final pose in ``poses``, :func:`converged_poses`), so the peak is as
    accurate as the reported end, whatever the samples' own rollout.
    """
    robot, order = problem.robot, problem.discretization.order
    quat, position, t = (samples[k] for k in ("base_quaternion_wxyz", "base_position", "t"))
    quat0 = np.asarray(problem.task.base_quaternion_wxyz, dtype=float)
    pos0 = np.asarray(problem.task.base_position, dtype=float)
    angle, dist = _disturbance(quat, position, *_reference(samples))
    drifting = "drift_position" in samples
    momentum = problem.rollout_momentum
    best = {0: (-np.inf, 0.0), 1: (-np.inf, 0.0)}
    start = (problem.initial_rotation, pos0)
    for k, seg in enumerate(segments):
        idx = np.flatnonzero(samples["segment"] == k)
        if k:  # the previous segment's last sample is this one's start
            idx = np.concatenate([[idx[0] - 1], idx])
            start = (poses[k - 1].rotation, poses[k - 1].position)
        tau = np.array(seg.family_time(t[idx] - seg.start_time))
        tau[0] = 0.0
        max_step = seg.trajectory.duration / poses[k].steps
        for which, values in enumerate((angle[idx], dist[idx])):
            for j in _local_maxima(values):
                lo, hi = max(j - 1, 0), min(j + 1, idx.size - 1)
                at_lo = pose_between(robot, seg.trajectory, seg.shape, 0.0, tau[lo], *start,
                                     max_step, order, seg.theta_final, momentum)

                def negative(time, lo=lo, at_lo=at_lo, which=which, seg=seg):
                    rot, pos = pose_between(robot, seg.trajectory, seg.shape, tau[lo], time,
                                            *at_lo, max_step, order, seg.theta_final,
                                            momentum)
                    ref = (_drift_pose(problem, float(seg.local_time(time)) + seg.start_time)
                           if drifting else (quat0, pos0))
                    return -_disturbance(rotation_to_quaternion_wxyz(rot), pos, *ref)[which][0]

                found = minimize_scalar(negative, bounds=(tau[lo], tau[hi]), method="bounded",
                                        options={"xatol": PEAK_TIME_TOLERANCE})
                if -found.fun > best[which][0]:
                    best[which] = (float(-found.fun),
                                   float(seg.local_time(found.x)) + seg.start_time)
    return {"attitude_deg": best[0][0], "attitude_t": best[0][1],
            "position": best[1][0], "position_t": best[1][1]}


def _drift_pose(problem, time: float) -> tuple:
    """Where the free drift has the base at ``time`` [s]: ``(quaternion_wxyz, position)``."""
    if time <= 0.0:
        return problem.task.base_quaternion_wxyz, problem.task.base_position
    task = problem.task
    motion = free_drift(problem.robot, task.joint_initial, problem.momentum, time,
                        problem.initial_rotation, task.base_position,
                        drift_discretization(time), record=False)
    return rotation_to_quaternion_wxyz(motion.final_rotation[0]), motion.final_position[0]


def finish(plan) -> Outcome:
    """Execute a plan: its segments, sampled, and the state and F at the end of everything."""
    problem = plan.problem
    task = problem.task
    ev = plan.evaluation()
    target = _target(problem, ev.theta_final[0])
    segments, correction = plan_segments(plan, ev)
    approach = None
    if task.approach_distance:  # the record of the approach, not a correction
        approach, correction = correction, None
    samples = sample_segments(problem, segments)
    limits = check_limits(segments, task.rate_limit, task.acceleration_limit)
    # the reported end: the converged rollout of the saved motion, not the search's own
    # (whose error is up to its validated 1e-8 rad); the terms the final pose defines follow it,
    # any other (clearance, a plug-in's, the reach term of the path variables) is the
    # objective's, the one the optimizer shaped
    poses = converged_poses(problem, segments)
    quat_f, pos_f = rotation_to_quaternion_wxyz(poses[-1].rotation), poses[-1].position
    dquat, dpos = _final_errors(task, quat_f, pos_f)
    robot = problem.robot
    ee_final = robot.ee_position(robot.configuration(pos_f, quat_f, segments[-1].theta_final))
    miss = float(np.linalg.norm(ee_final - target))
    terms = _with_final_pose({k: float(v[0]) for k, v in ev.terms.items()}, dquat, dpos)
    # the limit terms as the saved motion's check reports them (of a time law: its dense
    # peaks), so that a term is 0 exactly when limits.proved (:meth:`LimitCheck.excess`)
    terms["rate"], terms["acceleration"] = limits.excess()
    fitness = _fitness(terms, problem.weights)
    return Outcome(segments=segments, samples=samples, terms=terms, fitness=fitness,
                   quaternion_error=np.asarray(dquat), position_error=np.asarray(dpos),
                   base_final={"position": np.asarray(pos_f).tolist(),
                               "quaternion_wxyz": np.asarray(quat_f).tolist()},
                   target=target, ee_miss=miss,
                   first_motion=_first_motion(problem, ev, target, poses[0]),
                   correction=correction, collision=check_collisions(problem, segments),
                   limits=limits, ee_final=ee_final,
                   final_steps=tuple(pose.steps for pose in poses),
                   peak=dense_base_peak(problem, segments, samples, poses),
                   approach=_approach_record(problem, segments, poses, approach),
                   ee_orientation_error=orientation_error(problem, quat_f, pos_f,
                                                          segments[-1].theta_final),
                   ik_branches=ik_branch_record(problem, {"position": pos_f,
                                                          "quaternion_wxyz": quat_f},
                                                theta_d=segments[0].theta_final))


__all__ = ["Outcome", "Segment", "converged_poses", "dense_base_peak", "finish",
           "plan_segments", "sample_segments"]
