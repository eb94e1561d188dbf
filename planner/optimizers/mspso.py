"""Multi-swarm PSO: one elite swarm guiding several child swarms (paper section 5, Steps 1-8).

Structure (paper Fig. 1): ``nS`` child swarms of ``N_s`` particles, child swarm ``j`` with its own
inertia weight ``omega_j``, and one elite swarm of ``N_e`` particles.

Step 1-3 (initialisation, generation 0)
    Child particles uniform in the box, zero velocities, all evaluated in one call. The elite
    swarm is a copy of the best ``N_e`` child particles over all child swarms (Step 2); its best
    member is the first ``e_best`` (Step 3, "selection of elite particles"; no extra
    evaluation).
Step 4-5 (each generation, children)
    Every child particle moves with eq. (5.1),
    ``v = omega_j v + c1 r1 (p_best - a) + c2 r2 (g_best_j - a) + c3 r3 (e_best - a)``; all
    child particles of all swarms are evaluated in **one** objective call. The best particle of
    the current generation of each child swarm (position, velocity, value) then replaces the
    worst elite member -- worst by personal-best value -- provided it is better
    (:func:`replace_worst`).
Step 6 (each generation, elite)
    The elite swarm moves with eq. (5.2), ``a = a + v + delta``. Its velocity is the constriction
    PSO update ``v = chi (v + c1 r1 (p_best - a) + c2 r2 (e_best - a))`` with the learning factors
    shared with the children (section 6.2) and ``chi = 0.7298`` from ``phi = c1 + c2 = 4.1``. The
    mutagenic factor ``delta`` follows our reading of eq. (5.3) (:func:`mutation`): a particle
    whose value changed by at most ``epsilon`` since the previous generation gets a uniform kick
    ``U(-delta, delta)`` box widths, any other a small Gaussian ``N(0, sigma)`` box widths. The
    elite swarm is evaluated in one call.
Step 7-8
    ``e_best`` is re-selected; the run stops after ``M`` generations or when the convergence test
    of :func:`planner.optimizers.loop.has_converged` holds for the elite swarm.

Velocity clamping. With the paper's coefficients eq. (5.1) is unstable for every listed ``omega``:
with fixed attractors the spread of a child particle grows geometrically (by 1e20 to 1e44 over
200 iterations in a numerical check; ``c1 + c2 + c3 = 6.1`` is far outside the usual
second-order stability region, which for two terms is ``c < 24 (1 - omega^2) / (7 - 5 omega)
<= 4.03``). A child swarm clamped to a fixed fraction of the box therefore keeps oscillating at
that amplitude and stops contributing after a few generations. Each child velocity component
``d`` is clamped to ``min(velocity_clamp * width_d, child_clamp_elite_fraction * extent_d)``,
``extent_d`` being the current max - min of the elite personal bests
(:func:`child_velocity_limit`): the elite swarm sets the scale at which the children search. The
elite swarm (stable, constricted) is clamped to ``velocity_clamp * width`` only. Positions are
clipped to the box after every move and the velocity components that hit a wall are zeroed.

Random numbers are drawn in this fixed order, whatever the objective returns. Initialisation:
``rng.random((nS, N_s, D))`` (child positions). Each generation: ``rng.random((3, nS, N_s, D))``
(child ``r1, r2, r3``), ``rng.random((2, N_e, D))`` (elite ``r1, r2``), ``rng.random((N_e, D))``
(uniform kicks), ``rng.standard_normal((N_e, D))`` (Gaussian jitter).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers.checks import check_convergence_fields, check_count, check_real, evaluate
from planner.optimizers.kernels import (
    child_velocity_limit,
    child_velocity_update,
    clamp_velocity,
    confine_to_box,
    constriction_factor,
    initial_elite,
    mutation,
    replace_worst,
    swarm_spread,
    velocity_update,
)
from planner.optimizers.registry import minimize, register_optimizer
from planner.optimizers.result import Callback, Objective, OptimizeResult, Snapshot


@dataclass(frozen=True)
class MultiSwarmPSOParams:
    """Parameters of the multi-swarm PSO; defaults from the paper's section 6.2.

    Attributes
    ----------
    elite_size : int
        ``N_e``, particles in the elite swarm (40); at most ``n_child_swarms * child_size``.
    child_size : int
        ``N_s``, particles in each child swarm (40).
    child_inertia : tuple of float
        ``omega_n``, one inertia weight per child swarm, so ``nS = len(child_inertia)``
        ((0.2, 0.4, 0.6, 0.8, 1.0)).
    c1, c2 : float
        Cognitive and social learning factors (2.05 each), shared by elite and child swarms.
    c3 : float
        Elite-attraction learning factor of the child swarms (2.0).
    generations : int
        Maximum number of generations ``M`` (40).
    mutation : float
        ``delta``, half-width of the uniform kick given to stagnating elite particles
        [box widths] (0.05).
    mutation_sigma : float
        ``sigma``, standard deviation of the Gaussian jitter of the other elite particles
        [box widths] (1e-4).
    mutation_epsilon : float
        ``epsilon``, largest change of an elite particle's value between two generations that
        counts as stagnation [objective units] (1e-8).
    velocity_clamp : float
        Hard cap on every velocity component of every particle [box widths per generation]
        (0.2).
    child_clamp_elite_fraction : float or None
        Tighter cap for the child swarms: in dimension ``d`` a child particle moves at most
        this fraction of the current extent (max - min) of the elite personal bests in ``d``
        (never less than ``sqrt(machine eps)`` box widths) (0.2). ``None`` keeps only the
        box-width cap. Needed because eq. (5.1) with the paper's coefficients is unstable (see
        module docstring).
    convergence_patience : int or None
        Generations over which the elite best value must stagnate for status ``"converged"``
        (10); ``None`` disables the convergence test.
    convergence_ftol : float
        Largest improvement of the elite best over that window still counted as
        stagnation [objective units] (1e-12).
    convergence_xtol : float
        Largest spread of the elite personal bests counted as collapsed [box widths] (1e-6).
    polish_evaluations : int
        Budget of the final L-BFGS-B polish of the best point, in objective evaluations
        (2000); 0 disables it (see :mod:`planner.optimizers.polish`).
    """

    elite_size: int = 40
    child_size: int = 40
    child_inertia: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
    c1: float = 2.05
    c2: float = 2.05
    c3: float = 2.0
    generations: int = 40
    mutation: float = 0.05
    mutation_sigma: float = 1e-4
    mutation_epsilon: float = 1e-8
    velocity_clamp: float = 0.2
    child_clamp_elite_fraction: float | None = 0.2
    convergence_patience: int | None = 10
    convergence_ftol: float = 1e-12
    convergence_xtol: float = 1e-6
    polish_evaluations: int = 2000

    def __post_init__(self) -> None:
        check_count("elite_size", self.elite_size, 1)
        check_count("child_size", self.child_size, 1)
        object.__setattr__(self, "child_inertia", tuple(self.child_inertia))
        if not self.child_inertia:
            raise ValueError("child_inertia must list one inertia weight per child swarm")
        for j, omega in enumerate(self.child_inertia):
            check_real(f"child_inertia[{j}]", omega)
        if self.elite_size > self.n_child_swarms * self.child_size:
            raise ValueError(
                f"elite_size ({self.elite_size}) must be <= n_child_swarms * child_size "
                f"({self.n_child_swarms} * {self.child_size}): the elite swarm is initialised "
                "from the best child particles"
            )
        for name in ("c1", "c2", "c3", "mutation", "mutation_sigma", "mutation_epsilon"):
            check_real(name, getattr(self, name))
        check_count("generations", self.generations, 0)
        check_real("velocity_clamp", self.velocity_clamp, strict=True)
        if self.child_clamp_elite_fraction is not None:
            check_real("child_clamp_elite_fraction", self.child_clamp_elite_fraction, strict=True)
        check_count("polish_evaluations", self.polish_evaluations, 0)
        check_convergence_fields(
            self.convergence_patience, self.convergence_ftol, self.convergence_xtol
        )

    @property
    def n_child_swarms(self) -> int:
        """``nS``, the number of child swarms (one per inertia weight)."""
        return len(self.child_inertia)

    @property
    def evaluations_per_generation(self) -> int:
        """Objective evaluations per generation, ``nS * N_s + N_e`` (240 by default)."""
        return self.n_child_swarms * self.child_size + self.elite_size


def swarm_names(n_child_swarms: int) -> tuple[str, ...]:
    """Column names of the history: ``("elite", "child1", ..., "child<nS>")``.

    Returns
    -------
    tuple of str
        Names in history order.
    """
    return ("elite",) + tuple(f"child{j + 1}" for j in range(n_child_swarms))


class _MultiSwarm:
    """Mutable state of the elite and child swarms during a run (private)."""

    def __init__(self, objective, lower, upper, rng, params: MultiSwarmPSOParams, x0=None):
        self.swarm_names = swarm_names(params.n_child_swarms)
        self.x0 = x0
        self.objective = objective
        self.lower, self.upper = lower, upper
        self.rng = rng
        self.p = params
        self.width = upper - lower
        self.elite_v_max = params.velocity_clamp * self.width
        self.inertia = np.array(params.child_inertia, dtype=float)
        self.chi = constriction_factor(params.c1 + params.c2)
        self.evaluations = 0

    def initialise(self) -> Snapshot:
        ns, n, d = self.p.n_child_swarms, self.p.child_size, self.lower.size
        self.x = self.lower + self.rng.random((ns, n, d)) * self.width
        if self.x0 is not None:  # the first particle of the first child swarm
            self.x[0, 0] = self.x0
        self.v = np.zeros((ns, n, d))
        f = evaluate(self.objective, self.x.reshape(-1, d)).reshape(ns, n)
        self.evaluations += ns * n
        self.pbest, self.pbest_f = self.x.copy(), f.copy()
        self._update_swarm_bests()
        chosen = initial_elite(f.ravel(), self.p.elite_size)
        self.a = self.x.reshape(-1, d)[chosen].copy()
        self.va = self.v.reshape(-1, d)[chosen].copy()
        self.pa, self.pa_f = self.a.copy(), f.ravel()[chosen].copy()
        self.fa, self.fa_previous = self.pa_f.copy(), np.full(self.pa_f.shape, np.nan)
        return self._snapshot()

    def step(self) -> Snapshot:
        self._evolve_children()
        self._evolve_elite()
        return self._snapshot()

    def _update_swarm_bests(self) -> None:
        rows = np.arange(self.pbest.shape[0])
        best = np.argmin(self.pbest_f, axis=1)
        self.g, self.g_f = self.pbest[rows, best], self.pbest_f[rows, best]

    def _evolve_children(self) -> None:
        ns, n, d = self.x.shape
        r = self.rng.random((3, ns, n, d))
        e_best = self.pa[np.argmin(self.pa_f)]
        v = child_velocity_update(
            self.v,
            self.x,
            self.pbest,
            self.g,
            e_best,
            self.inertia,
            self.p.c1,
            self.p.c2,
            self.p.c3,
            r,
        )
        v_max = child_velocity_limit(
            self.pa, self.width, self.p.velocity_clamp, self.p.child_clamp_elite_fraction
        )
        v = clamp_velocity(v, v_max)
        self.x, self.v = confine_to_box(self.x + v, v, self.lower, self.upper)
        f = evaluate(self.objective, self.x.reshape(-1, d)).reshape(ns, n)
        self.evaluations += ns * n
        better = f < self.pbest_f
        self.pbest[better], self.pbest_f[better] = self.x[better], f[better]
        self._update_swarm_bests()
        # Step 5: each swarm submits its best particle of this generation.
        rows = np.arange(ns)
        best_now = np.argmin(f, axis=1)
        cand_x, cand_v, cand_f = self.x[rows, best_now], self.v[rows, best_now], f[rows, best_now]
        replaced, submitted = replace_worst(self.pa_f, cand_f)
        self.a[replaced], self.va[replaced] = cand_x[submitted], cand_v[submitted]
        self.pa[replaced], self.pa_f[replaced] = cand_x[submitted], cand_f[submitted]
        self.fa[replaced], self.fa_previous[replaced] = cand_f[submitted], np.nan

    def _evolve_elite(self) -> None:
        ne, d = self.a.shape
        r1, r2 = self.rng.random((2, ne, d))
        u = self.rng.random((ne, d))
        z = self.rng.standard_normal((ne, d))
        e_best = self.pa[np.argmin(self.pa_f)]
        chi, c1, c2 = self.chi, self.p.c1, self.p.c2
        v = velocity_update(self.va, self.a, self.pa, e_best, chi, chi * c1, chi * c2, r1, r2)
        v = clamp_velocity(v, self.elite_v_max)
        delta = mutation(
            self.fa,
            self.fa_previous,
            self.p.mutation_epsilon,
            u,
            z,
            self.p.mutation,
            self.p.mutation_sigma,
            self.width,
        )
        self.a, self.va = confine_to_box(self.a + v + delta, v, self.lower, self.upper)
        f = evaluate(self.objective, self.a)
        self.evaluations += ne
        self.fa_previous, self.fa = self.fa, f
        better = f < self.pa_f
        self.pa[better], self.pa_f[better] = self.a[better], f[better]

    def _snapshot(self) -> Snapshot:
        elite = int(np.argmin(self.pa_f))
        child = int(np.argmin(self.g_f))
        if self.g_f[child] < self.pa_f[elite]:
            x, fun = self.g[child], self.g_f[child]
        else:
            x, fun = self.pa[elite], self.pa_f[elite]
        return Snapshot(
            x=x.copy(),
            fun=float(fun),
            swarm_best_f=np.concatenate([[self.pa_f[elite]], self.g_f]),
            spread=swarm_spread(self.pa, self.lower, self.upper),
            evaluations=self.evaluations,
        )


def minimize_mspso(
    objective: Objective,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
    params: MultiSwarmPSOParams = MultiSwarmPSOParams(),
    callback: Callback | None = None,
    x0: np.ndarray | None = None,
) -> OptimizeResult:
    """Minimize `objective` over a box with the paper's multi-swarm PSO.

    See the module docstring for the algorithm, the order of the random draws and how the
    search box is enforced. Each generation makes exactly two objective calls: all
    ``nS * N_s`` child particles stacked (swarm after swarm), then the ``N_e`` elite particles;
    initialisation makes one call with all child particles.

    Parameters
    ----------
    objective : callable
        ``objective(X) -> f`` for ``X`` of shape ``(n, D)``; non-finite values count as
        ``+inf``.
    lower, upper : array_like
        Shape ``(D,)`` search box, ``lower < upper``.
    rng : numpy.random.Generator
        Source of all randomness; the result depends only on its state.
    params : MultiSwarmPSOParams, optional
        Algorithm parameters (paper defaults).
    callback : callable, optional
        Called with a :class:`~planner.optimizers.result.GenerationInfo` after initialisation and
        every generation; returning a true value stops the run with status ``"interrupted"``.
    x0 : array_like (D,), optional
        A start point in the box: the first particle of the first child swarm (after the
        draws, so the other particles are those of a run without it).

    Returns
    -------
    OptimizeResult
        Best point and value, history with columns ``("elite", "child1", ...)`` and the stop
        reason.
    """
    return minimize("mspso", objective, lower, upper, rng, params, callback, x0)


register_optimizer("mspso", MultiSwarmPSOParams, _MultiSwarm,
                   "the paper's multi-swarm PSO (section 5)")
