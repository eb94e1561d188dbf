"""The typed settings of a planning run: what a config says, as frozen dataclasses.

:func:`planner.config.files.load_settings` reads the TOML layers into a :class:`Settings`;
:func:`planner.config.assemble.problem_from_settings` turns it into a problem.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from planner.dynamics.rollout import Discretization
from planner.problem.objective import Weights
from planner.problem.task import Task


@dataclass(frozen=True)
class SolverSettings:
    """The ``[optimizer]`` section: what :func:`solve_problem` runs when not told otherwise.

    Attributes
    ----------
    name : str
        Registered optimizer name (``mspso``, ``sapso``, ``pso``, ...).
    seed : int
        Seed of the optimizer's ``np.random.Generator``.
    generations : int or None
        Generation budget; None for the optimizer's own (the paper's).
    polish_evaluations : int or None
        Budget of the final polish; None for the optimizer's default, 0 for none.
    refine : bool
        Finish an exact-reach plan with the constrained local stage (planner.solve.refine).
    """

    name: str = "mspso"
    seed: int = 0
    generations: int | None = None
    polish_evaluations: int | None = None
    refine: bool = True


@dataclass(frozen=True)
class TrajectorySettings:
    """The ``[trajectory]`` section: the joint-path family and its options.

    Attributes
    ----------
    kind : str
        Registered family (:data:`planner.paths.family.FAMILIES`).
    options : tuple of (str, value)
        The family's options as given (``[trajectory]`` keys besides ``kind``).
    """

    kind: str = "paper"
    options: tuple = ()

    def as_dict(self) -> dict:
        """The options as a dict."""
        return dict(self.options)


@dataclass(frozen=True)
class Settings:
    """Everything a planning run needs, as read from the config files, typed.

    Attributes
    ----------
    robot : str
        URDF path (absolute) or a standard arm name.
    ee_frame : str
        End-effector frame.
    task : Task
        The ``[task]`` section (:class:`planner.problem.task.Task`).
    weights : Weights
        The ``[objective]`` scales (:class:`planner.problem.objective.Weights`).
    search_bound : float
        Half-width of the search box [rad].
    rollout : Discretization
        Steps and order of the Magnus integrator
        (:class:`planner.dynamics.rollout.Discretization`).
    optimizer : SolverSettings
        The ``[optimizer]`` section.
    sources : tuple of str
        The files read, in layering order.
    trajectory : TrajectorySettings
        The ``[trajectory]`` section.
    attitude_tolerance_deg : float or None
        ``[objective] attitude_tolerance_deg``: the final attitude as a constraint
        (planner.solve.attitude) [deg].
    peak_attitude_deg : float or None
        ``[objective] peak_attitude_deg``: the bound on the base attitude change along the
        motion, kept by the attitude stage (planner.solve.attitude) [deg].
    minimum_time : str or None
        ``[task] duration = "min"`` or ``"min-uniform"``
        (:data:`planner.problem.task.MINIMUM_TIME`): ``task`` has the nominal duration the
        search runs at; the plan is then retimed to the least t_f within the limits
        (planner.solve.mintime). None: the task's duration.
    srdf : str or None
        ``[robot] srdf``, resolved (absolute): the collision pairs its ``<disable_collisions>``
        lists are not checked; None for none.
    """

    robot: str
    ee_frame: str
    task: Task
    weights: Weights
    search_bound: float
    rollout: Discretization
    optimizer: SolverSettings
    sources: tuple
    trajectory: TrajectorySettings = TrajectorySettings()
    attitude_tolerance_deg: float | None = None
    peak_attitude_deg: float | None = None
    minimum_time: str | None = None
    srdf: str | None = None

    def record(self) -> dict:
        """The settings as JSON values (lists, numbers, strings), ``sources`` left out."""
        def plain(value):
            if isinstance(value, np.ndarray):
                return value.tolist()
            if isinstance(value, tuple) and all(hasattr(v, "as_dict") for v in value):
                return [v.as_dict() for v in value]  # the environment's bodies
            return float(value) if isinstance(value, np.floating) else value
        # the fields added later only when set, so older records (a sweep's hash) stay the same
        task = {f.name: plain(getattr(self.task, f.name))
                for f in dataclasses.fields(self.task)
                if not (f.name in ("environment", "target_orientation_wxyz")
                        and _unset(getattr(self.task, f.name)))}
        return {"robot": self.robot, "ee_frame": self.ee_frame, "task": task,
                "weights": self.weights.as_dict(), "search_bound": self.search_bound,
                "rollout": dataclasses.asdict(self.rollout),
                "optimizer": dataclasses.asdict(self.optimizer),
                "trajectory": {"kind": self.trajectory.kind, **self.trajectory.as_dict()}}


def _unset(value) -> bool:
    """An optional task field left at its default (None or no bodies)."""
    return value is None or (isinstance(value, tuple) and not value)
