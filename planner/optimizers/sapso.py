"""Simulated-annealing PSO ("Simu-APSO"), the paper's comparison method (section 6.3).

The paper gives only the parameters ``[N c1 c2 lambda M D] = [40 2.05 2.05 0.5 100 12]``
eq. (6.10), neither the algorithm nor a reference. We use the formulation that circulates with
exactly these parameters: a widely copied MATLAB SA-PSO program from Chinese textbooks on
intelligent optimization (recalled, not checked against a printed source), with
``T = -f(p_g) / log(0.2)``, ``lambda = 0.5``, ``c1 = c2 = 2.05`` and a constriction factor:

* constriction update ``v = chi (v + c1 r1 (p_i - x) + c2 r2 (p_g' - x))`` with
  ``chi = 2 / (phi - 2 + sqrt(phi^2 - 4 phi))``, ``phi = c1 + c2 = 4.1`` (``chi = 0.7298``);
* the social guide ``p_g'`` is drawn, for every particle and every generation, by roulette
  among all personal bests with Boltzmann weights ``exp(-(f(p_j) - f_best) / T)``, so that a
  worse personal best can lead a particle, with a probability that shrinks as ``T`` cools;
* initial temperature ``T0 = |f_best| / ln 5`` (a personal best twice as bad as the best then
  has a fifth of the best's weight), or ``T0 = 1`` if ``f_best`` is 0 or not finite; after
  every generation ``T <- lambda T``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.checks import check_convergence_fields, check_count, check_real
from planner.optimizers.kernels import constriction_factor, velocity_update
from planner.optimizers.pso import GlobalBestSwarm
from planner.optimizers.registry import minimize, register_optimizer
from planner.optimizers.result import Callback, Objective, OptimizeResult, Snapshot


@dataclass(frozen=True)
class SimulatedAnnealingPSOParams:
    """Parameters of the simulated-annealing PSO; defaults from the paper's eq. (6.10).

    Attributes
    ----------
    swarm_size : int
        Number of particles ``N`` (40).
    c1, c2 : float
        Learning factors (2.05 each); the constriction factor is computed from ``c1 + c2``.
    annealing : float
        Cooling factor ``lambda`` in ``T <- lambda T`` per generation, in ``(0, 1]`` (0.5).
    generations : int
        Maximum number of generations ``M`` (100).
    initial_temperature : float or None
        ``T0`` [objective units]; ``None`` (default) uses ``|f_best| / ln 5`` after
        initialisation (1.0 if that is 0 or not finite).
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
    c1: float = 2.05
    c2: float = 2.05
    annealing: float = 0.5
    generations: int = 100
    initial_temperature: float | None = None
    velocity_clamp: float = 0.5
    convergence_patience: int | None = 10
    convergence_ftol: float = 1e-12
    convergence_xtol: float = 1e-6
    polish_evaluations: int = 2000

    def __post_init__(self) -> None:
        check_count("swarm_size", self.swarm_size, 1)
        check_real("c1", self.c1)
        check_real("c2", self.c2)
        check_real("annealing", self.annealing, strict=True)
        if self.annealing > 1.0:
            raise ValueError(f"annealing must be in (0, 1], got {self.annealing!r}")
        check_count("generations", self.generations, 0)
        if self.initial_temperature is not None:
            check_real("initial_temperature", self.initial_temperature, strict=True)
        check_real("velocity_clamp", self.velocity_clamp, strict=True)
        check_count("polish_evaluations", self.polish_evaluations, 0)
        check_convergence_fields(
            self.convergence_patience, self.convergence_ftol, self.convergence_xtol
        )


def initial_temperature(best_f: float) -> float:
    """Default starting temperature ``|f_best| / ln 5`` (1.0 if ``f_best`` is 0 or infinite).

    Parameters
    ----------
    best_f : float
        Best objective value after initialisation.

    Returns
    -------
    float
        ``T0 > 0``.
    """
    t0 = abs(best_f) / np.log(5.0)
    return float(t0) if np.isfinite(t0) and t0 > 0.0 else 1.0


def boltzmann_roulette(
    personal_best_f: np.ndarray, temperature: float, u: np.ndarray
) -> np.ndarray:
    """Pick one personal best per particle with probability ``~ exp(-(f_j - f_best) / T)``.

    Parameters
    ----------
    personal_best_f : numpy.ndarray
        Shape ``(N,)`` personal-best values (``inf`` allowed: weight 0).
    temperature : float
        ``T > 0``; very small values make the roulette pick the best (ties: all of them).
    u : numpy.ndarray
        Shape ``(n,)`` uniform ``[0, 1)`` draws, one per pick.

    Returns
    -------
    numpy.ndarray
        Shape ``(n,)`` integer indices into `personal_best_f`. If no value is finite every
        personal best is equally likely.
    """
    finite = np.isfinite(personal_best_f)
    if not finite.any():
        weights = np.ones_like(personal_best_f)
    else:
        excess = personal_best_f - personal_best_f[finite].min()
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            weights = np.where(finite, np.exp(-excess / max(temperature, np.finfo(float).tiny)), 0)
    cumulative = np.cumsum(weights)
    picks = np.searchsorted(cumulative, u * cumulative[-1], side="right")
    return np.minimum(picks, personal_best_f.size - 1)


class _AnnealingSwarm(GlobalBestSwarm):
    """Mutable state of the simulated-annealing swarm during a run (private)."""

    def __init__(self, objective, lower, upper, rng, params: SimulatedAnnealingPSOParams,
                 x0=None):
        super().__init__(objective, lower, upper, rng, params, x0)
        self.chi = constriction_factor(params.c1 + params.c2)

    def initialise(self) -> Snapshot:
        snapshot = super().initialise()
        t0 = self.p.initial_temperature
        self.temperature = initial_temperature(self.pbest_f.min()) if t0 is None else t0
        return snapshot

    def _guide(self) -> np.ndarray:
        u = self.rng.random(self.x.shape[0])
        return self.pbest[boltzmann_roulette(self.pbest_f, self.temperature, u)]

    def _velocity(self, guide: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
        chi, c1, c2 = self.chi, self.p.c1, self.p.c2
        return velocity_update(self.v, self.x, self.pbest, guide, chi, chi * c1, chi * c2, r1, r2)

    def step(self) -> Snapshot:
        snapshot = super().step()
        self.temperature *= self.p.annealing
        return snapshot


def minimize_sapso(
    objective: Objective,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
    params: SimulatedAnnealingPSOParams = SimulatedAnnealingPSOParams(),
    callback: Callback | None = None,
    x0: np.ndarray | None = None,
) -> OptimizeResult:
    """Minimize `objective` over a box with simulated-annealing PSO.

    Initialisation: positions uniform in the box (one ``rng.random((N, D))`` draw), zero
    velocities, one objective call. Each generation draws ``u = rng.random(N)`` (roulette) and
    ``r1, r2 = rng.random((2, N, D))``, picks each particle's guide by
    :func:`boltzmann_roulette` at the current temperature, applies the constriction update,
    clamps every velocity component to ``velocity_clamp * (upper - lower)``, moves, clips to the
    box (zeroing the velocity components that hit a wall), evaluates the swarm in one call,
    updates personal bests on strict improvement and cools ``T <- lambda T``.

    Parameters
    ----------
    objective : callable
        ``objective(X) -> f`` for ``X`` of shape ``(n, D)``; non-finite values count as
        ``+inf``.
    lower, upper : array_like
        Shape ``(D,)`` search box, ``lower < upper``.
    rng : numpy.random.Generator
        Source of all randomness; the result depends only on its state.
    params : SimulatedAnnealingPSOParams, optional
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
    return minimize("sapso", objective, lower, upper, rng, params, callback, x0)


register_optimizer("sapso", SimulatedAnnealingPSOParams, _AnnealingSwarm,
                   "Simu-APSO: simulated-annealing PSO (the paper's comparison, eq. (6.3))")
