"""The optimizers' contract: the objective, the progress report, the result and the parameters.

The optimizers see arrays only. An objective is a function ``objective(X) -> f`` taking positions
``X`` of shape ``(n, D)`` and returning ``n`` floats; the search space is the box
``lower <= x <= upper``. Any non-finite value the objective returns (``nan``, ``inf``, ``-inf``)
is read as ``+inf``, so infeasible or failed evaluations rank last and never stall a run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Protocol

import numpy as np

STATUSES = ("max_generations", "converged", "interrupted")
"""The reasons a run can end, as stored in :attr:`OptimizeResult.status`."""

Objective = Callable[[np.ndarray], np.ndarray]
"""``objective(X)`` with ``X`` of shape ``(n, D)`` returns an array of ``n`` floats."""


@dataclass(frozen=True)
class PolishResult:
    """Outcome of a polish.

    Attributes
    ----------
    x : numpy.ndarray
        Shape ``(D,)``: best point evaluated (the start point if nothing was better).
    fun : float
        Objective value at `x`, ``<= start_fun``.
    start_fun : float
        Objective value at the start point (the swarm's best).
    evaluations : int
        Objective evaluations (rows) spent, a multiple of ``D + 1`` and at most the budget (plus
        the one that rescores the start, see :func:`polish_result`).
    iterations : int
        Completed L-BFGS-B iterations.
    status : str
        ``"converged"`` (L-BFGS-B's own test), ``"budget"`` (the next gradient would exceed the
        evaluation budget), ``"non_finite"`` (an evaluated row was not finite), ``"interrupted"``
        (``KeyboardInterrupt``), ``"skipped"`` (no budget for one gradient, or the start value
        is not finite) or ``"stopped"`` (L-BFGS-B ended for another reason, e.g. its line search
        failed).
    message : str
        One readable sentence saying why the polish ended.
    """

    x: np.ndarray
    fun: float
    start_fun: float
    evaluations: int
    iterations: int
    status: str
    message: str

    def __post_init__(self) -> None:
        x = np.array(self.x, dtype=float)
        x.setflags(write=False)
        object.__setattr__(self, "x", x)


@dataclass(frozen=True)
class GenerationInfo:
    """Progress report passed to the callback after initialisation and after each generation.

    Attributes
    ----------
    generation : int
        Completed generations; 0 right after initialisation.
    evaluations : int
        Cumulative number of objective evaluations (rows of ``X`` evaluated).
    best_f : float
        Best objective value found so far over every swarm (``inf`` if nothing finite yet).
    swarm_best_f : numpy.ndarray
        Shape ``(n_swarms,)``: best value found so far by each swarm, in the order of
        :attr:`OptimizeResult.swarm_names` (multi-swarm PSO: elite, child1, ..., child5).
    """

    generation: int
    evaluations: int
    best_f: float
    swarm_best_f: np.ndarray


Callback = Callable[[GenerationInfo], Optional[bool]]
"""Called with a :class:`GenerationInfo`; a true return value stops the run ("interrupted")."""


@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of an optimizer run.

    Attributes
    ----------
    x : numpy.ndarray
        Shape ``(D,)``: best position found (inside the search box).
    fun : float
        Objective value at `x` (``inf`` if no finite value was ever returned).
    generations : int
        Completed generations (initialisation not counted).
    evaluations : int
        Objective evaluations (rows) spent: up to the end of the last completed generation,
        plus those of the polish.
    history : numpy.ndarray
        Shape ``(generations + 1, n_swarms)``: row ``k`` is ``swarm_best_f`` after generation
        ``k``; row 0 is after initialisation.
    swarm_names : tuple of str
        Column names of `history`, e.g. ``("elite", "child1", ...)`` or ``("swarm",)``.
    status : str
        Why the run ended: ``"max_generations"``, ``"converged"`` or ``"interrupted"``.
    message : str
        One readable sentence saying why the run ended.
    polish : PolishResult or None
        The local refinement of the swarms' best point that ended the run
        (:mod:`planner.optimizers.polish`); ``None`` if there was none (budget 0, or the run
        was interrupted before it). `x`, `fun` and `evaluations` include it; `history` does
        not, so ``fun <= history[-1].min()`` (unless the polish minimized another objective,
        ``polish_objective`` of :func:`planner.optimizers.minimize`: then ``fun`` is its value).
    """

    x: np.ndarray
    fun: float
    generations: int
    evaluations: int
    history: np.ndarray
    swarm_names: tuple[str, ...]
    status: str
    message: str
    polish: PolishResult | None = None

    def __post_init__(self) -> None:
        for name in ("x", "history"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        expected = (self.generations + 1, len(self.swarm_names))
        if self.history.shape != expected:
            raise ValueError(
                f"history must have shape (generations + 1, n_swarms) = {expected}, "
                f"got {self.history.shape}"
            )

    @property
    def interrupted(self) -> bool:
        """Whether the run was stopped by the callback or by ``KeyboardInterrupt``."""
        return self.status == "interrupted"


@dataclass(frozen=True)
class Snapshot:
    """Summary of an optimizer's state at the end of a generation (input to the run loop).

    Attributes
    ----------
    x : numpy.ndarray
        Shape ``(D,)``: best position found so far.
    fun : float
        Objective value at `x`.
    swarm_best_f : numpy.ndarray
        Shape ``(n_swarms,)``: best value found so far by each swarm.
    spread : float
        Spread of the swarm used by the convergence test, in box widths (see
        :func:`swarm_spread`).
    evaluations : int
        Cumulative objective evaluations.
    """

    x: np.ndarray
    fun: float
    swarm_best_f: np.ndarray
    spread: float
    evaluations: int


class Params(Protocol):
    """What every optimizer's parameter dataclass has (frozen; checked in ``__post_init__``).

    Attributes
    ----------
    generations : int
        Generation budget, ``>= 0``.
    polish_evaluations : int
        Budget of the final polish (:mod:`planner.optimizers.polish`), ``>= 0``; 0 for none.
    convergence_patience : int or None
        Window of the convergence test in generations; None disables it.
    convergence_ftol, convergence_xtol : float
        Tolerances of the convergence test (:func:`planner.optimizers.loop.has_converged`).
    """

    generations: int
    polish_evaluations: int
    convergence_patience: int | None
    convergence_ftol: float
    convergence_xtol: float


class Search(Protocol):
    """An optimizer's state machine: what :func:`planner.optimizers.minimize` runs.

    Built as ``search(objective, lower, upper, rng, params, x0)`` from a checked box, generator,
    parameters and start point; :attr:`swarm_names` names the columns of the history.
    """

    swarm_names: tuple[str, ...]

    def initialise(self) -> Snapshot:
        """Draw and evaluate the initial population (generation 0)."""

    def step(self) -> Snapshot:
        """One more generation."""
