"""The optimizer registry and the one entry point every optimizer is run through.

An optimizer is a parameter dataclass (:class:`planner.optimizers.result.Params`) and a state
machine (:class:`planner.optimizers.result.Search`) registered under a name with
:func:`register_optimizer`. :func:`minimize` validates the box, the generator, the parameters
and the start point once, runs the state machine through the shared generation loop
(:func:`planner.optimizers.loop.run_generations`) and polishes the best point once
(:mod:`planner.optimizers.polish`). A new optimizer is one module: its parameters, its
``initialise``/``step`` and one :func:`register_optimizer` call; the contract tests
(tests/test_optimizers.py) then run over it automatically.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from planner.optimizers.checks import check_params, check_start, validate_problem
from planner.optimizers.loop import run_generations
from planner.optimizers.polish import polish_result
from planner.optimizers.result import Callback, Objective, OptimizeResult


@dataclass(frozen=True)
class OptimizerSpec:
    """A registered optimizer.

    Attributes
    ----------
    name : str
        Name on the command line and in ``[optimizer] name``.
    params : type
        Its parameter dataclass; ``params()`` are its defaults.
    search : callable
        ``search(objective, lower, upper, rng, params, x0)`` -> a
        :class:`~planner.optimizers.result.Search` (checked arguments).
    summary : str
        One line for ``--help`` and the docs.
    """

    name: str
    params: type
    search: Callable
    summary: str = ""

    def minimize(self, objective: Objective, lower, upper, rng: np.random.Generator,
                 params=None, callback: Callback | None = None, x0=None,
                 polish_callback=None, polish_objective=None) -> OptimizeResult:
        """:func:`minimize` with this optimizer."""
        return minimize(self, objective, lower, upper, rng, params, callback, x0,
                        polish_callback, polish_objective)


#: Registered optimizers by name, in registration order.
OPTIMIZERS: dict[str, OptimizerSpec] = {}


def register_optimizer(name: str, params: type, search: Callable,
                       summary: str = "") -> OptimizerSpec:
    """Register an optimizer under ``name`` (replacing one of the same name); returns its spec."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"an optimizer name must be a non-empty string, got {name!r}")
    if not isinstance(params, type) or not callable(search):
        raise TypeError("register_optimizer takes a parameter class and a search factory")
    spec = OptimizerSpec(name=name, params=params, search=search, summary=summary)
    OPTIMIZERS[name] = spec
    return spec


def optimizer_spec(name: str) -> OptimizerSpec:
    """The registered optimizer ``name``; a ``ValueError`` naming the choices otherwise."""
    try:
        return OPTIMIZERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown optimizer {name!r}; choose one of "
                         f"{', '.join(OPTIMIZERS)}") from None


def minimize(optimizer, objective: Objective, lower, upper, rng: np.random.Generator,
             params=None, callback: Callback | None = None, x0=None,
             polish_callback: Callable[[int, int], None] | None = None,
             polish_objective: Objective | None = None) -> OptimizeResult:
    """Minimize ``objective`` over the box ``[lower, upper]`` with a registered optimizer.

    Parameters
    ----------
    optimizer : str or OptimizerSpec
        The optimizer (see :data:`OPTIMIZERS`).
    objective : callable
        ``objective(X) -> f`` for ``X`` of shape ``(n, D)``; non-finite values count as
        ``+inf``.
    lower, upper : array_like
        Shape ``(D,)`` search box, ``lower < upper``.
    rng : numpy.random.Generator
        Source of all randomness; the result depends only on its state.
    params : dataclass, optional
        The optimizer's parameters (its defaults if None).
    callback : callable, optional
        Called with a :class:`~planner.optimizers.result.GenerationInfo` after initialisation
        and every generation; returning a true value stops the run (``"interrupted"``).
    x0 : array_like (D,), optional
        A start point in the box, evaluated with the initial population.
    polish_callback : callable, optional
        ``polish_callback(evaluations, budget)`` when the polish starts (0) and after each of
        its objective calls (progress).
    polish_objective : callable, optional
        What the polish minimizes, if not ``objective``: e.g. an accurate version of a cheaper
        objective the swarm ranks by. The swarm's best is evaluated on it once first (a row
        beside the polish budget), and ``fun`` is then that objective's value.

    Returns
    -------
    OptimizeResult
        The swarm's result, then its polish (``result.polish``).
    """
    spec = optimizer if isinstance(optimizer, OptimizerSpec) else optimizer_spec(optimizer)
    params = spec.params() if params is None else params
    if not isinstance(params, spec.params):
        raise TypeError(f"params of {spec.name} must be {spec.params.__name__}, got "
                        f"{type(params).__name__}")
    check_params(params)
    lower, upper = validate_problem(lower, upper, rng)
    search = spec.search(objective, lower, upper, rng, params, check_start(x0, lower, upper))
    result = run_generations(search.initialise, search.step, params,
                             swarm_names=tuple(search.swarm_names),
                             fallback_x=(lower + upper) / 2, callback=callback)
    budget = params.polish_evaluations
    return polish_result(result, _reporting(objective if polish_objective is None
                                            else polish_objective, polish_callback, budget),
                         lower, upper, budget, rescore=polish_objective is not None)


def _reporting(objective, callback, budget: int):
    """``objective`` that also tells ``callback`` the rows it evaluated (the polish's)."""
    if callback is None or budget == 0:
        return objective
    spent = [0]

    def reported(X):
        if spent[0] == 0:
            callback(0, budget)
        values = objective(X)
        spent[0] += len(X)
        callback(spent[0], budget)
        return values
    return reported
