"""The optimizer registry and the one entry point every optimizer is run through.

An optimizer is a parameter dataclass (:class:`planner.optimizers.result.Params`) and a state
machine (:class:`planner.optimizers.result.Search`) registered under a name with
:func:`register_optimizer`. :func:`minimize` validates the box, the generator, the parameters
and the start point once, runs the state machine through the shared generation loop
(:func:`planner.optimizers.loop.run_generations`) and polishes the best point once
(:mod:`planner.optimizers.polish`). A new optimizer is one module: its parameters, its
``initialise``/``step`` and one :func:`register_optimizer` call; the contract tests
(tests/test_optimizers.py) then run over it automatically.

Another package adds one without an edit here: an entry point of the group
:data:`ENTRY_POINT_GROUP` (``ffplanner.optimizers``) whose name is the optimizer's name and
whose object is either its :class:`OptimizerSpec` or a module that calls
:func:`register_optimizer` when imported. :data:`OPTIMIZERS` loads them at its first lookup
(not when :mod:`planner.optimizers` is imported); a plug-in that fails to load, or loads
without registering its name, is a :class:`PluginError` naming it when that name is asked for.
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from typing import Callable

import numpy as np

from planner.core.errors import PlannerError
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


#: Entry-point group of the optimizer plug-ins of other packages.
ENTRY_POINT_GROUP = "ffplanner.optimizers"


class PluginError(PlannerError):
    """An optimizer plug-in (entry point of :data:`ENTRY_POINT_GROUP`) cannot be used."""


class _Registry(dict):
    """The optimizers by name; the entry points of :data:`ENTRY_POINT_GROUP` load at first lookup.

    A plain ``dict`` for its users (``OPTIMIZERS[name]``, ``name in OPTIMIZERS``, iteration);
    every read first loads the plug-ins, once. Looking up a plug-in that failed to load raises
    its :class:`PluginError`.
    """

    def __init__(self):
        super().__init__()
        self.loaded = False
        self.broken: dict[str, str] = {}

    def load_plugins(self) -> None:
        """Load the entry points of :data:`ENTRY_POINT_GROUP` (once; again after ``reset``)."""
        if self.loaded:
            return
        self.loaded = True
        for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
            self.broken.pop(entry.name, None)
            problem = _load_plugin(entry)
            if problem is not None:
                self.broken[entry.name] = problem

    def reset(self) -> None:
        """Forget which plug-ins were loaded (the next lookup loads the entry points again)."""
        self.loaded = False
        self.broken.clear()

    def __getitem__(self, name):
        self.load_plugins()
        if name in self.broken and not dict.__contains__(self, name):
            raise PluginError(self.broken[name])
        return super().__getitem__(name)

    def __contains__(self, name):
        self.load_plugins()
        return super().__contains__(name)

    def __iter__(self):
        self.load_plugins()
        return super().__iter__()

    def __len__(self):
        self.load_plugins()
        return super().__len__()

    def get(self, name, default=None):
        """``self[name]`` if registered, else ``default``."""
        self.load_plugins()
        return super().get(name, default)

    def keys(self):
        """The names."""
        self.load_plugins()
        return super().keys()

    def values(self):
        """The specs."""
        self.load_plugins()
        return super().values()

    def items(self):
        """``(name, spec)`` pairs."""
        self.load_plugins()
        return super().items()


def _load_plugin(entry) -> str | None:
    """Import one entry point and register what it names; None, or why it cannot be used."""
    where = f"optimizer plug-in '{entry.name}' ({entry.value}, entry point group " \
            f"{ENTRY_POINT_GROUP})"
    try:
        loaded = entry.load()
    except Exception as exc:  # any failure of a third party's import is reported, not raised
        return f"{where} cannot be loaded: {type(exc).__name__}: {exc}"
    if isinstance(loaded, OptimizerSpec):
        if loaded.name != entry.name:
            return f"{where} names the optimizer '{loaded.name}', not '{entry.name}'"
        dict.__setitem__(OPTIMIZERS, entry.name, loaded)
    elif not dict.__contains__(OPTIMIZERS, entry.name):
        return (f"{where} registered no optimizer '{entry.name}' (its module must call "
                "planner.optimizers.register_optimizer, or the entry point name an OptimizerSpec)")
    return None


#: Registered optimizers by name, in registration order (plug-ins after the built-in ones).
OPTIMIZERS: dict[str, OptimizerSpec] = _Registry()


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
    """The registered optimizer ``name``; a ``ValueError`` naming the choices otherwise.

    A plug-in of that name that cannot be loaded raises its :class:`PluginError`.
    """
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
