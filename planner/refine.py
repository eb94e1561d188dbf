"""The local stage of exact reach: SLSQP on (path shape, Theta_d) with the target as a constraint.

The swarm searches the decision vector ``(b, z)``, whose seed ``z`` the reach iteration turns
into a Theta_d on the target (:mod:`planner.reach`). Near an optimum it is cheaper and sharper
to drop the inner iteration and let a constrained local solver move the path shape ``b`` and
Theta_d together: minimize F(b, Theta_d) subject to ``ee(b, Theta_d) = target`` (three equality
constraints; the end effector is measured from the base pose the rollout gives), inside the
search box and the joint limits. scipy's SLSQP does it with gradients by batched forward
differences (one rollout batch of D + 1 rows per gradient of F and of the constraint).

It starts from the swarm's best plan and from the paper's own start (b = 0, Theta_d the IK
solution nearest Theta_0, base held): the two are often in different basins (measured on the
paper case: 12.18 from the swarm's basin, 12.03 from the paper's; docs/paper-notes.md), and the
best plan that reaches is kept. Deterministic: no random numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
from threadpoolctl import threadpool_limits

#: SLSQP iterations per start at most.
MAX_ITERATIONS = 300
#: Relative forward-difference step (of max(|y|, 1)).
DIFFERENCE_STEP = 1e-7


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
    """

    shape: np.ndarray
    theta_final: np.ndarray
    fitness: float
    miss: float
    evaluations: int
    start: str


class _Cached:
    """F, the constraint and their forward-difference Jacobians, once per point, when asked.

    ``values(Y) -> (P, 4)`` is :meth:`PlanningProblem.path_values` (or a worker pool of it):
    F less its reach term (the equality constraint replaces it), then the constraint.
    """

    def __init__(self, values):
        self.values_of, self.evaluations = values, 0
        self.points, self.slopes = {}, {}

    def value(self, y: np.ndarray):
        """``(F, constraint)`` at y."""
        key = y.tobytes()
        if key not in self.points:
            v = self.values_of(y[None])[0]
            self.evaluations += 1
            self.points = {key: (v[0], v[1:])}
        return self.points[key]

    def slope(self, y: np.ndarray):
        """``(grad F, constraint Jacobian)`` at y, by forward differences in one batch."""
        key = y.tobytes()
        if key not in self.slopes:
            f0, c0 = self.value(y)
            h = DIFFERENCE_STEP * np.maximum(np.abs(y), 1.0)
            v = self.values_of(y + np.diag(h))
            self.evaluations += y.size
            self.slopes = {key: ((v[:, 0] - f0) / h, ((v[:, 1:] - c0) / h[:, None]).T)}
        return self.slopes[key]


def refine(problem, shape, theta_final, fitness: float, values=None) -> Refinement:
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
        ``problem.path_values`` evaluated elsewhere (e.g. a
        :class:`planner.parallel.ParallelObjective` of it); the problem's own by default.
    """
    m = problem.shape_dimension
    lo_j, hi_j = problem.final_joint_bounds
    box = problem.trajectory.shape_box(problem.search_bound)  # the family's search box
    bounds = scipy.optimize.Bounds(np.concatenate([box[0], lo_j]), np.concatenate([box[1], hi_j]))
    cached = _Cached(problem.path_values if values is None else values)
    best = Refinement(np.asarray(shape, float), np.asarray(theta_final, float), float(fitness),
                      0.0, 0, "none")
    starts = {"swarm": np.concatenate([shape, theta_final])}
    if problem.ik is not None:
        starts["paper"] = np.concatenate([problem.trajectory.neutral_shape(), problem.ik.joints])
    for name, y0 in starts.items():
        y0 = np.clip(y0, bounds.lb, bounds.ub)
        # one BLAS thread: SLSQP's path (and so the plan) must not depend on the machine's
        # thread settings (a Dask worker runs with one, a shell with all cores)
        with np.errstate(all="ignore"), threadpool_limits(limits=1, user_api="blas"):
            found = scipy.optimize.minimize(
                lambda y: cached.value(y)[0], y0, jac=lambda y: cached.slope(y)[0],
                method="SLSQP", bounds=bounds,
                constraints=[{"type": "eq", "fun": lambda y: cached.value(y)[1],
                              "jac": lambda y: cached.slope(y)[1]}],
                options={"maxiter": MAX_ITERATIONS, "ftol": 1e-12})
        ev = problem.evaluate_path(found.x[None, :m], found.x[None, m:])
        f, miss = float(ev.fitness[0]), float(ev.reach_miss[0])
        if np.isfinite(f) and miss <= problem.reach_tolerance and f < best.fitness:
            best = Refinement(found.x[:m].copy(), found.x[m:].copy(), f, miss, 0, name)
    return Refinement(best.shape, best.theta_final, best.fitness, best.miss,
                      cached.evaluations, best.start)
