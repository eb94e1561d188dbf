"""Plug-ins written outside the package: a trajectory family, an optimizer and an objective term.

What a user adds in their own module, with no edit to ``planner``: each is one class or function
and one registration call. ``tests/conftest.py`` imports this module, so the toy family and the
toy optimizer are registered for the whole test session (the optimizer contract tests of
tests/test_optimizers.py run over ``random`` too); the toy term changes F, so
tests/test_plugins.py registers it only inside its own tests (:func:`register_toy_term`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizers import register_optimizer
from planner.optimizers.checks import evaluate
from planner.optimizers.result import Snapshot
from planner.paths.bernstein import piecewise_coefficients
from planner.paths.family import TrajectoryFamily, register_family
from planner.problem.objective import TERMS, Term, register_term

# tau^3 (1 - tau)^3 * 64: a bump with zero rate and acceleration at both ends, 1 at tau = 1/2.
_BUMP = np.array([0, 0, 0, 64, -192, 192, -64], dtype=float)
# 10 tau^3 - 15 tau^4 + 6 tau^5: the rest-to-rest blend from 0 to 1.
_BLEND = np.array([0, 0, 0, 10, -15, 6, 0], dtype=float)


def _derivative(poly: np.ndarray, order: int) -> np.ndarray:
    for _ in range(order):
        poly = poly[1:] * np.arange(1, poly.size)
    return poly


def _values(poly: np.ndarray, tau: np.ndarray) -> np.ndarray:
    return np.polynomial.polynomial.polyval(tau, poly)


@register_family
@dataclass(frozen=True, eq=False)
class BumpFamily(TrajectoryFamily):
    """``theta = theta_0 + (theta_d - theta_0) blend(tau) + c height bump(tau)``, one c per joint.

    Its one option, ``height`` [rad], scales the bump (a ``[trajectory] height`` config key).
    """

    kind = "bump"
    height: float = 0.5

    @property
    def dimension(self) -> int:
        return self.n_joints

    def evaluate_by_joint(self, x, t, derivatives: int = 2, theta_final=None):
        x = self.checked(x)
        tau = np.asarray(t, dtype=float).reshape(-1) / self.duration
        final = self.theta_final if theta_final is None else np.asarray(theta_final, float)
        span = np.broadcast_to(final - self.theta_initial, x.shape)
        out = []
        for k in range(derivatives + 1):
            scale = self.duration ** -k
            blend = _values(_derivative(_BLEND, k), tau) * scale
            bump = _values(_derivative(_BUMP, k), tau) * scale
            value = span[..., None] * blend + (self.height * x)[..., None] * bump
            out.append(np.ascontiguousarray(value + (self.theta_initial[:, None] if k == 0
                                                     else 0.0)))
        return tuple(out)

    def peak_derivative_bounds(self, x, theta_final=None):
        x = self.checked(x)
        final = self.theta_final if theta_final is None else np.asarray(theta_final, float)
        span = np.abs(np.broadcast_to(final - self.theta_initial, x.shape))
        bounds = []
        for k in (1, 2):  # the Bernstein hull of each polynomial bounds it on [0, 1]
            peak = [np.abs(piecewise_coefficients(_derivative(p, k)[None], 1)).max()
                    for p in (_BLEND, _BUMP)]
            bounds.append((span * peak[0] + np.abs(self.height * x) * peak[1])
                          / self.duration ** k)
        return tuple(bounds)


@dataclass(frozen=True)
class RandomSearchParams:
    """Pure random search: ``population`` uniform draws per generation."""

    generations: int = 20
    population: int = 16
    polish_evaluations: int = 2000
    convergence_patience: int | None = None
    convergence_ftol: float = 0.0
    convergence_xtol: float = 0.0


class RandomSearch:
    """The state machine of random search (one objective call per generation)."""

    swarm_names = ("random",)

    def __init__(self, objective, lower, upper, rng, params, x0=None):
        self.objective, self.lower, self.upper = objective, lower, upper
        self.rng, self.p, self.x0 = rng, params, x0
        self.evaluations = 0

    def _draw(self, first=None) -> Snapshot:
        x = self.lower + self.rng.random((self.p.population, self.lower.size)) * (
            self.upper - self.lower)
        if first is not None:
            x[0] = first
        f = evaluate(self.objective, x)
        self.evaluations += len(x)
        best = int(np.argmin(f))
        if self.evaluations == len(x) or f[best] < self.best_f:
            self.best_x, self.best_f = x[best].copy(), float(f[best])
        return Snapshot(x=self.best_x.copy(), fun=self.best_f,
                        swarm_best_f=np.array([self.best_f]), spread=1.0,
                        evaluations=self.evaluations)

    def initialise(self) -> Snapshot:
        return self._draw(self.x0)

    def step(self) -> Snapshot:
        return self._draw()


register_optimizer("random", RandomSearchParams, RandomSearch, "pure random search (a toy)")


def _joint_travel(ctx) -> np.ndarray:
    """Total joint travel |Theta_d - Theta_0| summed over joints [rad]."""
    return np.abs(ctx.theta_final - ctx.problem.task.joint_initial).sum(axis=1)


TOY_TERM = Term("travel", "K_travel", 10.0, "rad", "total joint travel", _joint_travel)


class register_toy_term:  # noqa: N801 (a context manager used like a function)
    """``with register_toy_term():`` the toy term is part of F, and removed afterwards."""

    def __enter__(self):
        register_term(TOY_TERM)
        return TOY_TERM

    def __exit__(self, *exc):
        TERMS.pop(TOY_TERM.name, None)
