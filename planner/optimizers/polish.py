"""Local refinement of a swarm's best point: bounded L-BFGS-B on batched finite differences.

A particle swarm finds the basin; it is slow at the bottom of a narrow, curved valley. On the
12-D Rosenbrock function every swarm here ends its default budget in the valley at f = 7-9,
where a quasi-Newton method needs about a thousand evaluations to reach the minimum. So, like
``scipy.optimize.differential_evolution(polish=True)``, each optimizer ends by polishing its best
point with L-BFGS-B (``scipy.optimize.minimize(method="L-BFGS-B")``) inside the search box.

The optimizers see values only, so the gradient is a one-sided finite difference. It is computed
in **one objective call** of ``D + 1`` rows, the point and one step along each axis, so a polish
iteration is batched like a swarm generation and a process pool splits it the same way. The step
in dimension ``d`` is ``sqrt(eps) * max(|x_d|, upper_d - lower_d)``, taken towards the inside of
the box at the upper wall, so every evaluated point lies in the box.

The polish is deterministic: it draws no random numbers, and its result depends only on the
start point. It never makes the result worse: the reported point is the best row it evaluated,
or the start point if no row was better. It stops when L-BFGS-B converges (scipy's default
tolerances), when the next gradient would exceed the evaluation budget, or at the first
non-finite value (L-BFGS-B cannot step through ``inf``; a failed rollout marks the edge of the
region where F is defined).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.optimize

from planner.core.numdiff import difference_steps as _steps
from planner.core.numdiff import forward_differences
from planner.optimizers.checks import check_count, evaluate
from planner.optimizers.result import Objective, OptimizeResult, PolishResult

_RELATIVE_STEP = float(np.sqrt(np.finfo(float).eps))


class _Stop(Exception):
    """Raised inside the L-BFGS-B callback chain to end the polish (private)."""

    def __init__(self, status: str, message: str):
        super().__init__(message)
        self.status, self.message = status, message


def difference_steps(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Signed finite-difference steps: ``sqrt(eps) * max(|x|, width)``, inward at the upper wall.

    Parameters
    ----------
    x : numpy.ndarray
        Shape ``(D,)``, inside the box.
    lower, upper : numpy.ndarray
        Shape ``(D,)`` search box.

    Returns
    -------
    numpy.ndarray
        Shape ``(D,)``: the step along each axis; ``x + step`` lies in the box.
    """
    return _steps(x, _RELATIVE_STEP, floor=upper - lower, upper=upper)


def polish(
    objective: Objective,
    x0: np.ndarray,
    f0: float,
    lower: np.ndarray,
    upper: np.ndarray,
    max_evaluations: int,
) -> PolishResult:
    """Refine `x0` with bounded L-BFGS-B on forward differences, within an evaluation budget.

    Parameters
    ----------
    objective : callable
        ``objective(X) -> f`` for ``X`` of shape ``(n, D)``; called with ``D + 1`` rows at a
        time. Non-finite values count as ``+inf`` and end the polish.
    x0 : numpy.ndarray
        Shape ``(D,)`` start point inside the box.
    f0 : float
        Objective value at `x0` (known from the swarm; not evaluated again).
    lower, upper : numpy.ndarray
        Shape ``(D,)`` search box.
    max_evaluations : int
        Largest number of rows evaluated, ``>= 0``.

    Returns
    -------
    PolishResult
        The best point evaluated and why the polish ended.
    """
    check_count("max_evaluations", max_evaluations, 0)
    x0 = np.clip(np.array(x0, dtype=float), lower, upper)
    d = x0.size
    best = {"x": x0.copy(), "f": float(f0)}
    if max_evaluations < d + 1 or not np.isfinite(f0):
        why = (f"the budget ({max_evaluations}) is below one gradient ({d + 1} evaluations)"
               if max_evaluations < d + 1 else "the start value is not finite")
        return PolishResult(x0, float(f0), float(f0), 0, 0, "skipped", f"skipped: {why}")

    gradient = _BatchedGradient(objective, lower, upper, max_evaluations, best)
    try:
        found = scipy.optimize.minimize(gradient, x0, jac=True, method="L-BFGS-B",
                                        bounds=scipy.optimize.Bounds(lower, upper),
                                        callback=gradient.count_iteration,
                                        options={"maxiter": 10**9, "maxfun": 10**9})
    except _Stop as stop:
        status, message = stop.status, stop.message
    except KeyboardInterrupt:
        status, message = "interrupted", "KeyboardInterrupt; returning the best point so far"
    else:
        status = "converged" if bool(found.success) else "stopped"
        message = f"L-BFGS-B: {found.message}"
    return PolishResult(x=best["x"], fun=best["f"], start_fun=float(f0),
                        evaluations=gradient.evaluations, iterations=gradient.iterations,
                        status=status, message=message)


class _BatchedGradient:
    """``x -> (f(x), forward-difference gradient)`` in one objective call of D + 1 rows.

    The gradient is :func:`planner.core.numdiff.forward_differences` with the steps of
    :func:`difference_steps`.

    Keeps the best row evaluated in ``best`` and stops (:class:`_Stop`) before the budget would
    be exceeded or at the first non-finite value.
    """

    def __init__(self, objective, lower, upper, max_evaluations: int, best: dict):
        self.objective, self.lower, self.upper = objective, lower, upper
        self.max_evaluations, self.best = max_evaluations, best
        self.evaluations = self.iterations = 0

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        d = x.size
        if self.evaluations + d + 1 > self.max_evaluations:
            raise _Stop("budget",
                        f"stopped: the evaluation budget ({self.max_evaluations}) is spent")
        jac = forward_differences(self._rows, x, steps=difference_steps(x, self.lower,
                                                                         self.upper))
        return float(jac.value[0]), jac.matrix[0]

    def _rows(self, rows: np.ndarray) -> np.ndarray:
        """The objective at the gradient's rows: the best kept, a non-finite value a stop."""
        values = evaluate(self.objective, rows)
        self.evaluations += rows.shape[0]
        k = int(np.argmin(values))
        if values[k] < self.best["f"]:
            self.best["x"], self.best["f"] = rows[k].copy(), float(values[k])
        if not np.all(np.isfinite(values)):
            raise _Stop("non_finite", "stopped: the objective was not finite near the point")
        return values

    def count_iteration(self, _xk: np.ndarray) -> None:
        self.iterations += 1


def polish_result(
    result: OptimizeResult,
    objective: Objective,
    lower: np.ndarray,
    upper: np.ndarray,
    max_evaluations: int,
    rescore: bool = False,
) -> OptimizeResult:
    """Polish the best point of a finished swarm run and return the updated result.

    An interrupted run is returned unchanged (a stop request means stop). ``max_evaluations = 0``
    returns it unchanged too. Otherwise `x`, `fun` and `evaluations` include the polish, which
    is recorded in :attr:`OptimizeResult.polish`; `history` stays the swarms' own. A
    ``KeyboardInterrupt`` during the polish keeps the best point so far and sets the status to
    ``"interrupted"``.

    Parameters
    ----------
    result : OptimizeResult
        The swarm run.
    objective : callable
        The objective the swarm minimized, or (``rescore``) the one the polish minimizes.
    lower, upper : numpy.ndarray
        Its search box.
    max_evaluations : int
        The polish budget (rows), ``>= 0``.
    rescore : bool
        ``objective`` is not the swarm's: the best point is evaluated on it first (one row more
        than the budget), and ``fun`` is its value there even if the polish finds nothing
        better (so it may exceed ``history[-1].min()``, the swarm's values).

    Returns
    -------
    OptimizeResult
    """
    if result.interrupted or max_evaluations == 0:
        return result
    start_fun, spent = result.fun, 0
    if rescore:
        try:
            start_fun, spent = float(evaluate(objective, np.asarray(result.x)[None])[0]), 1
        except KeyboardInterrupt:  # the swarm had ended: keep its result, unpolished
            return dataclasses.replace(
                result, status="interrupted",
                message=f"KeyboardInterrupt before the polish (the swarms had ended: "
                        f"{result.message})")
    done = polish(objective, result.x, start_fun, lower, upper, max_evaluations)
    done = dataclasses.replace(done, evaluations=done.evaluations + spent)
    changes = {"x": done.x, "fun": done.fun, "evaluations": result.evaluations + done.evaluations,
               "polish": done}
    if done.status == "interrupted":
        changes["status"] = "interrupted"
        changes["message"] = (f"KeyboardInterrupt during the polish, returning its best point so "
                              f"far (the swarms had ended: {result.message})")
    return dataclasses.replace(result, **changes)
