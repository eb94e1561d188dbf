"""The planning problem: robot, task, parameterization, rollout settings and objective.

Build it with :func:`build_problem`, inspect it, and evaluate ``problem.objective(X)`` for any
batch of normalized coefficient vectors; solving it is a separate step (:mod:`planner.plan`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .config import SolverSettings
from .exceptions import TaskError
from .lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from .objective import Weights, bound_violation, combine, quaternion_error
from .robot import FreeFlyingRobot
from .rollout import Discretization, rollout
from .task import IKSolution, Task, solve_ik, solve_ik_min_base_offset
from .trajectory import JointTrajectory

#: Default half-width of the search box of each normalized coefficient b_i6, b_i7 [rad].
DEFAULT_SEARCH_BOUND = 5.0
#: Uniform samples per trajectory at which the rate and acceleration bounds are checked.
DEFAULT_CONSTRAINT_SAMPLES = 101


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Everything the objective computes for a batch of P coefficient vectors.

    Attributes
    ----------
    fitness : ndarray (P,)
        F; +inf where any term is not finite.
    terms : dict of ndarray (P,)
        ``attitude`` ||dq||, ``position`` ||dp|| [m], ``rate`` L_rate [rad/s],
        ``acceleration`` L_acc [rad/s^2].
    quaternion_error : ndarray (P, 4)
        ``[d_eta, dq]`` of eq 3.15.
    position_error : ndarray (P, 3)
        ``p_final - p_desired`` [m].
    base_rotation, base_position : ndarray (P, 3, 3), (P, 3)
        Final base pose.
    """

    fitness: np.ndarray
    terms: dict
    quaternion_error: np.ndarray
    position_error: np.ndarray
    base_rotation: np.ndarray
    base_position: np.ndarray


@dataclass(frozen=True, eq=False)
class PlanningProblem:
    """A free-floating point-to-point planning problem, ready to evaluate.

    Attributes
    ----------
    robot : FreeFlyingRobot
    task : Task
    ik : IKSolution or None
        How theta_d was obtained (None when the task gives target joints).
    trajectory : JointTrajectory
        Joint trajectory family from theta_0 to theta_d in t_f.
    weights : Weights
    discretization : Discretization
    search_bound : float
        The optimizer searches ``[-search_bound, search_bound]^{2n}`` [rad].
    constraint_samples : int
        Grid size of the rate/acceleration checks.
    solver : SolverSettings
        The configured optimizer (what :func:`planner.solve_problem` runs by default).
    config_files : tuple of str
        The config files the problem was built from (resolved paths), if any.
    """

    robot: FreeFlyingRobot
    task: Task
    ik: IKSolution | None
    trajectory: JointTrajectory
    weights: Weights = Weights()
    discretization: Discretization = Discretization()
    search_bound: float = DEFAULT_SEARCH_BOUND
    constraint_samples: int = DEFAULT_CONSTRAINT_SAMPLES
    solver: SolverSettings = SolverSettings()
    config_files: tuple = ()

    def __post_init__(self):
        if not (np.isfinite(self.search_bound) and self.search_bound > 0):
            raise TaskError(f"search_bound must be > 0, got {self.search_bound}")

    @property
    def dimension(self) -> int:
        """Size D = 2n of the decision vector."""
        return self.trajectory.dimension

    @property
    def lower(self) -> np.ndarray:
        """Lower corner of the search box."""
        return np.full(self.dimension, -self.search_bound)

    @property
    def upper(self) -> np.ndarray:
        """Upper corner of the search box."""
        return np.full(self.dimension, self.search_bound)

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

    def evaluate(self, x) -> Evaluation:
        """Roll out and score coefficient vectors ``x`` (P, 2n) or (2n,)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.ndim != 2 or x.shape[1] != self.dimension:
            raise TaskError(f"expected coefficient vectors of length {self.dimension}, "
                            f"got shape {x.shape}")
        with np.errstate(all="ignore"):
            motion = rollout(self.robot, self.trajectory, x, self._initial_rotation,
                             self.task.base_position, self.discretization)
            rot, pos = motion.final_rotation, motion.final_position
            dquat = quaternion_error(self.task.desired_base_quaternion_wxyz,
                                     rotation_to_quaternion_wxyz(rot))
            dpos = pos - self.task.desired_base_position
            rate, acc = self._limit_violations(x)
            terms = {
                "attitude": np.linalg.norm(dquat[:, 1:], axis=1),
                "position": np.linalg.norm(dpos, axis=1),
                "rate": rate,
                "acceleration": acc,
            }
            fitness = combine(terms, self.weights)
        return Evaluation(fitness=fitness, terms=terms, quaternion_error=dquat,
                          position_error=dpos, base_rotation=rot, base_position=pos)

    def _limit_violations(self, x: np.ndarray):
        """``L_rate`` and ``L_acc`` (P,) on the grid of ``constraint_samples`` times.

        The rates and accelerations (a sine and a cosine per sample and joint: most of the
        cost) are computed only for the rows whose trigonometry-free bounds
        (:meth:`JointTrajectory.peak_derivative_bounds`) exceed a limit; every other row has
        zero violation, exactly what the full computation gives.
        """
        task = self.task
        t = np.linspace(0.0, task.duration, self.constraint_samples)
        rate_bound, acc_bound = self.trajectory.peak_derivative_bounds(x, t)
        # "not <=" so that a NaN bound sends the row to the full computation too.
        check = ~((rate_bound <= task.rate_limit).all(axis=1)
                  & (acc_bound <= task.acceleration_limit).all(axis=1))
        rate, acc = np.zeros(x.shape[0]), np.zeros(x.shape[0])
        if check.any():
            _, rates, accs = self.trajectory.evaluate(x[check], t, derivatives=2)
            rate[check] = bound_violation(rates, task.rate_limit)
            acc[check] = bound_violation(accs, task.acceleration_limit)
        return rate, acc

    def objective(self, x) -> np.ndarray:
        """F for each row of ``x`` (P, 2n): the array-only function the optimizers see."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        fitness = np.full(x.shape[0], np.inf)
        finite = np.all(np.isfinite(x), axis=1)
        if finite.any():
            fitness[finite] = self.evaluate(x[finite]).fitness
        return fitness

    __call__ = objective


def build_problem(robot: FreeFlyingRobot, task: Task, weights: Weights = Weights(),
                  discretization: Discretization = Discretization(),
                  search_bound: float = DEFAULT_SEARCH_BOUND,
                  constraint_samples: int = DEFAULT_CONSTRAINT_SAMPLES) -> PlanningProblem:
    """Check the task against the robot, solve the IK for theta_d and assemble the problem.

    Raises
    ------
    TaskError
        If joint data do not fit the robot; :class:`UnreachableTargetError` if the target
        position cannot be reached.
    """
    task.check_robot(robot)
    if task.target_joints is not None:
        ik, theta_final = None, task.target_joints
    else:
        ik = solve_ik(robot, task.target_position, task.base_position,
                      task.base_quaternion_wxyz, task.joint_initial)
        if task.target_ik == "min_base_offset":
            ik = solve_ik_min_base_offset(robot, task, ik)
        theta_final = ik.joints
    trajectory = JointTrajectory(task.joint_initial, theta_final, robot.lower, robot.upper,
                                 task.duration)
    return PlanningProblem(robot=robot, task=task, ik=ik, trajectory=trajectory,
                           weights=weights, discretization=discretization,
                           search_bound=search_bound, constraint_samples=constraint_samples)
