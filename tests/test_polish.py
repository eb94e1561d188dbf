"""Tests of the final L-BFGS-B polish (planner.optimizers.polish) and how the optimizers use it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from planner.optimizers import OPTIMIZERS, minimize
from planner.optimizers.polish import difference_steps, polish

D = 6
LOWER, UPPER = np.full(D, -2.0), np.full(D, 2.0)
CENTRE = np.linspace(-1.0, 1.5, D)
SCALES = np.logspace(0, 3, D)  # an ill-conditioned quadratic (condition number 1e3)


def quadratic(X, centre=CENTRE):
    return np.sum(SCALES * (X - centre) ** 2, axis=1)


class Recorder:
    """An objective that records every batch it is given."""

    def __init__(self, function):
        self.function, self.batches = function, []

    def __call__(self, X):
        self.batches.append(X.copy())
        return self.function(X)

    @property
    def rows(self):
        return np.vstack(self.batches)


def start():
    x0 = np.full(D, 0.3)
    return x0, float(quadratic(x0[None])[0])


def test_reaches_an_interior_minimum():
    x0, f0 = start()
    result = polish(quadratic, x0, f0, LOWER, UPPER, 2000)
    assert result.status == "converged" and result.start_fun == f0
    assert result.fun < 1e-9
    np.testing.assert_allclose(result.x, CENTRE, atol=1e-5)
    assert result.iterations > 0 and result.evaluations % (D + 1) == 0


def test_stops_on_the_box_face_when_the_minimum_is_outside():
    centre = CENTRE + np.array([0, 0, 0, 0, 0, 1.0])  # last coordinate: 2.5 > upper = 2
    objective = Recorder(lambda X: quadratic(X, centre))
    x0 = np.full(D, 0.3)
    result = polish(objective, x0, float(objective.function(x0[None])[0]), LOWER, UPPER, 2000)
    assert result.status == "converged"
    # L-BFGS-B's default stop is a relative reduction of 2.2e-9 of F (= 250 here)
    np.testing.assert_allclose(result.x[:-1], centre[:-1], atol=1e-4)
    assert result.x[-1] == UPPER[-1]
    # every evaluated point lies in the box, including the difference steps at the wall
    assert np.all(objective.rows >= LOWER) and np.all(objective.rows <= UPPER)


def test_difference_steps_point_inwards_at_the_upper_wall():
    x = np.array([-2.0, 0.0, 1.0, 2.0, 2.0 - 1e-12, 1.5])
    step = difference_steps(x, np.full(6, -2.0), np.full(6, 2.0))
    h = np.sqrt(np.finfo(float).eps) * 4.0  # the box width dominates |x| here
    np.testing.assert_allclose(step, [h, h, h, -h, -h, h])
    assert np.all(x + step <= 2.0) and np.all(x + step >= -2.0)


def test_every_call_is_one_batch_of_the_point_and_its_steps():
    objective = Recorder(quadratic)
    x0, f0 = start()
    result = polish(objective, x0, f0, LOWER, UPPER, 2000)
    assert {len(batch) for batch in objective.batches} == {D + 1}
    assert result.evaluations == len(objective.rows)
    for batch in objective.batches:
        steps = batch[1:] - batch[0]
        np.testing.assert_array_equal(steps, np.diag(np.diag(steps)))  # one axis per row


@pytest.mark.parametrize("budget", [D + 1, 3 * (D + 1) + 4, 50])
def test_the_budget_is_never_exceeded(budget):
    objective = Recorder(quadratic)
    x0, f0 = start()
    result = polish(objective, x0, f0, LOWER, UPPER, budget)
    assert result.evaluations == len(objective.rows) <= budget
    assert result.evaluations == budget // (D + 1) * (D + 1)
    assert result.status == "budget" and "budget" in result.message
    assert result.fun <= f0


def test_too_small_a_budget_or_an_infinite_start_skips():
    x0, f0 = start()
    objective = Recorder(quadratic)
    for budget, value in ((D, f0), (2000, np.inf)):
        result = polish(objective, x0, value, LOWER, UPPER, budget)
        assert result.status == "skipped" and result.evaluations == 0
        np.testing.assert_array_equal(result.x, x0)
        assert result.fun == value
    assert objective.batches == []
    with pytest.raises(ValueError, match="max_evaluations"):
        polish(quadratic, x0, f0, LOWER, UPPER, -1)


def test_never_worse_and_stops_at_a_non_finite_value():
    # F is undefined (nan) beyond x_0 > 0.5: the polish must stop there, keeping its best point.
    def objective(X):
        f = quadratic(X, np.full(D, 1.0))
        return np.where(X[:, 0] > 0.5, np.nan, f)

    x0 = np.full(D, 0.3)
    f0 = float(quadratic(x0[None], np.full(D, 1.0))[0])
    result = polish(objective, x0, f0, LOWER, UPPER, 2000)
    assert result.status == "non_finite"
    assert np.isfinite(result.fun) and result.fun <= f0
    assert result.fun == objective(result.x[None])[0]
    assert result.x[0] <= 0.5


def test_is_deterministic():
    x0, f0 = start()
    a = polish(quadratic, x0, f0, LOWER, UPPER, 2000)
    b = polish(quadratic, x0, f0, LOWER, UPPER, 2000)
    np.testing.assert_array_equal(a.x, b.x)
    assert (a.fun, a.evaluations, a.iterations) == (b.fun, b.evaluations, b.iterations)


def test_keyboard_interrupt_keeps_the_best_point_so_far():
    calls = []

    def objective(X):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(quadratic(X))
        return calls[-1]

    x0, f0 = start()
    result = polish(objective, x0, f0, LOWER, UPPER, 2000)
    assert result.status == "interrupted" and result.evaluations == 3 * (D + 1)
    assert result.fun == min(f0, np.concatenate(calls).min()) < f0


# --- the optimizers end with it ----------------------------------------------------------


SMALL = {
    "mspso": dict(elite_size=6, child_size=5, child_inertia=(0.2, 0.6, 1.0), generations=5),
    "sapso": dict(swarm_size=8, generations=5),
    "pso": dict(swarm_size=8, generations=5),
}


def small(name, **changes):
    """Small swarms of 5 generations (another optimizer: its defaults, 5 generations)."""
    return OPTIMIZERS[name].params(**{"generations": 5, "polish_evaluations": 2000,
                                      **SMALL.get(name, {}), **changes})


def run(name, objective, params, callback=None):
    return minimize(name, objective, LOWER, UPPER, np.random.default_rng(4), params, callback)


def swarm_calls(name, generations=5):
    """Objective calls of the swarm part of a run of ``small(name)``."""
    calls = []
    run(name, lambda X: calls.append(0) or quadratic(X),
        small(name, generations=generations, polish_evaluations=0))
    return len(calls)


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_optimizers_polish_their_best_point(name):
    swarm = run(name, quadratic, small(name, polish_evaluations=0))
    polished = run(name, quadratic, small(name))
    assert swarm.polish is None
    # the same swarm run (same draws), then the polish from its best point
    np.testing.assert_array_equal(polished.history, swarm.history)
    assert polished.polish.start_fun == swarm.fun > 1e-3
    assert polished.fun == polished.polish.fun < 1e-8
    np.testing.assert_array_equal(polished.x, polished.polish.x)
    assert polished.evaluations == swarm.evaluations + polished.polish.evaluations
    assert polished.status == "max_generations"


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_an_interrupted_search_is_not_polished(name):
    result = run(name, quadratic, small(name), lambda info: info.generation == 2)
    assert result.status == "interrupted" and result.polish is None


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_keyboard_interrupt_during_the_polish(name):
    swarm = swarm_calls(name)
    calls = []

    def objective(X):
        if len(calls) == swarm + 2:
            raise KeyboardInterrupt
        calls.append(len(X))
        return quadratic(X)

    result = run(name, objective, small(name))
    assert result.status == "interrupted" and "polish" in result.message
    assert result.polish.status == "interrupted" and result.polish.evaluations == 2 * (D + 1)
    assert result.evaluations == sum(calls)
    assert result.fun < result.history[-1].min()


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_polish_budget_is_validated(name):
    # by the parameters themselves, or at the latest by the entry point, before any evaluation
    calls = []
    with pytest.raises(ValueError, match="polish_evaluations"):
        params = dataclasses.replace(small(name), polish_evaluations=-5)
        minimize(name, lambda X: calls.append(X) or quadratic(X), LOWER, UPPER,
                 np.random.default_rng(0), params)
    assert calls == []


@pytest.mark.parametrize("name", OPTIMIZERS)
def test_a_polish_objective_is_what_the_polish_minimizes(name):
    # the swarm ranks on a biased copy (as the paper case ranks on a coarser rollout); the
    # polish must re-score the swarm's best on the accurate function and minimize that one
    def biased(X):
        return quadratic(X) + 0.05 * np.sin(7.0 * X).sum(axis=1) + 0.3

    swarm = run(name, biased, small(name, polish_evaluations=0))
    accurate = Recorder(quadratic)
    result = minimize(name, biased, LOWER, UPPER, np.random.default_rng(4),
                      small(name, polish_evaluations=400), polish_objective=accurate)
    np.testing.assert_array_equal(accurate.batches[0], swarm.x[None])  # re-scored first
    assert result.polish.start_fun == quadratic(swarm.x[None])[0] != swarm.fun
    assert result.fun == quadratic(result.x[None])[0] <= result.polish.start_fun
    assert result.polish.evaluations == len(accurate.rows) <= 400 + 1  # + the re-scoring
    assert result.evaluations == swarm.evaluations + result.polish.evaluations
    assert result.fun < quadratic(swarm.x[None])[0] - 1.0  # and it did polish


def test_keyboard_interrupt_while_rescoring_keeps_the_swarm_result():
    def interrupted(X):
        raise KeyboardInterrupt

    swarm = run("pso", quadratic, small("pso", polish_evaluations=0))
    result = minimize("pso", quadratic, LOWER, UPPER, np.random.default_rng(4),
                      small("pso", polish_evaluations=400), polish_objective=interrupted)
    assert result.status == "interrupted" and result.polish is None
    np.testing.assert_array_equal(result.x, swarm.x)
    assert result.fun == swarm.fun and result.evaluations == swarm.evaluations
