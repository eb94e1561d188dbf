"""Solving a planning problem: run an optimizer on F, or evaluate given coefficients.

This is the thin layer between :mod:`planner.problem.problem` (arrays in, F out) and
:mod:`planner.optimizers` (which know nothing about robots). Worker processes, if any, are
managed here.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import time
from dataclasses import dataclass

import numpy as np

from planner.config.run import check_optimizer
from planner.core.errors import TaskError
from planner.optimizers import OPTIMIZERS, OptimizeResult, minimize
from planner.paths.retiming import Retiming
from planner.problem.problem import PlanningProblem
from planner.solve.background import BackgroundCall
from planner.solve.branches import BRANCH_STARTS, BranchSearch, branch_stage
from planner.solve.kernels import compile_stage
from planner.solve.mintime import retime
from planner.solve.observer import Callbacks, Observer
from planner.solve.parallel import ParallelObjective, max_workers
from planner.solve.refine import Refinement, paper_start
from planner.solve.refine import refine as refine_plan


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned (or evaluated) motion.

    Attributes
    ----------
    problem : PlanningProblem
    x : ndarray (D,)
        Decision vector: normalized path coefficients [rad], then (exact reach) the seed of
        the final joint angles [rad].
    optimizer : str or None
        Optimizer name; None when the coefficients were given.
    seed : int or None
    optimization : OptimizeResult or None
    wall_time_s : float
        Time spent in the search (or the single evaluation) [s].
    theta_final : ndarray (n,) or None
        Theta_d when known exactly (after the refine stage of exact reach); None: the
        decision vector's own (its seed resolved by :meth:`PlanningProblem.resolve`).
    refinement : Refinement or None
        The refine stage's record (exact reach), if it ran.
    retiming : Retiming or None
        ``[task] duration = "min"``: the time-optimal law along the planned path
        (:func:`planner.solve.mintime.retime`); the problem keeps the nominal duration.
    branches : BranchSearch or None
        Exact reach with the refine: what the branch-wise starts did
        (:func:`planner.solve.branches.branch_stage`); None if they did not run.

    What the plan does when executed is :func:`planner.results.outcome.finish` of it; the
    plan with its outcome and result document is :class:`planner.results.pipeline.PlanResult`.
    """

    def evaluation(self):
        """The problem's :class:`~planner.problem.objective.Evaluation` of this plan (one row)."""
        if self.theta_final is None:
            return self.problem.evaluate(self.x[None])
        m = self.problem.shape_dimension
        return self.problem.evaluate_path(self.x[None, :m], self.theta_final[None])

    problem: PlanningProblem
    x: np.ndarray
    optimizer: str | None
    seed: int | None
    optimization: OptimizeResult | None
    wall_time_s: float
    theta_final: np.ndarray | None = None
    refinement: Refinement | None = None
    retiming: Retiming | None = None
    branches: BranchSearch | None = None

    @property
    def coefficients(self) -> np.ndarray:
        """The shape in the family's user units (the paper's ``a = [a_16, a_17, ...]``)."""
        return self.problem.trajectory.coefficients(self.x[:self.problem.shape_dimension])

    @property
    def interrupted(self) -> bool:
        """Whether the search was stopped before its end."""
        return self.optimization is not None and self.optimization.interrupted


def optimize(problem: PlanningProblem, optimizer: str = "mspso", seed: int = 0,
             generations: int | None = None, workers: int = 1, callback=None,
             polish_evaluations: int | None = None, refine: bool = True,
             polish_callback=None, stage_callback=None, observer: Observer | None = None,
             branch_starts: int = BRANCH_STARTS) -> Plan:
    """Search the decision vector minimizing F, then refine it (exact reach).

    Parameters
    ----------
    problem : PlanningProblem
    optimizer : str
        A registered optimizer (:data:`planner.optimizers.OPTIMIZERS`).
    seed : int
        Seed of the ``np.random.Generator`` the optimizer draws from.
    generations : int, optional
        Generation budget; the paper's by default (40 for mspso, 100 for sapso).
    workers : int
        Processes evaluating F; the result is the same for any count. With more than one and
        exact reach, one more process computes the refine's start from the paper's plan
        during the search (:mod:`planner.solve.background`).
    callback : callable, optional
        Receives a :class:`planner.optimizers.GenerationInfo` every generation.
    polish_evaluations : int, optional
        Budget of the final L-BFGS-B polish of the best point (the optimizer's default, 2000,
        if None; 0 for the swarm alone). See :mod:`planner.optimizers.polish`. With exact
        reach the default is 0: the refine stage replaces it.
    refine : bool
        With exact reach, finish with the constrained SLSQP of :mod:`planner.solve.refine`.
    polish_callback : callable, optional
        ``polish_callback(evaluations, budget)`` as the polish runs (progress).
    stage_callback : callable, optional
        Called with ``"refine"`` when the refine stage starts (progress).
    observer : Observer, optional
        Told of every stage, generation and polish step (:mod:`planner.solve.observer`); in
        place of the three callbacks, which make one if it is not given.
    branch_starts : int
        With exact reach and the refine: the IK branch classes other than the refined plan's
        whose best point also starts the refine's SLSQP (:mod:`planner.solve.branches`, part
        of the ``"refine"`` stage); 0 for none.
    """
    branch_starts = _count("branch_starts", branch_starts, 0)
    spec, params = _run_params(optimizer, generations, polish_evaluations,
                               problem.exact_reach)
    _check_run(seed, workers)
    if observer is None:
        observer = Callbacks(callback, polish_callback, stage_callback)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    result = None
    # build (clearance model) and load or compile (the kernels) once, before the search's bar
    # and before the workers fork (planner.solve.kernels)
    with compile_stage(observer):
        problem.objective(0.5 * (problem.box_lower + problem.box_upper)[None])
    observer.on_stage("search", params.generations)
    # the refine's start from the paper's plan needs nothing from the swarm: with cores to
    # share, it runs in the background meanwhile (planner.solve.background)
    background = (BackgroundCall(functools.partial(paper_start, problem))
                  if workers > 1 and refine and problem.exact_reach and problem.ik is not None
                  else None)
    with background or contextlib.nullcontext():
        pool = ParallelObjective(problem, workers)
        try:
            with pool as objective:
                # the swarm ranks on the cheaper rollout, the polish minimizes the accurate F
                accurate = (None if problem.ranking_problem is problem
                            else objective.method("fitness"))
                result = minimize(spec, objective, problem.box_lower, problem.box_upper, rng,
                                  params, callback=observer.on_generation,
                                  x0=problem.start_point(),
                                  polish_callback=observer.on_polish,
                                  polish_objective=accurate)
        except KeyboardInterrupt:
            if result is None:
                raise
            pool.close(terminate=True)  # Ctrl-C while the workers stopped: the search had ended
        x, theta, refinement, retiming = np.asarray(result.x, dtype=float), None, None, None
        finished = _Finished(x)
        try:
            problem, x, theta, refinement, retiming = _local_stages(
                problem, finished, result, refine, workers, observer, background,
                branch_starts)
        except KeyboardInterrupt:  # a signal in the local stages: the last finished plan is kept
            x, theta, refinement = finished.x, finished.theta, finished.refinement
            message = ("interrupted after the search, in its local stages: the plan is the "
                       "search's best" if finished.stage == "search" else
                       f"interrupted after the {finished.stage} stage, in the next: the plan is "
                       f"the {finished.stage}'s")
            result = dataclasses.replace(result, status="interrupted", message=message)
    return Plan(problem=problem, x=x, optimizer=optimizer, seed=seed, optimization=result,
                wall_time_s=time.perf_counter() - start, theta_final=theta,
                refinement=refinement, retiming=retiming, branches=finished.branches)


@dataclasses.dataclass
class _Finished:
    """The plan of the last local stage that finished (mutable: filled as the stages end).

    A signal in a later stage keeps it: an interrupt in the attitude stage saves the refine's
    plan, not the search's.
    """

    x: np.ndarray
    theta: np.ndarray | None = None
    refinement: Refinement | None = None
    stage: str = "search"
    branches: BranchSearch | None = None


def _local_stages(problem, finished: _Finished, result, refine: bool, workers: int,
                  observer: Observer, background=None, branch_starts: int = BRANCH_STARTS):
    """After the search: the refine (exact reach), the attitude stage, the retiming.

    ``finished`` starts with the search's decision vector and is updated as each stage ends.
    ``background``: the :class:`BackgroundCall` computing the refine's paper start, if any.
    ``branch_starts``: classes of the branch-wise starts after the refine (0: none); their
    record goes to ``finished.branches``.
    Returns the (possibly retimed) problem, the decision vector, Theta_d (None: the decision
    vector's own), the local stage's record and the time law (``duration = "min"``) or None.
    """
    x, theta, refinement = finished.x, None, None
    if problem.exact_reach and refine and not result.interrupted:
        observer.on_stage("refine")
        ev = problem.evaluate(x[None])
        with ParallelObjective(problem.ranking_problem.path_values, workers) as values:
            refinement = refine_plan(problem, x[:problem.shape_dimension], ev.theta_final[0],
                                     float(ev.fitness[0]), values,
                                     paper=None if background is None else background.result)
            if branch_starts:
                refinement, finished.branches = branch_stage(problem, refinement,
                                                             branch_starts, values)
        theta = refinement.theta_final
        x = np.concatenate([refinement.shape, theta])
        finished.x, finished.theta, finished.refinement, finished.stage = (
            x, theta, refinement, "refine")
    if problem.exact_reach and problem.attitude_tolerance_deg is not None \
            and not result.interrupted:
        refinement = _attitude_stage(problem, x, theta, observer)
        theta, x = refinement.theta_final, np.concatenate([refinement.shape,
                                                           refinement.theta_final])
        finished.x, finished.theta, finished.refinement, finished.stage = (
            x, theta, refinement, "attitude")
    problem, retiming = retime(problem, x, theta)
    return problem, x, theta, refinement, retiming


def _attitude_stage(problem, x, theta, observer: Observer) -> Refinement:
    """The attitude-first stage (planner.solve.attitude) from ``x`` (Theta_d ``theta``)."""
    from planner.solve.attitude import attitude_first

    observer.on_stage("attitude")
    if theta is None:
        theta = problem.evaluate(x[None]).theta_final[0]
    return attitude_first(problem, x[:problem.shape_dimension], np.asarray(theta, float),
                          problem.attitude_tolerance_deg)


def evaluate_coefficients(problem: PlanningProblem, coefficients) -> Plan:
    """A plan from the family's coefficients (the paper's ``a``, t in seconds), not optimized.

    With exact reach the final joint angles are seeded at the paper's Theta_d (the IK solution
    nearest Theta_0) and then made to reach the target exactly.
    """
    start = time.perf_counter()
    x = problem.trajectory.from_coefficients(coefficients)
    if problem.exact_reach:
        x = np.concatenate([x, problem.trajectory.theta_final])
    problem.objective(x[None])
    return Plan(problem=problem, x=x, optimizer=None, seed=None, optimization=None,
                wall_time_s=time.perf_counter() - start)


def _count(name: str, value, minimum: int) -> int:
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer))
            or int(value) != value or value < minimum):
        raise TaskError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _run_params(optimizer: str, generations, polish_evaluations, exact_reach: bool):
    """The registered optimizer and its parameters with the run's budgets, checked."""
    spec = OPTIMIZERS[check_optimizer(optimizer)]
    params = spec.params()
    if generations is not None:
        params = dataclasses.replace(params, generations=_count("generations", generations, 0))
    if polish_evaluations is not None:
        params = dataclasses.replace(params, polish_evaluations=_count(
            "polish_evaluations", polish_evaluations, 0))
    elif exact_reach:  # exact reach: the local stage is the constrained refine (solve.refine)
        params = dataclasses.replace(params, polish_evaluations=0)
    return spec, params


def _check_run(seed, workers) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise TaskError(f"seed must be an integer >= 0, got {seed!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise TaskError(f"workers must be an integer >= 1, got {workers!r}")
    if workers > max_workers():
        raise TaskError(f"workers must be at most {max_workers()} on this machine (a few per "
                        f"core, within the open-file limit), got {workers}")
