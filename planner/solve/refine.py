"""The local stage of exact reach: SLSQP on (path shape, Theta_d) with the target as a constraint.

The swarm searches the decision vector ``(b, z)``, whose seed ``z`` the reach iteration turns into
a Theta_d on the target (:mod:`planner.dynamics.reach`). Near an optimum it is cheaper and sharper
to drop the inner iteration and let a constrained local solver move the path shape ``b`` and
Theta_d together: minimize F(b, Theta_d) subject to ``ee(b, Theta_d) = target`` (three equality
constraints, six with a target orientation; the end effector is measured from the base pose the
rollout gives), inside the search
box and the joint limits. scipy's SLSQP does it with gradients by batched forward differences
(:mod:`planner.core.numdiff`: one rollout batch of D rows beside the point per Jacobian of F and of
the constraint).

SLSQP runs on the swarm's ranking rollout (``PlanningProblem.ranking_problem``: 8 Magnus steps
instead of 28, F within about 2e-4 of the accurate one) and stops at an absolute change of F of
:data:`F_TOLERANCE`; :func:`planner.dynamics.reach.settle_reach` then puts the end effector on the
target to ``reach_tolerance`` on the accurate rollout (1-5 rollouts, Theta_d moves by the residual
only) and the plan is scored there. docs/paper-notes.md, "Exact reach", has the measurements.

It starts from the swarm's best plan (at most :data:`SWARM_START_ITERATIONS`: the swarm has found
the basin, SLSQP polishes) and from the paper's own start (b = 0, Theta_d the IK solution nearest
Theta_0, base held; at most :data:`PAPER_START_ITERATIONS`): the two are often in different basins
(paper case without clearance: 12.18 from the swarm's, 12.03 from the paper's), and the best plan
that reaches is kept. Deterministic: no random numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
from threadpoolctl import threadpool_limits

from planner.core.numdiff import FORWARD_STEP, LastPoint, forward_differences
from planner.dynamics.reach import settle_reach
from planner.problem.limits import peak_slack
from planner.solve.clearance import ROUND_ITERATIONS, keep_clearance, path_constraints

#: SLSQP iterations from the swarm's best plan at most.
SWARM_START_ITERATIONS = 10
#: SLSQP iterations from the paper's start at most (on the paper case without clearance it is
#: within 3e-4 of its limit, F = 12.0317, after 100 and converges after 114).
PAPER_START_ITERATIONS = 100
#: SLSQP's stopping tolerance on the change of F (absolute; F is about 12 on the paper case).
F_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Refinement:
    """Outcome of :func:`refine`.

    Attributes
    ----------
    shape : ndarray (m,)
        Path-shape coefficients [rad].
    theta_final : ndarray (n,)
        Theta_d [rad].
    fitness : float
        F of that plan (its own rollout, no reach iteration).
    miss : float
        End-effector distance from the target [m].
    evaluations : int
        Rollouts used (all starts).
    start : str
        Which start gave the plan (``"swarm"`` or ``"paper"``), or ``"none"`` if no start
        improved on the given plan.
    start_fitness : float or None
        F of the given plan on the accurate rollout (result.json ``refine.start_fitness``).
    """

    shape: np.ndarray
    theta_final: np.ndarray
    fitness: float
    miss: float
    evaluations: int
    start: str
    start_fitness: float | None = None


class _Limits:
    """The joint limits as inequality constraints (:func:`planner.problem.limits.peak_slack`)."""

    def __init__(self, problem):
        self.problem = problem

    def _margins(self, y: np.ndarray) -> np.ndarray:
        m, task = self.problem.shape_dimension, self.problem.task
        return peak_slack(self.problem.trajectory, y[:, :m], y[:, m:], task.rate_limit,
                          task.acceleration_limit)

    def margins(self, y: np.ndarray) -> np.ndarray:
        """``limit (1 - margin) - bound`` (2n,) at y: rates, then accelerations."""
        return self._margins(y[None])[0]

    def slope(self, y: np.ndarray) -> np.ndarray:
        """Their Jacobian (2n, D) by forward differences (one batch of D rows)."""
        return forward_differences(self._margins, y, FORWARD_STEP, value=self.margins(y)).matrix


def refine(problem, shape, theta_final, fitness: float, values=None, paper=None) -> Refinement:
    """Constrained local search from the given plan and from the paper's start.

    Parameters
    ----------
    problem : PlanningProblem
        With exact reach.
    shape, theta_final : ndarray
        The swarm's best plan (its Theta_d on the target).
    fitness : float
        Its F; a start's result replaces it only if lower and on the target.
    values : callable, optional
        ``problem.ranking_problem.path_values`` evaluated elsewhere (e.g. a
        :class:`planner.solve.parallel.ParallelObjective` of it); the problem's own by default.
    paper : callable, optional
        ``paper()`` returns :func:`paper_start` of this problem computed elsewhere (it needs
        nothing from the swarm: :func:`planner.solve.plan.optimize` runs it in the background while
        the swarm searches); asked after the swarm's start has run. Computed here if None. The
        result is the same either way.
    """
    swarm = _start(problem, "swarm", np.concatenate([shape, theta_final]),
                   SWARM_START_ITERATIONS, values)
    paper = paper_start(problem, values) if paper is None else paper()
    best = Refinement(np.asarray(shape, float), np.asarray(theta_final, float), float(fitness),
                      0.0, 0, "none")
    for found in (swarm, paper):
        if found is not None and found.fitness < best.fitness:
            best = found
    evaluations = sum(found.evaluations for found in (swarm, paper) if found is not None)
    best, rows = _keep_clearance(problem, best, values)
    return Refinement(best.shape, best.theta_final, best.fitness, best.miss, evaluations + rows,
                      best.start, float(fitness))


def _keep_clearance(problem, best: Refinement, values) -> tuple:
    """``(plan, rollouts)``: ``best``, or its re-solve under coal constraints if it keeps more.

    The clearance rounds of :func:`planner.solve.clearance.keep_clearance`, each an SLSQP run
    of at most :data:`ROUND_ITERATIONS` from the round's plan with the constraints found
    so far (and every constraint of :func:`_start`); without a clearance term, ``best``.
    """
    if problem.clearance_term is None or not np.isfinite(best.fitness):
        return best, 0
    spent = []

    def solve(y, mesh):
        found = _start(problem, best.start, y, ROUND_ITERATIONS, values, mesh)
        spent.append(found.evaluations)
        if not np.isfinite(found.fitness):
            return None
        return np.concatenate([found.shape, found.theta_final]), found
    _, found, _ = keep_clearance(problem, np.concatenate([best.shape, best.theta_final]), solve)
    return (best if found is None else found), sum(spent)


def paper_start(problem, values=None) -> Refinement | None:
    """SLSQP from the paper's own start (b = 0, the paper's Theta_d); None without one.

    Its :attr:`Refinement.fitness` is inf if the plan it ends on misses the target or is not
    finite; ``evaluations`` counts its rollouts.
    """
    if problem.ik is None:
        return None
    y0 = np.concatenate([problem.trajectory.neutral_shape(), problem.ik.joints])
    return _start(problem, "paper", y0, PAPER_START_ITERATIONS, values)


def _start(problem, name: str, y0, iterations: int, values=None, mesh=None) -> Refinement:
    """SLSQP from ``y0`` for at most ``iterations``, settled on the accurate rollout, scored.

    ``mesh``: :class:`planner.solve.clearance.MeshConstraints` kept as well (>= 0), with the
    proxy's clearance constraints of :func:`planner.solve.clearance.path_constraints` (a
    round must not trade one pair for another).
    """
    lo_j, hi_j = problem.final_joint_bounds
    box = problem.trajectory.shape_box(problem.search_bound)  # the family's search box
    bounds = scipy.optimize.Bounds(np.concatenate([box[0], lo_j]), np.concatenate([box[1], hi_j]))
    limits = _Limits(problem)
    # F less its reach term (the equality constraint replaces it), then the constraint, of
    # PlanningProblem.path_values of the ranking problem (or a worker pool of it); the lone
    # points of SLSQP's line search are evaluated in this process (a round trip to a worker
    # costs more than the row; the values are the same either way)
    single = problem.ranking_problem.path_values
    cached = LastPoint(single if values is None else values, "forward", single=single)
    y0 = np.clip(np.asarray(y0, dtype=float), bounds.lb, bounds.ub)
    extra = []
    if mesh is not None and len(mesh):  # a clearance round: the proxy's and coal's constraints
        path = LastPoint(path_constraints(problem, y0), "central", lower=bounds.lb,
                         upper=bounds.ub)
        extra = [{"type": "ineq", "fun": path.value, "jac": path.jacobian}, mesh.constraint()]
    # one BLAS thread: SLSQP's path (and so the plan) must not depend on the machine's thread
    # settings (a Dask worker runs with one, a shell with all cores)
    with np.errstate(all="ignore"), threadpool_limits(limits=1, user_api="blas"):
        found = scipy.optimize.minimize(
            lambda y: cached.value(y)[0], y0, jac=lambda y: cached.jacobian(y)[0],
            method="SLSQP", bounds=bounds,
            constraints=[{"type": "eq", "fun": lambda y: cached.value(y)[1:],
                          "jac": lambda y: cached.jacobian(y)[1:]},
                         {"type": "ineq", "fun": limits.margins, "jac": limits.slope}]
            + extra,
            options={"maxiter": iterations, "ftol": F_TOLERANCE})
    shape_found, theta, rollouts = _settled(problem, found.x, lo_j, hi_j)
    ev = problem.evaluate_path(shape_found[None], theta[None])
    f, miss = float(ev.fitness[0]), float(ev.reach_miss[0])
    if not (np.isfinite(f) and miss <= problem.reach_tolerance):
        f = np.inf
    return Refinement(shape_found, theta, f, miss, cached.rows + rollouts, name)


def _settled(problem, y, lower, upper):
    """``(shape, Theta_d, rollouts)``: y's Theta_d put on the target on the accurate rollout."""
    m = problem.shape_dimension
    shape = y[:m].copy()
    with np.errstate(all="ignore"):
        reach = settle_reach(problem.robot, lambda rows, theta: problem.final_pose(
                                 shape[None], theta), problem.task.target_position,
                             y[None, m:], lower, upper, tol=problem.reach_tolerance,
                             target_rotation=problem.target_rotation)
    return shape, reach.joints[0].copy(), int(reach.rollouts[0])
