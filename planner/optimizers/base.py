"""What every optimizer shares: the result contract, box handling and the generation loop.

The optimizers see arrays only. An objective is a function ``objective(X) -> f`` taking positions
``X`` of shape ``(n, D)`` and returning ``n`` floats; the search space is the box
``lower <= x <= upper``. Any non-finite value the objective returns (``nan``, ``inf``, ``-inf``)
is read as ``+inf``, so infeasible or failed evaluations rank last and never stall a run.

Each optimizer module builds two callables, ``initialise() -> Snapshot`` and
``step() -> Snapshot``, and hands them to :func:`run_generations`, which owns the parts that are
the same everywhere: the progress callback, the convergence test, ``KeyboardInterrupt`` handling
and the :class:`OptimizeResult`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Optional, Protocol, Sequence

import numpy as np

if TYPE_CHECKING:
    from planner.optimizers.polish import PolishResult

STATUSES = ("max_generations", "converged", "interrupted")
"""The reasons a run can end, as stored in :attr:`OptimizeResult.status`."""

Objective = Callable[[np.ndarray], np.ndarray]
"""``objective(X)`` with ``X`` of shape ``(n, D)`` returns an array of ``n`` floats."""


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
        not, so ``fun <= history[-1].min()``.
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


class _HasGenerations(Protocol):
    generations: int


def with_generations(params: _HasGenerations, generations: int) -> _HasGenerations:
    """Return a copy of an optimizer's parameters with a different generation budget.

    Parameters
    ----------
    params : dataclass
        Any optimizer parameter dataclass (they all have a ``generations`` field).
    generations : int
        New maximum number of generations, ``>= 0``.

    Returns
    -------
    dataclass
        ``dataclasses.replace(params, generations=generations)``, validated.
    """
    return dataclasses.replace(params, generations=generations)


def check_count(name: str, value: object, minimum: int) -> None:
    """Raise ``ValueError`` unless `value` is an integer ``>= minimum``.

    Parameters
    ----------
    name : str
        Parameter name used in the message.
    value : object
        Value to check.
    minimum : int
        Smallest allowed value.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def check_real(name: str, value: object, minimum: float = 0.0, strict: bool = False) -> None:
    """Raise ``ValueError`` unless `value` is a finite real ``>= minimum`` (``>`` if `strict`).

    Parameters
    ----------
    name : str
        Parameter name used in the message.
    value : object
        Value to check.
    minimum : float, optional
        Lower limit.
    strict : bool, optional
        Whether the limit itself is excluded.
    """
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    ok = ok and bool(np.isfinite(value)) and (value > minimum if strict else value >= minimum)
    if not ok:
        relation = ">" if strict else ">="
        raise ValueError(f"{name} must be a finite number {relation} {minimum}, got {value!r}")


def check_convergence_fields(patience: object, ftol: object, xtol: object) -> None:
    """Validate the three convergence-test fields shared by all parameter dataclasses.

    Parameters
    ----------
    patience : int or None
        Window length in generations, ``>= 1``, or ``None`` to disable the test.
    ftol : float
        Improvement tolerance, ``>= 0``.
    xtol : float
        Spread tolerance in box widths, ``>= 0``.
    """
    if patience is not None:
        check_count("convergence_patience", patience, 1)
    check_real("convergence_ftol", ftol)
    check_real("convergence_xtol", xtol)


def validate_problem(
    lower: np.ndarray, upper: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Check the search box and the random generator; return the box as float arrays.

    Parameters
    ----------
    lower, upper : array_like
        Shape ``(D,)``, ``D >= 1``, finite, with ``lower < upper`` in every dimension.
    rng : numpy.random.Generator
        Source of every random number the optimizer draws.

    Returns
    -------
    lower, upper : numpy.ndarray
        Float copies of the bounds.

    Raises
    ------
    ValueError
        If the shapes differ, are not 1-D, are empty, or the box is empty or unbounded.
    TypeError
        If `rng` is not a ``numpy.random.Generator``.
    """
    lower = np.array(lower, dtype=float)
    upper = np.array(upper, dtype=float)
    if lower.ndim != 1 or lower.shape != upper.shape or lower.size == 0:
        raise ValueError(
            "lower and upper must be 1-D arrays of the same length D >= 1, "
            f"got shapes {lower.shape} and {upper.shape}"
        )
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise ValueError("lower and upper must be finite (the search box must be bounded)")
    empty = np.flatnonzero(lower >= upper)
    if empty.size:
        raise ValueError(
            f"lower must be < upper in every dimension; violated at indices {empty.tolist()}"
        )
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), got {rng!r}"
        )
    return lower, upper


def check_start(x0, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
    """``x0`` as a float array of the box's shape inside the box, or None; else ValueError."""
    if x0 is None:
        return None
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != lower.shape:
        raise ValueError(f"x0 must have shape {lower.shape}, got {x0.shape}")
    if not (np.all(np.isfinite(x0)) and np.all(x0 >= lower) and np.all(x0 <= upper)):
        raise ValueError("x0 must be finite and inside the box [lower, upper]")
    return x0.copy()


def evaluate(objective: Objective, positions: np.ndarray) -> np.ndarray:
    """Evaluate all rows of `positions` in one objective call; non-finite values become ``+inf``.

    Parameters
    ----------
    objective : callable
        ``objective(X) -> f`` for ``X`` of shape ``(n, D)``.
    positions : numpy.ndarray
        Shape ``(n, D)``. The objective receives a copy, so it cannot alter the swarm.

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)`` float values, with every ``nan``/``inf``/``-inf`` replaced by ``+inf``.

    Raises
    ------
    ValueError
        If the objective does not return exactly one value per row.
    """
    values = np.asarray(objective(np.array(positions, dtype=float)), dtype=float)
    if values.shape != (positions.shape[0],):
        raise ValueError(
            f"objective must return an array of shape ({positions.shape[0]},) for X of shape "
            f"{positions.shape}, got shape {values.shape}"
        )
    return np.where(np.isfinite(values), values, np.inf)


def clamp_velocity(velocity: np.ndarray, v_max: np.ndarray) -> np.ndarray:
    """Clip every velocity component to ``[-v_max, v_max]`` (per dimension).

    Parameters
    ----------
    velocity : numpy.ndarray
        Shape ``(..., D)``.
    v_max : numpy.ndarray
        Shape ``(D,)``, positive: largest allowed step per generation.

    Returns
    -------
    numpy.ndarray
        Clipped copy of `velocity`.
    """
    return np.clip(velocity, -v_max, v_max)


def confine_to_box(
    position: np.ndarray, velocity: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Clip positions to the box and zero the velocity components that hit a wall.

    A particle that leaves the box through face ``d`` is put back on that face and its velocity
    component ``d`` is set to zero ("absorbing walls"), so it does not keep pushing outwards.

    Parameters
    ----------
    position, velocity : numpy.ndarray
        Shape ``(..., D)``.
    lower, upper : numpy.ndarray
        Shape ``(D,)``.

    Returns
    -------
    position, velocity : numpy.ndarray
        New arrays; positions inside the closed box.
    """
    clipped = np.clip(position, lower, upper)
    velocity = np.where(clipped != position, 0.0, velocity)
    return clipped, velocity


def swarm_spread(positions: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest per-dimension extent of a set of points, in box widths.

    Parameters
    ----------
    positions : numpy.ndarray
        Shape ``(n, D)``.
    lower, upper : numpy.ndarray
        Shape ``(D,)``.

    Returns
    -------
    float
        ``max_d (max_i x_id - min_i x_id) / (upper_d - lower_d)``, in ``[0, 1]`` for points
        inside the box.
    """
    extent = positions.max(axis=0) - positions.min(axis=0)
    return float(np.max(extent / (upper - lower)))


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


def run_generations(
    initialise: Callable[[], Snapshot],
    step: Callable[[], Snapshot],
    params,
    *,
    swarm_names: tuple[str, ...],
    fallback_x: np.ndarray,
    callback: Callback | None,
) -> OptimizeResult:
    """Run ``initialise`` then up to `generations` calls of ``step`` and build the result.

    After initialisation and after every generation the callback (if any) receives a
    :class:`GenerationInfo`; if it returns a true value the run stops with status
    ``"interrupted"``. Otherwise the convergence test (:func:`has_converged`) may stop it with
    ``"converged"``. A ``KeyboardInterrupt`` raised inside ``initialise``, ``step`` (that is,
    inside the objective) or the callback is caught and the state after the last *completed*
    generation is returned with status ``"interrupted"``; if initialisation itself was
    interrupted there is no evaluated point, so the result has ``x = fallback_x``,
    ``fun = inf`` and a history row of ``inf``.

    Parameters
    ----------
    initialise, step : callable
        Return a :class:`Snapshot` after initialisation / after one more generation.
    params : dataclass
        The optimizer's parameters: ``generations`` (the budget, ``>= 0``) and
        ``convergence_patience``, ``convergence_ftol``, ``convergence_xtol`` (passed to
        :func:`has_converged`).
    swarm_names : tuple of str
        Names of the columns of the history.
    fallback_x : numpy.ndarray
        Reported position if interrupted before anything was evaluated.
    callback : callable or None
        Progress callback.

    Returns
    -------
    OptimizeResult
        The result, consistent with the last completed generation.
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
            if callback is not None:
                info = GenerationInfo(
                    generation=generation,
                    evaluations=snapshot.evaluations,
                    best_f=snapshot.fun,
                    swarm_best_f=history[-1].copy(),
                )
                if callback(info):
                    status = "interrupted"
                    message = f"callback requested a stop after generation {generation}"
                    break
            if has_converged(best_history, snapshot.spread, *convergence):
                patience, ftol, xtol = convergence
                status = "converged"
                message = (
                    f"best value improved by <= {ftol:g} over {patience} generations and the "
                    f"personal bests span {snapshot.spread:.3g} <= {xtol:g} box widths"
                )
                break
            if generation >= generations:
                break
            current = step()
    except KeyboardInterrupt:
        status = "interrupted"
        done = len(history) - 1
        message = (
            "KeyboardInterrupt during initialisation; no point was evaluated"
            if snapshot is None
            else f"KeyboardInterrupt; returning the state after generation {done}"
        )
    if snapshot is None:
        return OptimizeResult(
            x=np.array(fallback_x, dtype=float),
            fun=float("inf"),
            generations=0,
            evaluations=0,
            history=np.full((1, len(swarm_names)), np.inf),
            swarm_names=swarm_names,
            status=status,
            message=message,
        )
    return OptimizeResult(
        x=np.array(snapshot.x, dtype=float),
        fun=float(snapshot.fun),
        generations=len(history) - 1,
        evaluations=snapshot.evaluations,
        history=np.vstack(history),
        swarm_names=swarm_names,
        status=status,
        message=message,
    )
