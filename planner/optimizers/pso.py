"""Standard global-best particle swarm optimization (the baseline).

Kennedy & Eberhart's PSO with the inertia weight and learning factors of Clerc & Kennedy's
constriction analysis (IEEE TEC 6(1), 2002): ``w = chi = 0.7298`` and
``c1 = c2 = chi * 2.05 = 1.49618``, the "standard" setting recommended by Bratton & Kennedy
(IEEE SIS 2007). The swarm has 40 particles, like every swarm in the paper, and 245 generations,
so it spends 40 + 245 * 40 = 9840 evaluations, matching the multi-swarm PSO's 9800 at its
default budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.checks import check_convergence_fields, check_count, check_real, evaluate
from planner.optimizers.kernels import (
    clamp_velocity,
    confine_to_box,
    swarm_spread,
    velocity_update,
)
from planner.optimizers.registry import minimize, register_optimizer
from planner.optimizers.result import Callback, Objective, OptimizeResult, Snapshot


@dataclass(frozen=True)
class GlobalBestPSOParams:
    """Parameters of the standard global-best PSO.

    Attributes
    ----------
    swarm_size : int
        Number of particles ``N`` (40).
    inertia : float
        Inertia weight ``w`` (0.7298, Clerc's ``chi`` for ``phi = 4.1``).
    c1, c2 : float
        Cognitive and social learning factors (1.49618 = ``chi * 2.05``).
    generations : int
        Maximum number of generations (245: about the multi-swarm PSO's evaluation budget).
    velocity_clamp : float
        Largest velocity component, in box widths per generation (0.5). Positions are clipped
        to the box and the velocity component that hit a wall is zeroed.
    convergence_patience : int or None
        Generations over which the best value must stagnate for status ``"converged"``
        (10); ``None`` disables the convergence test.
    convergence_ftol : float
        Largest improvement of the best value over that window still counted as
        stagnation [objective units] (1e-12).
    convergence_xtol : float
        Largest spread of the personal bests counted as collapsed [box widths] (1e-6).
    polish_evaluations : int
        Budget of the final L-BFGS-B polish of the best point, in objective evaluations
        (2000); 0 disables it (see :mod:`planner.optimizers.polish`).
    """

    swarm_size: int = 40
    inertia: float = 0.7298
    c1: float = 1.49618
    c2: float = 1.49618
    generations: int = 245
    velocity_clamp: float = 0.5
    convergence_patience: int | None = 10
    convergence_ftol: float = 1e-12
    convergence_xtol: float = 1e-6
    polish_evaluations: int = 2000

    def __post_init__(self) -> None:
        check_count("swarm_size", self.swarm_size, 1)
        check_real("inertia", self.inertia)
        check_real("c1", self.c1)
        check_real("c2", self.c2)
        check_count("generations", self.generations, 0)
        check_real("velocity_clamp", self.velocity_clamp, strict=True)
        check_count("polish_evaluations", self.polish_evaluations, 0)
        check_convergence_fields(
            self.convergence_patience, self.convergence_ftol, self.convergence_xtol
        )


class GlobalBestSwarm:
    """Mutable state of one global-best swarm during a run (internal to the optimizers).

    Subclasses change whom each particle follows (:meth:`_guide`) and the velocity rule
    (:meth:`_velocity`); Simu-APSO does (:mod:`planner.optimizers.sapso`).
    """

    swarm_names = ("swarm",)

    def __init__(self, objective, lower, upper, rng, params: GlobalBestPSOParams, x0=None):
        self.objective = objective
        self.lower, self.upper = lower, upper
        self.rng = rng
        self.p = params
        self.v_max = params.velocity_clamp * (upper - lower)
        self.evaluations = 0
        self.x0 = x0

    def initialise(self) -> Snapshot:
        """Draw the swarm uniformly in the box (zero velocities) and evaluate it once.

        A start point ``x0`` replaces the first particle (after the draws: the other
        particles are those of a run without it).
        """
        n, d = self.p.swarm_size, self.lower.size
        self.x = self.lower + self.rng.random((n, d)) * (self.upper - self.lower)
        if self.x0 is not None:
            self.x[0] = self.x0
        self.v = np.zeros((n, d))
        f = evaluate(self.objective, self.x)
        self.evaluations += n
        self.pbest, self.pbest_f = self.x.copy(), f
        return self._snapshot()

    def _guide(self) -> np.ndarray:
        """The attractor of the social term: the swarm's best personal best."""
        return self.pbest[np.argmin(self.pbest_f)]

    def _velocity(self, guide: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
        p = self.p
        return velocity_update(self.v, self.x, self.pbest, guide, p.inertia, p.c1, p.c2, r1, r2)

    def step(self) -> Snapshot:
        """One generation: move every particle, evaluate the swarm, update personal bests."""
        n, d = self.x.shape
        guide = self._guide()
        r1, r2 = self.rng.random((2, n, d))
        v = clamp_velocity(self._velocity(guide, r1, r2), self.v_max)
        self.x, self.v = confine_to_box(self.x + v, v, self.lower, self.upper)
        f = evaluate(self.objective, self.x)
        self.evaluations += n
        better = f < self.pbest_f
        self.pbest[better], self.pbest_f[better] = self.x[better], f[better]
        return self._snapshot()

    def _snapshot(self) -> Snapshot:
        best = int(np.argmin(self.pbest_f))
        return Snapshot(
            x=self.pbest[best].copy(),
            fun=float(self.pbest_f[best]),
            swarm_best_f=np.array([self.pbest_f[best]]),
            spread=swarm_spread(self.pbest, self.lower, self.upper),
            evaluations=self.evaluations,
        )


def minimize_pso(
    objective: Objective,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
    params: GlobalBestPSOParams = GlobalBestPSOParams(),
    callback: Callback | None = None,
    x0: np.ndarray | None = None,
) -> OptimizeResult:
    """Minimize `objective` over a box with standard global-best PSO.

    Initialisation: positions uniform in the box (one ``rng.random((N, D))`` draw), zero
    velocities, one objective call with all ``N`` particles. Each generation draws
    ``r1, r2 = rng.random((2, N, D))``, updates ``v = w v + c1 r1 (p - x) + c2 r2 (g - x)``
    (``g`` the swarm's best personal best), clamps every component to
    ``velocity_clamp * (upper - lower)``, moves ``x += v``, clips ``x`` to the box (zeroing the
    velocity components that hit a wall) and evaluates the swarm in one call. Personal bests
    are replaced only on strict improvement.

    Parameters
    ----------
    objective : callable
        ``objective(X) -> f`` for ``X`` of shape ``(n, D)``; non-finite values count as
        ``+inf``.
    lower, upper : array_like
        Shape ``(D,)`` search box, ``lower < upper``.
    rng : numpy.random.Generator
        Source of all randomness; the result depends only on its state.
    params : GlobalBestPSOParams, optional
        Algorithm parameters.
    callback : callable, optional
        Called with a :class:`~planner.optimizers.result.GenerationInfo` after initialisation and
        every generation; returning a true value stops the run with status ``"interrupted"``.
    x0 : array_like (D,), optional
        A start point in the box, evaluated with the initial swarm (scipy's ``x0``).

    Returns
    -------
    OptimizeResult
        Best point, value, history (one column, ``"swarm"``) and stop reason.
    """
    return minimize("pso", objective, lower, upper, rng, params, callback, x0)


register_optimizer("pso", GlobalBestPSOParams, GlobalBestSwarm,
                   "global-best PSO with constriction (the baseline)")
