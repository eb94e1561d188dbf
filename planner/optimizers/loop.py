"""The generation loop every optimizer runs: progress callback, convergence test, interrupts."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from planner.optimizers.checks import check_count
from planner.optimizers.result import (
    Callback,
    GenerationInfo,
    OptimizeResult,
    Params,
    Snapshot,
)


def has_converged(
    best_history: Sequence[float],
    spread: float,
    patience: int | None,
    ftol: float,
    xtol: float,
) -> bool:
    """Convergence test shared by all optimizers.

    Converged means: the best value improved by at most `ftol` (absolute) over the last
    `patience` generations, **and** the swarm's personal bests lie within `xtol` box widths of
    each other in every dimension.

    Parameters
    ----------
    best_history : sequence of float
        Best value so far after initialisation and after each generation.
    spread : float
        Current spread in box widths (:func:`swarm_spread` of the personal bests).
    patience : int or None
        Window length in generations; ``None`` disables the test.
    ftol : float
        Largest improvement over the window still counted as stagnation.
    xtol : float
        Largest spread counted as collapsed.

    Returns
    -------
    bool
        Whether the run should stop with status ``"converged"``. Never true while the best
        value is still infinite.
    """
    if patience is None or len(best_history) <= patience:
        return False
    then, now = best_history[-1 - patience], best_history[-1]
    if not np.isfinite(now):
        return False
    return bool(then - now <= ftol and spread <= xtol)


def run_generations(initialise: Callable[[], Snapshot], step: Callable[[], Snapshot],
                    params: Params, *, swarm_names: tuple[str, ...], fallback_x: np.ndarray,
                    callback: Callback | None) -> OptimizeResult:
    """Run ``initialise`` then up to ``params.generations`` calls of ``step``; build the result.

    After initialisation and after every generation the callback (if any) receives a
    :class:`GenerationInfo`; a true return value stops the run (``"interrupted"``). Otherwise
    :func:`has_converged` with the ``convergence_*`` fields of ``params`` may stop it
    (``"converged"``). A ``KeyboardInterrupt`` inside ``initialise``, ``step`` (the objective)
    or the callback is caught: the state after the last *completed* generation is returned
    (``"interrupted"``); if initialisation itself was interrupted, ``x = fallback_x``,
    ``fun = inf`` and one history row of ``inf``. ``swarm_names`` name the history's columns.
    """
    generations = params.generations
    check_count("generations", generations, 0)
    convergence = (params.convergence_patience, params.convergence_ftol,
                   params.convergence_xtol)
    history: list[np.ndarray] = []
    best_history: list[float] = []
    snapshot: Snapshot | None = None
    status, message = "max_generations", f"reached the generation budget ({generations})"
    try:
        current = initialise()
        while True:
            snapshot = current
            history.append(np.array(snapshot.swarm_best_f, dtype=float))
            best_history.append(snapshot.fun)
            generation = len(history) - 1
            if _stop_requested(callback, snapshot, generation, history[-1]):
                status = "interrupted"
                message = f"callback requested a stop after generation {generation}"
                break
            if has_converged(best_history, snapshot.spread, *convergence):
                status, message = "converged", _converged_message(convergence, snapshot.spread)
                break
            if generation >= generations:
                break
            current = step()
    except KeyboardInterrupt:
        status = "interrupted"
        message = ("KeyboardInterrupt during initialisation; no point was evaluated"
                   if snapshot is None else
                   f"KeyboardInterrupt; returning the state after generation {len(history) - 1}")
    if snapshot is None:
        return OptimizeResult(x=np.array(fallback_x, dtype=float), fun=float("inf"),
                              generations=0, evaluations=0,
                              history=np.full((1, len(swarm_names)), np.inf),
                              swarm_names=swarm_names, status=status, message=message)
    return OptimizeResult(x=np.array(snapshot.x, dtype=float), fun=float(snapshot.fun),
                          generations=len(history) - 1, evaluations=snapshot.evaluations,
                          history=np.vstack(history), swarm_names=swarm_names, status=status,
                          message=message)


def _stop_requested(callback, snapshot: Snapshot, generation: int, swarm_best) -> bool:
    """Report a generation to ``callback``; whether it asked to stop."""
    if callback is None:
        return False
    return bool(callback(GenerationInfo(generation=generation,
                                        evaluations=snapshot.evaluations,
                                        best_f=snapshot.fun, swarm_best_f=swarm_best.copy())))


def _converged_message(convergence, spread: float) -> str:
    patience, ftol, xtol = convergence
    return (f"best value improved by <= {ftol:g} over {patience} generations and the "
            f"personal bests span {spread:.3g} <= {xtol:g} box widths")
