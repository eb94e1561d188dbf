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

from planner.collision.clearance import DENSE_SAMPLES
from planner.core.errors import TaskError, UnreachableTargetError
from planner.core.lie import rotation_to_quaternion_wxyz
from planner.dynamics.rollout import Discretization, rollout
from planner.paths.segment import CORRECTION, PLAN, Segment
from planner.problem.limits import check_limits
from planner.problem.objective import attitude_degrees, combine, quaternion_error
from planner.solve.correction import correct_end_effector
from planner.solve.mintime import time_optimal

#: Intervals per segment of the sampled trajectory in result.json.
TRAJECTORY_INTERVALS = 200
#: A plan whose end effector ends farther than this from the target has not reached it [m].
REACHED_TOLERANCE = 1e-6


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

    @property
    def collision_free(self) -> bool | None:
        """Whether no checked pair touches anywhere along the motion (None: not checked)."""
        return None if self.collision is None else self.collision.collision_free

    @property
    def reached(self) -> bool:
        """Whether the end effector ends within :data:`REACHED_TOLERANCE` of the target."""
        return bool(self.ee_miss <= REACHED_TOLERANCE)

    @property
    def attitude_deg(self) -> float:
        """Final base attitude change from the desired attitude [deg]."""
        return float(attitude_degrees(np.linalg.norm(self.quaternion_error[1:])))

    def base_peak(self) -> dict:
        """Largest base disturbance along the motion, from the initial pose.

        ``attitude_deg`` (rotation angle [deg]) and ``position`` [m], each with the time [s]
        at which it occurs (``attitude_t``, ``position_t``), over the sampled trajectory.
        """
        s = self.samples
        q0 = s["base_quaternion_wxyz"][0]
        angle = attitude_degrees(np.linalg.norm(
            quaternion_error(q0[None], s["base_quaternion_wxyz"])[:, 1:], axis=1))
        dist = np.linalg.norm(s["base_position"] - s["base_position"][0], axis=1)
        i, j = int(np.argmax(angle)), int(np.argmax(dist))
        return {"attitude_deg": float(angle[i]), "attitude_t": float(s["t"][i]),
                "position": float(dist[j]), "position_t": float(s["t"][j])}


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
    if problem.exact_reach:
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


def _target(problem, theta_d) -> np.ndarray:
    """The target: given, or where a joint target puts the end effector from the initial base."""
    task, robot = problem.task, problem.robot
    if task.target_position is not None:
        return np.asarray(task.target_position, dtype=float)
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
                         theta_final=end)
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
    data = robot.model.createData()
    ee, com = [], []
    for p, quat, theta in zip(samples["base_position"], samples["base_quaternion_wxyz"],
                              samples["joints"]):
        q = robot.configuration(p, quat, theta)
        ee.append(robot.ee_position(q, data))
        com.append(pin.centerOfMass(robot.model, data, q).copy())
    samples["ee_position"], samples["com_position"] = np.array(ee), np.array(com)
    return samples


def _first_motion(problem, ev, target) -> dict:
    rot, pos = ev.base_rotation[0], ev.base_position[0]
    quat = rotation_to_quaternion_wxyz(rot)
    robot = problem.robot
    ee = robot.ee_position(robot.configuration(pos, quat, ev.theta_final[0]))
    return {"fitness": float(ev.fitness[0]), "terms": {k: float(v[0]) for k, v in
                                                       ev.terms.items()},
            "base_final": {"position": pos.tolist(), "quaternion_wxyz": quat.tolist()},
            "attitude_deg": float(attitude_degrees(ev.terms["attitude"][0])),
            "position_error": float(np.linalg.norm(ev.position_error[0])),
            "ee_final": ee.tolist(), "ee_miss": float(np.linalg.norm(ee - target))}


def check_collisions(problem, segments):
    """The closest approach over all segments (exact check, dense grid), or None."""
    term = problem.clearance_term
    if term is None:
        return None
    worst = None
    rot, pos = problem.initial_rotation, np.asarray(problem.task.base_position, dtype=float)
    for seg in segments:
        base = None
        if term.environment_check is not None:  # the base pose at each checked time
            dense = Discretization(steps=DENSE_SAMPLES - 1, order=problem.discretization.order)
            motion = rollout(problem.robot, seg.trajectory, seg.shape[None], rot, pos, dense,
                             record=True, theta_final=seg.theta_final[None])
            base = (motion.position[0], rotation_to_quaternion_wxyz(motion.rotation[0]))
            rot, pos = motion.rotation[0, -1], motion.position[0, -1]
        found = term.check_path(seg.trajectory, seg.shape, samples=DENSE_SAMPLES,
                                theta_final=seg.theta_final, base=base)
        found = dataclasses.replace(found, t=float(seg.local_time(found.t)) + seg.start_time)
        if worst is None or found.min_distance < worst.min_distance:
            worst = found
    return worst


def finish(plan) -> Outcome:
    """Execute a plan: its segments, sampled, and the state and F at the end of everything."""
    problem = plan.problem
    task = problem.task
    ev = plan.evaluation()
    target = _target(problem, ev.theta_final[0])
    segments, correction = plan_segments(plan, ev)
    samples = sample_segments(problem, segments)
    quat_f, pos_f = samples["base_quaternion_wxyz"][-1], samples["base_position"][-1]
    dquat = quaternion_error(task.desired_base_quaternion_wxyz, quat_f)
    dpos = pos_f - task.desired_base_position
    miss = float(np.linalg.norm(samples["ee_position"][-1] - target))
    limits = check_limits(segments, task.rate_limit, task.acceleration_limit)
    terms = {k: float(v[0]) for k, v in ev.terms.items()}
    if len(segments) == 1:
        # the objective's own final pose (its rollout resolution), so F is the optimizer's F;
        # a time law does not move it (the base motion depends on the path only)
        dquat, dpos = ev.quaternion_error[0], ev.position_error[0]
        quat_f = rotation_to_quaternion_wxyz(ev.base_rotation[0])
        pos_f = ev.base_position[0]
    else:
        # the terms the whole motion defines are measured on it; any other (clearance, a
        # plug-in's) is the first motion's, the one the optimizer shaped
        terms["attitude"] = float(np.linalg.norm(dquat[1:]))
        terms["position"] = float(np.linalg.norm(dpos))
    if len(segments) > 1 or any(seg.retiming is not None for seg in segments):
        # the objective's own terms: the excess of the segments' provable peak bounds (of a
        # time law: its dense peaks)
        terms["rate"] = float(np.maximum(limits.rate_bound - limits.rate_limit, 0).sum())
        terms["acceleration"] = float(np.maximum(
            limits.acceleration_bound - limits.acceleration_limit, 0).sum())
    fitness = float(combine({k: np.array([v]) for k, v in terms.items()}, problem.weights)[0])
    return Outcome(segments=segments, samples=samples, terms=terms, fitness=fitness,
                   quaternion_error=np.asarray(dquat), position_error=np.asarray(dpos),
                   base_final={"position": np.asarray(pos_f).tolist(),
                               "quaternion_wxyz": np.asarray(quat_f).tolist()},
                   target=target, ee_miss=miss, first_motion=_first_motion(problem, ev, target),
                   correction=correction, collision=check_collisions(problem, segments),
                   limits=limits)


__all__ = ["Outcome", "Segment", "finish", "plan_segments", "sample_segments"]
