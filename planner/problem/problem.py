"""The planning problem: robot, task, trajectory family, rollout settings and objective.

Build it with :func:`planner.config.assemble.build_problem` (or :func:`planner.load_problem` from a
config), inspect it, and evaluate ``problem.objective(X)`` for any batch of decision vectors;
solving it is a separate step (:mod:`planner.solve.plan`). The problem is the formulation alone:
how to solve it (:class:`planner.config.run.RunOptions`) and the config files it came from travel
beside it.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from planner.collision.clearance import build_clearance_term
from planner.collision.geometry import CollisionModelError
from planner.core.errors import TaskError
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.core.ranges import MAX_STEPS, PEAK_ATTITUDE_RANGE, check_range
from planner.dynamics.reach import REACH_TOLERANCE, Reach, reach_target
from planner.dynamics.rollout import BaseMotion, Discretization, free_drift, rollout
from planner.model.ik import IKSolution, ik_branches
from planner.model.kinematics import arm_kinematics, com_in_base, ee_residual, pose_residual
from planner.model.momentum import system_momentum
from planner.model.robot import FreeFlyingRobot
from planner.paths.family import TrajectoryFamily
from planner.problem.limits import bound_excess
from planner.problem.objective import (
    TERMS,
    Context,
    Evaluation,
    Weights,
    combine,
    quaternion_error,
)
from planner.problem.task import Task, minimum_time_mode

#: Default half-width of the search box of each normalized coefficient b_i6, b_i7 [rad].
DEFAULT_SEARCH_BOUND = 5.0
#: Magnus steps of the coarse rollout on which exact reach converges first
#: (planner.dynamics.reach).
REACH_COARSE_STEPS = 6
#: Magnus steps of the rollouts the swarm ranks plans by (PlanningProblem.ranking_steps):
#: docs/paper-notes.md, "Ranking vs the final plan".
RANKING_STEPS = 8
#: End-effector tolerance of the plans the swarm ranks [m] (the final plan: reach_tolerance).
#: At 1e-5 the ranking F stays as close to the accurate F as at 1e-6 (median 3.5e-5 vs 2.4e-5,
#: 90 % 1.3e-4 vs 1.2e-4: the 8-step rollout's own error dominates), with 13 % fewer rollout
#: nodes per plan (docs/paper-notes.md, "Exact reach": the ranking tolerance).
RANKING_REACH_TOLERANCE = 1e-5

#: Magnus steps per second of t_f of the free-drift reference (:func:`drift_discretization`),
#: and the fewest: the drift is integrated once per problem, far finer than any rollout's error.
DRIFT_STEPS_PER_SECOND = 32
#: The base rotation per rollout step [rad] of :attr:`PlanningProblem.momentum_steps`: the
#: collocation's fixed-point iteration diverges near 2 rad per step (measured on the paper arm
#: at 1 rad/s: 4 steps over 8 s diverge, 6 converge), so 0.5 leaves a margin of 4.
MAX_STEP_ROTATION = 0.5
DRIFT_MIN_STEPS = 256


def drift_discretization(duration: float) -> Discretization:
    """The rollout of the free drift over ``duration`` [s] (order 6, at least 256 steps)."""
    steps = max(DRIFT_MIN_STEPS, int(np.ceil(DRIFT_STEPS_PER_SECOND * duration)))
    return Discretization(steps=min(steps, MAX_STEPS), order=6)


def task_momentum(robot: FreeFlyingRobot, task: Task) -> np.ndarray:
    """The system momentum ``[P; L]`` (6,) of the task's start, read-only (zeros at rest)."""
    momentum = system_momentum(robot, task.base_position, task.base_quaternion_wxyz,
                               task.joint_initial, task.base_twist if task.moving else None)
    momentum.flags.writeable = False
    return momentum


def resolve_drift(robot: FreeFlyingRobot, task: Task) -> Task:
    """The task with a desired base pose not given set to where the free drift takes it at t_f.

    The drift (``desired_base = "drift"``): the system with the arm locked at Theta_0 moving
    as a torque-free rigid body with the momentum of ``base_twist``
    (:func:`planner.dynamics.rollout.free_drift`); at rest, the initial pose itself.
    """
    if not task.drift_pending:
        return task
    if not task.moving:
        return task.with_drift()
    return task.with_drift(*drift_final_pose(robot, task))


def drift_final_pose(robot: FreeFlyingRobot, task: Task) -> tuple:
    """Where the free drift takes the base at t_f: ``(rotation (3, 3), position (3,))``.

    The initial pose itself at rest (the task's own arrays, no integration).
    """
    rot0 = quaternion_wxyz_to_rotation(task.base_quaternion_wxyz)
    if not task.moving:
        return rot0, task.base_position
    motion = free_drift(robot, task.joint_initial, task_momentum(robot, task), task.duration,
                        rot0, task.base_position, drift_discretization(task.duration),
                        record=False)
    return motion.final_rotation[0], motion.final_position[0]


def momentum_steps(task: Task) -> int:
    """:attr:`PlanningProblem.momentum_steps` of a task."""
    if not task.moving:
        return 1
    spin = float(np.linalg.norm(task.base_twist[3:]))
    return max(1, int(np.ceil(task.duration * spin / MAX_STEP_ROTATION)))


def check_momentum_task(task: Task, minimum_time, discretization=None) -> None:
    """Raise :class:`TaskError` for what a system with momentum does not support (yet).

    The base motion then depends on the time law, not on the path alone: a retimed plan
    (``duration = "min"``) would end elsewhere than the plan the search scored, and the paper's
    correction segment (``reach = "paper"``) is a second motion of the drifting system that its
    zero-momentum J* does not describe.
    """
    if not task.moving:
        return
    if discretization is not None and discretization.steps < momentum_steps(task):
        raise TaskError(
            f"[rollout] steps = {discretization.steps} is too few for the base's rotation: "
            f"base_twist turns it at {np.linalg.norm(task.base_twist[3:]):g} rad/s for "
            f"{task.duration:g} s, which needs at least {momentum_steps(task)} steps")
    if minimum_time_mode(minimum_time) is not None:
        raise TaskError("a non-zero base_twist needs a fixed duration: the base motion then "
                        "depends on the time law, so duration = \"min\" / \"min-uniform\" "
                        "cannot retime the plan")
    if task.reach == "paper" and task.target_position is not None:
        raise TaskError("a non-zero base_twist needs reach = \"exact\": the paper's correction "
                        "motion (eqs. (6.8)-(6.9)) assumes zero momentum")


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """A free-floating point-to-point planning problem, ready to evaluate.

    The decision vector is the path shape (the family's free coefficients, ``shape_dimension``
    of them) followed, with exact reach, by a seed ``z`` of the final joint angles (n values in
    the joint limits): each plan's Theta_d is the solution near ``z`` that puts the end
    effector on the target from the base pose the plan itself produces at t_f
    (:mod:`planner.dynamics.reach`). With ``reach = "paper"`` (or a joint target) Theta_d is fixed.

    Attributes
    ----------
    robot : FreeFlyingRobot
    task : Task
    ik : IKSolution or None
        The IK solution nearest Theta_0 with the base at its initial pose (None when the task
        gives target joints): the paper's Theta_d.
    trajectory : TrajectoryFamily
        Joint trajectory family from theta_0 (to the paper's theta_d) in t_f
        (:mod:`planner.paths.family`; ``[trajectory] kind``).
    weights : Weights
        Scale of each term of F.
    discretization : Discretization
    search_bound : float
        Half-width of the box of each path-shape coefficient [rad].
    reach_tolerance : float
        End-effector tolerance of exact reach [m].
    ranking_steps : int or None
        The Magnus steps of the rollouts behind :meth:`objective` (what the swarm ranks plans
        by) and, with exact reach, the refine stage's SLSQP; :meth:`evaluate`,
        :meth:`fitness` (the polish), the refine's final plan and the report use
        ``discretization``. Fewer steps make each evaluation cheaper at an error far below the
        differences the swarm ranks by (docs/paper-notes.md, "Ranking vs the final plan");
        with exact reach the swarm's plans end within :data:`RANKING_REACH_TOLERANCE` of the
        target. None: the same.
    attitude_tolerance_deg : float or None
        ``[objective] attitude_tolerance_deg``: with exact reach, the swarm's plan is finished
        with the final attitude change as a constraint (:mod:`planner.solve.attitude`) [deg].
    peak_attitude_deg : float or None
        ``[objective] peak_attitude_deg``: the attitude stage also keeps the base attitude
        change from the initial attitude at most this at every instant of the motion [deg];
        needs ``attitude_tolerance_deg`` (and so exact reach). None: not bounded.
    minimum_time : str or None
        ``[task] duration = "min"`` or ``"min-uniform"``
        (:data:`planner.problem.task.MINIMUM_TIME`; ``True`` is read as ``"min"``): the search
        runs at the task's (nominal) duration, the plan is then retimed to the least t_f within
        the limits, time-optimally along its path or by one uniform scale
        (:mod:`planner.solve.mintime`). None: the task's duration.
    """

    robot: FreeFlyingRobot
    task: Task
    ik: IKSolution | None
    trajectory: TrajectoryFamily
    weights: Weights = Weights()
    discretization: Discretization = Discretization()
    search_bound: float = DEFAULT_SEARCH_BOUND
    reach_tolerance: float = REACH_TOLERANCE
    ranking_steps: int | None = RANKING_STEPS
    attitude_tolerance_deg: float | None = None
    minimum_time: str | None = None
    peak_attitude_deg: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "minimum_time", minimum_time_mode(self.minimum_time))
        check_momentum_task(self.task, self.minimum_time, self.discretization)
        object.__setattr__(self, "task", resolve_drift(self.robot, self.task))
        if not (np.isfinite(self.search_bound) and self.search_bound > 0):
            raise TaskError(f"search_bound must be > 0, got {self.search_bound}")
        tol = self.attitude_tolerance_deg
        if tol is not None and not (isinstance(tol, (int, float)) and 0 < tol <= 180):
            raise TaskError(f"attitude_tolerance_deg must be a number in (0, 180], got {tol!r}")
        peak = self.peak_attitude_deg
        if peak is not None:
            if isinstance(peak, bool) or not isinstance(peak, (int, float, np.floating)):
                raise TaskError(f"peak_attitude_deg must be a number, got {peak!r}")
            check_range("peak_attitude_deg", peak, PEAK_ATTITUDE_RANGE, TaskError, " deg")
            if tol is None or not self.exact_reach:
                raise TaskError("peak_attitude_deg needs attitude_tolerance_deg and exact reach "
                                "(reach = \"exact\" and a target position): the attitude stage "
                                "keeps the bound")
            if self.task.moving:
                raise TaskError("peak_attitude_deg bounds the attitude change from the initial "
                                "attitude, and a base_twist turns the base anyway: the two do "
                                "not go together (yet)")

    @functools.cached_property
    def _clearance(self) -> tuple:
        """The clearance model or None, and why there is none (None: by choice or built)."""
        if self.task.clearance <= 0:
            return None, None
        try:
            return build_clearance_term(self.robot, self.task.clearance,
                                        environment=self.task.environment), None
        except CollisionModelError as exc:
            return None, " ".join(str(exc).split())

    @functools.cached_property
    def clearance_term(self):
        """The clearance model (:class:`planner.collision.clearance.ClearanceTerm`), or None.

        None when ``[task] clearance`` is 0 or the robot's URDF has no collision geometry.
        Built on first use (a worker pool forked after that shares it).
        """
        return self._clearance[0]

    @property
    def collision_unchecked(self) -> str | None:
        """Why the plans of this problem are not checked for collision, or None if they are.

        A reason only when a clearance is asked (``[task] clearance`` > 0) but the robot gives
        nothing to check (no ``<collision>`` element, or no pair left to check): the plan is
        then flagged, never silently unchecked. ``clearance = 0`` turns the check off by choice.
        """
        return None if self.clearance_term is not None else self._clearance[1]

    @functools.cached_property
    def clearance_thresholds(self):
        """Per checked pair, the distance to keep [m] (see ``ClearanceTerm.thresholds``)."""
        term = self.clearance_term
        return None if term is None else term.thresholds(self.task.joint_initial)

    @functools.cached_property
    def mesh_thresholds(self):
        """Per checked pair, the mesh distance every plan must keep [m], or None.

        ``ClearanceTerm.mesh_thresholds`` at the start: ``[task] clearance``, or the pair's
        start distance (coal, on the hulls) if it starts closer. What ``clearance_kept`` is
        checked against and what the local stages enforce (:mod:`planner.solve.clearance`).
        """
        term = self.clearance_term
        return None if term is None else term.mesh_thresholds(self.task.joint_initial)

    @functools.cached_property
    def environment_thresholds(self):
        """Per environment pair, the distance to keep [m], or None without bodies.

        ``ClearanceTerm.environment_thresholds`` at the initial state and base pose.
        """
        term = self.clearance_term
        if term is None or term.environment is None:
            return None
        return term.environment_thresholds(self.task.joint_initial, self.initial_rotation,
                                           self.task.base_position)

    def base_poses(self, shape, theta_final, times) -> tuple:
        """Base poses ``(rotation (P, T, 3, 3), position (P, T, 3))`` along paths at ``times``.

        The recorded rollout on :attr:`discretization`; between its steps the attitude is
        interpolated on SO(3) (:meth:`planner.dynamics.rollout.BaseMotion.at`) and the
        position follows from the system centre of mass, which momentum conservation moves
        uniformly: ``p = p_G - R c(theta)`` (``c``: the CoM in the base frame), ``p_G``
        interpolated linearly between the steps (exact for a constant linear momentum).
        """
        theta_final = None if theta_final is None else np.asarray(theta_final)
        motion = rollout(self.robot, self.trajectory, shape, self._initial_rotation,
                         self.task.base_position, self.discretization, record=True,
                         theta_final=theta_final, momentum=self.rollout_momentum)
        rot, _ = motion.at(times)
        n = self.robot.n_joints
        both = np.concatenate([motion.times, np.asarray(times, dtype=float)])
        theta, = self.trajectory.evaluate(shape, both, derivatives=0, theta_final=theta_final)
        com = com_in_base(self.robot, theta.reshape(-1, n)).reshape(theta.shape[:-1] + (3,))
        knots = motion.times.size
        centre = motion.position + np.einsum("pkij,pkj->pki", motion.rotation, com[:, :knots])
        k = np.clip(np.searchsorted(motion.times, times, side="right") - 1, 0, knots - 2)
        s = ((np.asarray(times) - motion.times[k]) / (motion.times[k + 1] - motion.times[k]))
        centre = centre[:, k] + s[None, :, None] * (centre[:, k + 1] - centre[:, k])
        return rot, centre - np.einsum("ptij,ptj->pti", rot, com[:, knots:])

    def environment_penalty(self, shape, theta_final) -> np.ndarray:
        """The environment pairs' clearance shortfall (P,) [m] (zero without bodies)."""
        term = self.clearance_term
        if term is None or term.environment is None:
            return np.zeros(np.shape(shape)[0])
        rot, pos = self.base_poses(shape, theta_final,
                                   term.sample_times(self.trajectory.duration))
        return term.environment_penalty(self.trajectory, shape, theta_final, rot, pos,
                                        self.environment_thresholds)

    @property
    def exact_reach(self) -> bool:
        """Whether Theta_d is planned with the path (``reach = "exact"`` and a target position)."""
        return self.task.reach == "exact" and self.task.target_position is not None

    @property
    def shape_dimension(self) -> int:
        """Number m of path-shape coefficients (the family's; 2n for the paper's)."""
        return self.trajectory.dimension

    @property
    def dimension(self) -> int:
        """Size D of the decision vector: the shape, then n seed angles with exact reach."""
        return self.shape_dimension + (self.robot.n_joints if self.exact_reach else 0)

    @functools.cached_property
    def final_joint_bounds(self) -> tuple:
        """Bounds of Theta_d and of its seed [rad]: the joint limits less a 1e-6 margin."""
        margin = 1e-6 * (self.robot.upper - self.robot.lower)
        return self.robot.lower + margin, self.robot.upper - margin

    @property
    def box_lower(self) -> np.ndarray:
        """Lower corner of the decision vector's search box (joint limits: ``robot.lower``)."""
        return self._box(-1.0)

    @property
    def box_upper(self) -> np.ndarray:
        """Upper corner of the search box of the decision vector."""
        return self._box(1.0)

    def _box(self, side: float) -> np.ndarray:
        shape = self.trajectory.shape_box(self.search_bound)[0 if side < 0 else 1]
        if not self.exact_reach:
            return shape
        return np.concatenate([shape, self.final_joint_bounds[0 if side < 0 else 1]])

    def start_point(self) -> np.ndarray | None:
        """A decision vector the search starts from beside its random draws, or None.

        With exact reach, the paper's own start: the path shape 0 (the plain 7th-order
        polynomial) and the seed at the paper's Theta_d, the IK solution nearest Theta_0
        with the base held (docs/paper-notes.md: it lies in a basin the random draws often
        miss). None otherwise: the paper's search is left as published.
        """
        if not self.exact_reach or self.ik is None:
            return None
        lower, upper = self.final_joint_bounds
        return np.concatenate([self.trajectory.neutral_shape(),
                               np.clip(self.ik.joints, lower, upper)])

    @property
    def initial_rotation(self) -> np.ndarray:
        """Initial base attitude as a rotation matrix."""
        return quaternion_wxyz_to_rotation(self.task.base_quaternion_wxyz)

    @functools.cached_property
    def _initial_rotation(self) -> np.ndarray:
        """:attr:`initial_rotation`, computed once for :meth:`evaluate` (read-only)."""
        rot = self.initial_rotation
        rot.flags.writeable = False
        return rot

    def _checked(self, x) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.ndim != 2 or x.shape[1] != self.dimension:
            raise TaskError(f"expected decision vectors of length {self.dimension}, "
                            f"got shape {x.shape}")
        return x

    @functools.cached_property
    def momentum(self) -> np.ndarray:
        """The system momentum ``[P; L]`` (6,) in the inertial frame, L about the system CoM.

        [kg m/s], [kg m^2/s]; zeros at rest. Conserved along every plan
        (:func:`planner.model.momentum.system_momentum` of ``task.base_twist``).
        """
        return task_momentum(self.robot, self.task)

    @property
    def rollout_momentum(self) -> np.ndarray | None:
        """:attr:`momentum` for :func:`planner.dynamics.rollout.rollout`, None at rest."""
        return self.momentum if self.task.moving else None

    def drift(self, discretization: Discretization) -> BaseMotion:
        """The free drift of the base over t_f (the arm locked at Theta_0).

        At the steps of ``discretization``: the pose the base would have at each instant if the
        arm never moved.
        """
        return free_drift(self.robot, self.task.joint_initial, self.momentum,
                          self.task.duration, self._initial_rotation, self.task.base_position,
                          discretization, record=True)

    @functools.cached_property
    def predicted_base(self) -> tuple:
        """The base pose ``(rotation (3, 3), position (3,))`` expected at t_f before planning.

        Where the free drift takes it (the initial pose at rest): the base pose of exact reach's
        kinematic start (:func:`planner.dynamics.reach.reach_target`).
        """
        if not self.task.moving:
            return self._initial_rotation, self.task.base_position
        return drift_final_pose(self.robot, self.task)

    def final_pose(self, shape, theta_final=None, discretization=None):
        """Base pose at t_f ``(rotation (P, 3, 3), position (P, 3))`` of paths ``shape``."""
        motion = rollout(self.robot, self.trajectory, shape, self._initial_rotation,
                         self.task.base_position, discretization or self.discretization,
                         theta_final=theta_final, momentum=self.rollout_momentum)
        return motion.final_rotation, motion.final_position

    def resolve(self, x) -> Reach:
        """The plans of decision vectors ``x``: Theta_d, the final base pose and the miss."""
        x = self._checked(x)
        shape = x[:, :self.shape_dimension]
        if not self.exact_reach:
            rot, pos = self.final_pose(shape)
            theta = np.broadcast_to(self.trajectory.theta_final, (x.shape[0], self.robot.n_joints))
            return Reach(joints=theta, rotation=rot, position=pos, miss=None,
                         rollouts=np.ones(x.shape[0], dtype=int))
        lower, upper = self.final_joint_bounds
        coarse = self.coarse_discretization
        return reach_target(
            self.robot, lambda rows, theta: self.final_pose(shape[rows], theta),
            self.task.reach_position, x[:, self.shape_dimension:], lower, upper,
            self.predicted_base, tol=self.reach_tolerance,
            coarse_pose=None if coarse is None else
            (lambda rows, theta: self.final_pose(shape[rows], theta, coarse)),
            target_rotation=self.target_rotation, branches=self.pose_branches)

    @property
    def momentum_steps(self) -> int:
        """The fewest rollout steps over t_f for the base's initial rotation rate (1 at rest).

        ``ceil(t_f |omega_0| / MAX_STEP_ROTATION)``: the collocation of a system with momentum
        converges while a step turns the base by about 2 rad at most
        (:mod:`planner.dynamics.rollout_kernel`), and is accurate far below that; the coarser
        rollouts (ranking, the reach's first phase) take at least these many.
        """
        return momentum_steps(self.task)

    @property
    def coarse_discretization(self) -> Discretization | None:
        """The cheaper rollout the exact reach converges on first (None if no cheaper one)."""
        steps = max(min(REACH_COARSE_STEPS, self.discretization.steps // 2), self.momentum_steps)
        if steps >= self.discretization.steps:
            return None
        return None if steps < 2 else Discretization(steps=steps,
                                                     order=self.discretization.order)

    def evaluate(self, x) -> Evaluation:
        """Plan and score decision vectors ``x`` (P, D) or (D,)."""
        x = self._checked(x)
        with np.errstate(all="ignore"):
            return self._score(x[:, :self.shape_dimension], self.resolve(x))

    def evaluate_path(self, shape, theta_final) -> Evaluation:
        """Score paths given by their shape (P, m) and their exact final joints (P, n).

        No reach iteration: the miss is what the rollout gives (exact reach only).
        """
        shape = np.atleast_2d(np.asarray(shape, dtype=float))
        theta = np.atleast_2d(np.asarray(theta_final, dtype=float))
        with np.errstate(all="ignore"):
            rot, pos = self.final_pose(shape, theta)
            miss = None
            if self.exact_reach:
                miss = np.linalg.norm(self.ee_residual(rot, pos, theta), axis=1)
            plans = Reach(joints=theta, rotation=rot, position=pos, miss=miss,
                          rollouts=np.ones(shape.shape[0], dtype=int))
            return self._score(shape, plans)

    def path_values(self, y) -> np.ndarray:
        """For rows ``y = [shape, Theta_d]`` (P, m + n): ``[F without reach, ee - target]``.

        The array-only function of the refine stage (:mod:`planner.solve.refine`): F less its reach
        term (column 0) and the end-effector residual at t_f [m] (columns 1-3; with a target
        orientation also its error [rad], columns 4-6: :meth:`ee_residual`), from each
        path's own rollout; rows are independent, so a worker pool can split them.
        """
        y = np.atleast_2d(np.asarray(y, dtype=float))
        m = self.shape_dimension
        ev = self.evaluate_path(y[:, :m], y[:, m:])
        out = np.empty((y.shape[0], 7 if self.target_rotation is not None else 4))
        out[:, 0] = ev.fitness - ev.terms["reach"] / self.weights["reach"]
        out[:, 1:] = self.ee_residual(ev.base_rotation, ev.base_position, y[:, m:])
        return out

    def ee_in_base(self, theta) -> np.ndarray:
        """End-effector positions (P, 3) in the base frame at joint states (P, n) [m]."""
        return arm_kinematics(self.robot, theta, with_base=False, with_com=False).ee

    def ee_residual(self, rotation, position, theta) -> np.ndarray:
        """``p + R f(theta) - target`` (P, 3) [m] for final base poses (P, 3, 3), (P, 3).

        :func:`planner.model.kinematics.ee_residual` at the task's target position; with a
        target orientation (P, 6), the orientation error [rad] after it
        (:func:`planner.model.kinematics.pose_residual`).
        """
        if self.target_rotation is None:
            return ee_residual(rotation, position, self.ee_in_base(theta),
                               self.task.reach_position)
        kin = arm_kinematics(self.robot, theta, with_base=False, with_com=False,
                             with_orientation=True)
        return pose_residual(rotation, position, kin, self.task.reach_position,
                             self.target_rotation)

    @functools.cached_property
    def pose_branches(self) -> np.ndarray | None:
        """A pose target's IK branches with the base at its initial pose (k, n), or None.

        :func:`planner.model.ik.ik_branches`: for a 6-DoF arm every branch (finitely many), for
        a redundant arm points of its self-motion manifolds. The exact reach starts a seed whose
        kinematic IK fails from the branch nearest it
        (:func:`planner.dynamics.reach.reach_target`), so the search's seeds of Theta_d cover
        every branch.
        """
        if self.target_rotation is None or not self.exact_reach:
            return None
        task = self.task
        branches = ik_branches(self.robot, task.reach_position, task.target_orientation_wxyz,
                               task.base_position, task.base_quaternion_wxyz)
        branches.flags.writeable = False
        return branches

    @functools.cached_property
    def target_rotation(self) -> np.ndarray | None:
        """The end-effector frame's target attitude (3, 3), or None: a position target."""
        quat = self.task.target_orientation_wxyz
        if quat is None:
            return None
        rot = quaternion_wxyz_to_rotation(quat)
        rot.flags.writeable = False
        return rot

    def _score(self, shape: np.ndarray, plans: Reach) -> Evaluation:
        with np.errstate(all="ignore"):
            dquat = quaternion_error(self.task.desired_base_quaternion_wxyz,
                                     rotation_to_quaternion_wxyz(plans.rotation))
            dpos = plans.position - self.task.desired_base_position
            ctx = Context(problem=self, shape=shape,
                          theta_final=np.asarray(plans.joints), quaternion_error=dquat,
                          position_error=dpos, reach_miss=plans.miss)
            # the terms this problem was built with (its weights), whatever was registered since
            terms = {name: TERMS[name].function(ctx) for name in self.weights}
            fitness = combine(terms, self.weights)
        return Evaluation(fitness=fitness, terms=terms, quaternion_error=dquat,
                          position_error=dpos, base_rotation=plans.rotation,
                          base_position=plans.position, theta_final=ctx.theta_final,
                          reach_miss=plans.miss)

    def limit_violations(self, shape: np.ndarray, theta_final=None):
        """``L_rate`` and ``L_acc`` (P,): the excess of the provable peak bounds.

        :func:`planner.problem.limits.bound_excess` (the family's peak bounds over all of
        [0, t_f]): zero proves the plan within its limits at every t, not only at sample times.
        """
        task = self.task
        theta_final = None if theta_final is None else np.asarray(theta_final)
        return bound_excess(self.trajectory, shape, theta_final, task.rate_limit,
                            task.acceleration_limit)

    @functools.cached_property
    def ranking_problem(self) -> PlanningProblem:
        """The problem with the rollout :meth:`objective` ranks by (see ``ranking_steps``)."""
        steps = self.ranking_steps
        if steps is None or max(steps, self.momentum_steps) >= self.discretization.steps:
            return self
        steps = max(steps, self.momentum_steps)
        disc = Discretization(steps=steps, order=self.discretization.order)
        ranking = dataclasses.replace(self, discretization=disc, ranking_steps=None,
                                      reach_tolerance=max(self.reach_tolerance,
                                                          RANKING_REACH_TOLERANCE))
        # one clearance model for both (building one loads the meshes)
        ranking.__dict__["clearance_term"] = self.clearance_term
        ranking.__dict__["clearance_thresholds"] = self.clearance_thresholds
        ranking.__dict__["momentum"] = self.momentum
        ranking.__dict__["predicted_base"] = self.predicted_base
        ranking.__dict__["pose_branches"] = self.pose_branches
        ranking.__dict__["mesh_thresholds"] = self.mesh_thresholds
        ranking.__dict__["environment_thresholds"] = self.environment_thresholds
        return ranking

    def objective(self, x) -> np.ndarray:
        """F for each row of ``x`` (P, D) on the ranking rollout: what the swarm minimizes.

        The array-only function the optimizers see (``ranking_steps``); non-finite rows score
        +inf. :meth:`fitness` is the same on the accurate rollout.
        """
        return _fitness(self.ranking_problem, x)

    def fitness(self, x) -> np.ndarray:
        """F for each row of ``x`` (P, D) on ``discretization``: what the polish minimizes."""
        return _fitness(self, x)

    __call__ = objective


def _fitness(problem: PlanningProblem, x) -> np.ndarray:
    """``problem.evaluate(x).fitness`` with every non-finite row scored +inf."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    fitness = np.full(x.shape[0], np.inf)
    finite = np.all(np.isfinite(x), axis=1)
    if finite.any():
        fitness[finite] = problem.evaluate(x[finite]).fitness
    return fitness
