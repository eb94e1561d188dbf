"""CMA-ES (Hansen's covariance matrix adaptation evolution strategy) through pycma.

The field's standard derivative-free optimizer for a dozen continuous variables, registered as
``cma`` beside the swarms so that a plan can be compared with it on the same objective, the
same budget and the same polish (``--optimizer cma``). pycma (PyPI ``cma``) runs the strategy
by ``ask()`` / ``tell()``: each generation asks for ``population`` points, evaluates them in one
objective call and tells pycma their *ranks*, so a non-finite value (read as ``+inf``) ranks
last and never reaches pycma's arithmetic (CMA-ES uses ranks only; pycma's ``tolfun`` test,
which looks at values, is then never the reason a run ends).

The search runs in box-normalized coordinates ``u = (x - lower) / (upper - lower)`` in
``[0, 1]^D`` (pycma's bound handling on that unit box), with the step size ``sigma0`` in box
widths. Randomness: pycma draws its normal samples through its ``randn`` option, here the run's
``np.random.Generator`` (pycma's own seeding of the global ``np.random`` is switched off), so
the same generator gives the same run. When pycma's own termination test fires (``tolx``,
``conditioncov``, ...), the later generations evaluate nothing and report a zero spread: the
shared convergence test (:func:`planner.optimizers.loop.has_converged`) then ends the run
``"converged"`` after ``convergence_patience`` generations.

pycma is imported when a run starts, not with :mod:`planner.optimizers`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.checks import check_convergence_fields, check_count, check_real, evaluate
from planner.optimizers.kernels import swarm_spread
from planner.optimizers.registry import register_optimizer
from planner.optimizers.result import Snapshot

#: Why pycma's own test may end the strategy early (the budget is the generation loop's).
_IGNORED_STOPS = ("maxiter", "maxfevals")


@dataclass(frozen=True)
class CMAESParams:
    """Parameters of CMA-ES.

    Attributes
    ----------
    population : int
        Points per generation, ``lambda`` (40, like every swarm of the paper; pycma's default
        ``4 + 3 ln D`` is 11 for D = 12, too few for the planner's multimodal F).
    sigma0 : float
        Initial step size [box widths] (0.3: the distribution starts covering most of the box).
    generations : int
        Maximum number of generations (245: 40 + 245 * 40 = 9840 evaluations, the budget of
        the standard PSO and about the multi-swarm PSO's 9800).
    convergence_patience : int or None
        Generations over which the best value must stagnate for status ``"converged"``
        (10); ``None`` disables the convergence test.
    convergence_ftol : float
        Largest improvement of the best value over that window still counted as
        stagnation [objective units] (1e-12).
    convergence_xtol : float
        Largest spread of the population counted as collapsed [box widths] (1e-6).
    polish_evaluations : int
        Budget of the final L-BFGS-B polish of the best point, in objective evaluations
        (2000); 0 disables it (see :mod:`planner.optimizers.polish`).
    """

    population: int = 40
    sigma0: float = 0.3
    generations: int = 245
    convergence_patience: int | None = 10
    convergence_ftol: float = 1e-12
    convergence_xtol: float = 1e-6
    polish_evaluations: int = 2000

    def __post_init__(self) -> None:
        check_count("population", self.population, 2)
        check_real("sigma0", self.sigma0, strict=True)
        check_count("generations", self.generations, 0)
        check_count("polish_evaluations", self.polish_evaluations, 0)
        check_convergence_fields(
            self.convergence_patience, self.convergence_ftol, self.convergence_xtol
        )


def _pycma():
    try:
        import cma
    except ImportError:  # a runtime dependency: only a broken install gets here
        raise ImportError("the optimizer 'cma' needs pycma: pip install cma") from None
    return cma


class CMAESSearch:
    """State of one CMA-ES run (internal to the optimizers): pycma's strategy and the best."""

    swarm_names = ("population",)

    def __init__(self, objective, lower, upper, rng, params: CMAESParams, x0=None):
        self.objective = objective
        self.lower, self.width = lower, upper - lower
        self.rng = rng
        self.p = params
        self.x0 = x0
        self.evaluations = 0

    def _randn(self, *shape):
        return self.rng.standard_normal(shape)

    def initialise(self) -> Snapshot:
        """Start the strategy at a uniform draw in the box; one generation.

        A start point ``x0`` replaces the first point of that generation (it is evaluated and
        told to pycma; the draws are those of a run without it, like the swarms' ``x0``).
        """
        cma = _pycma()
        start = self.rng.random(self.lower.size)
        options = {"bounds": [0.0, 1.0], "popsize": self.p.population, "randn": self._randn,
                   "seed": np.nan, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                   "maxiter": np.inf, "maxfevals": np.inf, "tolfun": 0.0, "tolfunhist": 0.0}
        self.es = cma.CMAEvolutionStrategy(start, self.p.sigma0, options)
        self.best_x, self.best_f = self.lower + start * self.width, np.inf
        self.spread = 1.0
        first = None if self.x0 is None else (self.x0 - self.lower) / self.width
        return self._generation(first)

    def step(self) -> Snapshot:
        """One generation: ask, evaluate, tell ranks; nothing once pycma has stopped."""
        if any(reason not in _IGNORED_STOPS for reason in self.es.stop()):
            self.spread = 0.0
            return self._snapshot()
        return self._generation()

    def _generation(self, first=None) -> Snapshot:
        asked = np.array(self.es.ask(), dtype=float)
        if first is not None:
            asked[0] = first
        x = self.lower + np.clip(asked, 0.0, 1.0) * self.width
        if first is not None:
            x[0] = self.x0  # exactly, not through the normalization
        f = evaluate(self.objective, x)
        self.evaluations += len(x)
        ranks = np.empty(len(x))
        ranks[np.argsort(f, kind="stable")] = np.arange(len(x))
        self.es.tell(list(asked), list(ranks))
        k = int(np.argmin(f))
        if f[k] < self.best_f:
            self.best_x, self.best_f = x[k].copy(), float(f[k])
        self.spread = swarm_spread(x, self.lower, self.lower + self.width)
        return self._snapshot()

    def _snapshot(self) -> Snapshot:
        return Snapshot(x=self.best_x.copy(), fun=self.best_f,
                        swarm_best_f=np.array([self.best_f]), spread=self.spread,
                        evaluations=self.evaluations)


register_optimizer("cma", CMAESParams, CMAESSearch,
                   "CMA-ES through pycma (covariance matrix adaptation, rank-based)")
