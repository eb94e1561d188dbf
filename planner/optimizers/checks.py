"""Checks shared by the optimizers: counts, reals, the box, the start point, the values."""

from __future__ import annotations

import dataclasses

import numpy as np

from planner.optimizers.result import Objective, Params


def with_generations(params: Params, generations: int) -> Params:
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


def check_params(params: Params) -> None:
    """Check the fields every optimizer's parameters share (:class:`Params`); ValueError if not.

    The optimizer's own fields are its dataclass's to check (in ``__post_init__``).
    """
    for name in ("generations", "polish_evaluations", "convergence_patience",
                 "convergence_ftol", "convergence_xtol"):
        if not hasattr(params, name):
            raise TypeError(f"{type(params).__name__} has no field {name!r} (see "
                            "planner.optimizers.result.Params)")
    check_count("generations", params.generations, 0)
    check_count("polish_evaluations", params.polish_evaluations, 0)
    check_convergence_fields(params.convergence_patience, params.convergence_ftol,
                             params.convergence_xtol)
