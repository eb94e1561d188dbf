"""Tests of the swarm optimizers on known-answer functions and of their building blocks."""

from __future__ import annotations

import ast
import dataclasses
import functools
import pathlib

import numpy as np
import pytest

from planner.optimizers import (
    OPTIMIZERS,
    GenerationInfo,
    GlobalBestPSOParams,
    MultiSwarmPSOParams,
    OptimizeResult,
    SimulatedAnnealingPSOParams,
    functions,
    minimize,
    minimize_mspso,
    minimize_pso,
    minimize_sapso,
    with_generations,
)
from planner.optimizers import mspso as mspso_module
from planner.optimizers.functions import (
    ROSENBROCK_LOCAL_MINIMUM_12D,
    rosenbrock,
    rosenbrock_gradient,
)
from planner.optimizers.kernels import confine_to_box, constriction_factor, swarm_spread
from planner.optimizers.loop import has_converged
from planner.optimizers.mspso import (
    child_velocity_limit,
    child_velocity_update,
    initial_elite,
    mutation,
    replace_worst,
)
from planner.optimizers.sapso import boltzmann_roulette, initial_temperature

D = 12
SHIFT = np.linspace(-2.0, 3.0, D)  # known minimiser of the shifted sphere and Rastrigin
#: The shipped optimizers, whose tuning tests keep their own tolerances.
TUNED = ("mspso", "sapso", "pso")
#: Every registered optimizer (the toy one of tests/plugins.py too): the contract tests.
NAMES = tuple(OPTIMIZERS)


sphere = functools.partial(functions.sphere, shift=SHIFT)
rastrigin = functools.partial(functions.rastrigin, shift=SHIFT)


SPHERE_BOX = (np.full(D, -5.12), np.full(D, 5.12))
ROSENBROCK_BOX = (np.full(D, -2.048), np.full(D, 2.048))
RASTRIGIN_BOX = SPHERE_BOX


def run(name, objective, box, seed, params=None, callback=None):
    return minimize(name, objective, *box, np.random.default_rng(seed), params, callback)


SMALL = {
    "mspso": MultiSwarmPSOParams(
        elite_size=6, child_size=5, child_inertia=(0.2, 0.6, 1.0), generations=6
    ),
    "sapso": SimulatedAnnealingPSOParams(swarm_size=8, generations=6),
    "pso": GlobalBestPSOParams(swarm_size=8, generations=6),
}


def small_params(name, **changes):
    """Small swarms and budgets for the behavioural tests (any other optimizer: 6 generations)."""
    base = SMALL.get(name) or with_generations(OPTIMIZERS[name].params(), 6)
    return dataclasses.replace(base, **changes)


def calls_per_generation(name):
    """Objective calls per generation, counted on a 1-generation run."""
    calls = []

    def objective(X):
        calls.append(len(X))
        return sphere(X)

    run(name, objective, SPHERE_BOX, 0, small_params(name, generations=0, polish_evaluations=0))
    initial = len(calls)
    run(name, objective, SPHERE_BOX, 0, small_params(name, generations=1, polish_evaluations=0))
    return len(calls) - 2 * initial


# --- known-answer problems at the default (paper) budgets -----------------------------------

# Honest tolerances, measured over 20 seeds (docs/paper-notes-optimizers.md). With the final
# polish (the default) every optimizer ends at the sphere's minimum to about 1e-13 (worst seed
# 1.6e-13 / 7.0e-14 / 6.8e-11). The swarms alone (polish_evaluations=0): worst seed mspso 1.9e-7,
# sapso 1.0e-3, pso 6.1e-10.
SWARM_SPHERE_TOLERANCE = {"mspso": 1e-6, "sapso": 1e-2, "pso": 1e-8}


def swarm_only(name, **changes):
    """The default parameters without the final polish: the paper's methods alone."""
    return dataclasses.replace(OPTIMIZERS[name].params(), polish_evaluations=0, **changes)


@pytest.mark.parametrize("name", TUNED)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sphere_reaches_minimum(name, seed):
    result = run(name, sphere, SPHERE_BOX, seed)
    assert result.fun < 1e-9
    assert np.max(np.abs(result.x - SHIFT)) < 1e-4
    assert result.status == "max_generations" and result.polish.status == "converged"


@pytest.mark.parametrize("name", TUNED)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sphere_swarm_alone_gets_close(name, seed):
    result = run(name, sphere, SPHERE_BOX, seed, swarm_only(name))
    assert result.polish is None
    assert result.fun < SWARM_SPHERE_TOLERANCE[name]
    assert np.max(np.abs(result.x - SHIFT)) < np.sqrt(SWARM_SPHERE_TOLERANCE[name])


# 12-D Rosenbrock has two minima: the global one at x = 1 (f = 0) and a local one near
# x_1 = -0.993 (f = 3.98662). Measured over seeds 0-19 with the default budgets, the global
# minimum is reached on 19 (mspso), 15 (sapso, which has 4,000 evaluations) and 17 (pso) seeds;
# every other seed ends at the local minimum, where the whole swarm had gathered before the
# polish. Seeds 0-9 reach the global minimum on 10 / 6 / 8 of them (deterministic).
ROSENBROCK_GLOBAL_OF_TEN = {"mspso": 10, "sapso": 6, "pso": 8}


@pytest.mark.parametrize("name", TUNED)
def test_rosenbrock_reaches_the_minimum(name):
    reached = 0
    for seed in range(10):
        result = run(name, rosenbrock, ROSENBROCK_BOX, seed)
        assert result.polish.status == "converged"
        assert np.linalg.norm(rosenbrock_gradient(result.x)) < 1e-2  # a minimum, not a valley
        if result.fun < 1e-8:
            np.testing.assert_allclose(result.x, 1.0, atol=1e-3)
            reached += 1
        else:
            assert abs(result.fun - ROSENBROCK_LOCAL_MINIMUM_12D) < 1e-5
            assert abs(result.x[0] + 0.993) < 1e-2
    assert reached >= ROSENBROCK_GLOBAL_OF_TEN[name]


@pytest.mark.parametrize("name", TUNED)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rosenbrock_swarm_alone_reaches_the_valley(name, seed):
    # The swarms alone do not reach f = 0 within their default budgets (20-seed range
    # 3.4 .. 11.6); they end in the curved valley, far below random search (median 342).
    result = run(name, rosenbrock, ROSENBROCK_BOX, seed, swarm_only(name))
    assert 1.0 < result.fun < 15.0
    assert result.fun < result.history[0].min() / 20.0


@pytest.mark.parametrize("name", TUNED)
def test_rastrigin_beats_random_search(name):
    lower, upper = RASTRIGIN_BOX
    values = []
    for seed in range(3):
        result = run(name, rastrigin, RASTRIGIN_BOX, seed)
        rng = np.random.default_rng(100 + seed)
        random_best = rastrigin(lower + rng.random((result.evaluations, D)) * (upper - lower))
        assert result.fun < 60.0
        assert result.fun < random_best.min() / 1.3
        values.append(result.fun)
    assert np.median(values) < 30.0


def test_default_budgets():
    assert MultiSwarmPSOParams().evaluations_per_generation == 240
    results = {name: run(name, sphere, SPHERE_BOX, 0) for name in TUNED}
    assert {n: r.generations for n, r in results.items()} == {
        "mspso": 40,
        "sapso": 100,
        "pso": 245,
    }
    assert {n: r.evaluations - r.polish.evaluations for n, r in results.items()} == {
        "mspso": 200 + 40 * 240,
        "sapso": 40 + 100 * 40,
        "pso": 40 + 245 * 40,
    }
    for r in results.values():
        assert 0 < r.polish.evaluations <= 2000 and r.polish.evaluations % (D + 1) == 0
    assert results["mspso"].swarm_names == (
        "elite",
        "child1",
        "child2",
        "child3",
        "child4",
        "child5",
    )
    assert results["mspso"].history.shape == (41, 6)
    assert results["pso"].swarm_names == ("swarm",)


def test_with_generations_sets_the_budget():
    for name, spec in OPTIMIZERS.items():
        params_class = spec.params
        params = with_generations(params_class(), 3)
        assert params.generations == 3 and isinstance(params, params_class)
        result = run(name, sphere, SPHERE_BOX, 0, params)
        assert result.generations == 3 and result.history.shape[0] == 4
    with pytest.raises(ValueError, match="generations"):
        with_generations(GlobalBestPSOParams(), -1)


def test_zero_generations_only_initialises():
    result = minimize_mspso(
        sphere, *SPHERE_BOX, np.random.default_rng(0), with_generations(swarm_only("mspso"), 0)
    )
    assert result.generations == 0 and result.evaluations == 200
    assert result.history.shape == (1, 6) and result.status == "max_generations"


# --- multi-swarm structure -----------------------------------------------------------------


def test_initial_elite_is_best_child_particles():
    f = np.array([5.0, 1.0, 4.0, 0.5, 3.0, 1.0])
    assert initial_elite(f, 3).tolist() == [3, 1, 5]


def test_elite_initialised_from_best_children_in_a_run():
    params = MultiSwarmPSOParams(
        elite_size=4,
        child_size=5,
        child_inertia=(0.3, 0.7),
        c1=0.0,
        c2=0.0,
        c3=0.0,
        mutation_sigma=0.0,
        generations=1,
        polish_evaluations=0,
    )
    calls = []

    def objective(X):
        calls.append(X.copy())
        # After initialisation everything is infeasible, so no child replaces an elite member.
        return sphere(X) if len(calls) == 1 else np.full(len(X), np.nan)

    result = minimize_mspso(objective, *SPHERE_BOX, np.random.default_rng(3), params)
    init, _, elite = calls
    best4 = init[np.argsort(sphere(init))[:4]]
    # With zero learning factors and zero jitter the elite does not move in generation 1:
    # the elite call shows exactly the initial elite.
    np.testing.assert_array_equal(elite, best4)
    f0 = sphere(init).reshape(2, 5)
    np.testing.assert_array_equal(result.history[0], [f0.min(), f0[0].min(), f0[1].min()])


def test_replace_worst_pairs_best_candidates_with_worst_elites():
    elite_f = np.array([1.0, 9.0, 3.0, 7.0])
    candidate_f = np.array([8.0, 2.0, 10.0])
    replaced, submitted = replace_worst(elite_f, candidate_f)
    # best candidate 2.0 replaces the worst elite 9.0; 8.0 does not beat 7.0.
    assert replaced.tolist() == [1] and submitted.tolist() == [1]
    replaced, submitted = replace_worst(elite_f, np.array([0.5, 0.1, 0.2]))
    assert replaced.tolist() == [1, 3, 2] and submitted.tolist() == [1, 2, 0]
    replaced, _ = replace_worst(elite_f, np.array([np.inf, 20.0]))
    assert replaced.size == 0


def test_replace_worst_equals_keeping_best_of_union():
    rng = np.random.default_rng(7)
    for _ in range(50):
        elite_f, candidate_f = rng.random(6), rng.random(4)
        replaced, submitted = replace_worst(elite_f, candidate_f)
        new = elite_f.copy()
        new[replaced] = candidate_f[submitted]
        np.testing.assert_array_equal(
            np.sort(new), np.sort(np.concatenate([elite_f, candidate_f]))[:6]
        )


def test_child_bests_replace_worst_elites_in_a_run():
    params = small_params("mspso", generations=1)
    calls = []

    def objective(X):
        calls.append(X.copy())
        return sphere(X)

    result = minimize_mspso(objective, *SPHERE_BOX, np.random.default_rng(5), params)
    init_f, children_f = sphere(calls[0]), sphere(calls[1]).reshape(3, 5)
    elite_f = np.sort(init_f)[:6]
    candidates = children_f.min(axis=1)
    replaced, submitted = replace_worst(elite_f, candidates)
    expected = elite_f.copy()
    expected[replaced] = candidates[submitted]
    expected = np.minimum(expected.min(), sphere(calls[2]).min())
    assert result.history[1, 0] == expected
    assert replaced.size > 0  # the test exercises an actual replacement


def test_child_velocity_update_uses_each_swarms_inertia():
    rng = np.random.default_rng(0)
    v, x, p = rng.normal(size=(3, 3, 4, 2))
    g, e = rng.normal(size=(3, 2)), rng.normal(size=2)
    omega = np.array([0.2, 0.6, 1.0])
    r = np.zeros((3, 3, 4, 2))
    new = child_velocity_update(v, x, p, g, e, omega, 2.05, 2.05, 2.0, r)
    for j in range(3):
        np.testing.assert_allclose(new[j], omega[j] * v[j])
    r = rng.random((3, 3, 4, 2))
    new = child_velocity_update(v, x, p, g, e, omega, 2.05, 2.05, 2.0, r)
    expected = (
        omega[:, None, None] * v
        + 2.05 * r[0] * (p - x)
        + 2.05 * r[1] * (g[:, None] - x)
        + 2.0 * r[2] * (e - x)
    )
    np.testing.assert_allclose(new, expected)


def test_children_follow_eq_5_1_with_own_inertia_in_a_run():
    """Rebuild generations 1 and 2 of the children from the documented random-draw order."""
    ns, n, ne, d = 3, 4, 3, 2
    omega = np.array([0.1, 0.5, 0.9])
    c1, c2, c3 = 0.3, 0.4, 0.5
    params = MultiSwarmPSOParams(
        elite_size=ne,
        child_size=n,
        child_inertia=tuple(omega),
        c1=c1,
        c2=c2,
        c3=c3,
        velocity_clamp=1e6,
        child_clamp_elite_fraction=None,
        generations=2,
    )
    lower, upper = np.full(d, -1.0), np.full(d, 1.0)
    calls = []

    def f(X):
        return np.sum(X**2, axis=1)

    def objective(X):
        calls.append(X.copy())
        return f(X)

    minimize_mspso(objective, lower, upper, np.random.default_rng(11), params)
    mirror = np.random.default_rng(11)
    x0 = lower + mirror.random((ns, n, d)) * (upper - lower)
    np.testing.assert_array_equal(calls[0].reshape(ns, n, d), x0)
    f0 = f(x0.reshape(-1, d)).reshape(ns, n)
    g0 = x0[np.arange(ns), f0.argmin(axis=1)]
    e0 = x0.reshape(-1, d)[f0.argmin()]
    r = mirror.random((3, ns, n, d))
    v1 = c2 * r[1] * (g0[:, None] - x0) + c3 * r[2] * (e0 - x0)  # p0 = x0, v0 = 0
    x1 = np.clip(x0 + v1, lower, upper)
    v1 = np.where(x1 != x0 + v1, 0.0, v1)
    np.testing.assert_allclose(calls[1].reshape(ns, n, d), x1, rtol=0, atol=1e-15)

    mirror.random((2, ne, d)), mirror.random((ne, d)), mirror.standard_normal((ne, d))
    f1 = f(x1.reshape(-1, d)).reshape(ns, n)
    p1 = np.where((f1 < f0)[..., None], x1, x0)
    pf1 = np.minimum(f1, f0)
    g1 = p1[np.arange(ns), pf1.argmin(axis=1)]
    seen = np.concatenate([x0.reshape(-1, d), x1.reshape(-1, d), calls[2]])
    e1 = seen[f(seen).argmin()]  # the elite best is the best point seen so far
    r = mirror.random((3, ns, n, d))
    v2 = (
        omega[:, None, None] * v1
        + c1 * r[0] * (p1 - x1)
        + c2 * r[1] * (g1[:, None] - x1)
        + c3 * r[2] * (e1 - x1)
    )
    x2 = np.clip(x1 + v2, lower, upper)
    np.testing.assert_allclose(calls[3].reshape(ns, n, d), x2, rtol=0, atol=1e-14)
    # The same rebuild with the inertia weights in another order does not match.
    v2_swapped = v2 + (omega[::-1] - omega)[:, None, None] * v1
    assert not np.allclose(np.clip(x1 + v2_swapped, lower, upper), x2, atol=1e-9)


def test_child_velocity_limit_follows_the_elite_extent():
    elite = np.array([[0.0, 0.0], [0.5, 0.01], [1.0, 0.0]])
    width = np.array([10.0, 10.0])
    limit = child_velocity_limit(elite, width, 0.2, 0.5)
    np.testing.assert_allclose(limit, [0.5, 0.005])
    np.testing.assert_allclose(child_velocity_limit(elite * 100, width, 0.2, 0.5), [2.0, 0.5])
    np.testing.assert_allclose(child_velocity_limit(elite, width, 0.2, None), [2.0, 2.0])
    collapsed = child_velocity_limit(np.zeros((3, 2)), width, 0.2, 0.5)
    assert np.all(collapsed > 0) and np.all(collapsed < 1e-6)


def test_mutation_reading_of_eq_5_3():
    rng = np.random.default_rng(0)
    u, z = rng.random((4, 3)), rng.standard_normal((4, 3))
    width = np.array([1.0, 2.0, 4.0])
    f_now = np.array([1.0, 1.0, np.inf, 2.0])
    f_prev = np.array([1.0 + 1e-9, 1.5, np.inf, np.nan])
    delta = mutation(f_now, f_prev, 1e-8, u, z, 0.05, 1e-3, width)
    # stagnating (|df| <= eps, or equal infinities): uniform kick U(-delta, delta) box widths
    for i in (0, 2):
        np.testing.assert_allclose(delta[i], (2 * u[i] - 1) * 0.05 * width)
        assert np.all(np.abs(delta[i]) <= 0.05 * width)
    # moving, or no previous value: Gaussian jitter N(0, sigma) box widths
    for i in (1, 3):
        np.testing.assert_allclose(delta[i], z[i] * 1e-3 * width)


def test_mutation_applied_to_elite_in_a_run():
    """Constant objective, zero learning factors: the elite moves by the mutation only."""
    ne, d = 3, 2
    sigma, delta = 1e-3, 0.05
    params = MultiSwarmPSOParams(
        elite_size=ne,
        child_size=2,
        child_inertia=(0.5, 0.5),
        c1=0.0,
        c2=0.0,
        c3=0.0,
        mutation=delta,
        mutation_sigma=sigma,
        generations=2,
    )
    lower, upper = np.zeros(d), np.full(d, 10.0)
    calls = []

    def objective(X):
        calls.append(X.copy())
        return np.ones(len(X))

    minimize_mspso(objective, lower, upper, np.random.default_rng(2), params)
    mirror = np.random.default_rng(2)
    mirror.random((2, 2, d))
    draws = []
    for _ in range(2):
        mirror.random((3, 2, 2, d)), mirror.random((2, ne, d))
        draws.append((mirror.random((ne, d)), mirror.standard_normal((ne, d))))
    a0 = calls[0][:ne]  # all values equal: the first ne child particles form the elite
    (_, z1), (u2, _) = draws
    a1 = np.clip(a0 + z1 * sigma * 10.0, lower, upper)  # generation 1: no previous value
    a2 = np.clip(a1 + (2 * u2 - 1) * delta * 10.0, lower, upper)  # f unchanged: kick
    np.testing.assert_allclose(calls[2], a1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(calls[4], a2, rtol=0, atol=1e-12)
    assert np.max(np.abs(calls[4] - calls[2])) > 10 * np.max(np.abs(calls[2] - a0))


# --- other building blocks -----------------------------------------------------------------


def test_constriction_factor():
    assert constriction_factor(4.1) == pytest.approx(0.729843788)
    assert constriction_factor(4.0) == 1.0


def test_confine_to_box_zeroes_velocity_at_walls():
    x = np.array([[-0.5, 0.5, 1.5]])
    v = np.array([[-1.0, 2.0, 3.0]])
    x2, v2 = confine_to_box(x, v, np.zeros(3), np.ones(3))
    np.testing.assert_array_equal(x2, [[0.0, 0.5, 1.0]])
    np.testing.assert_array_equal(v2, [[0.0, 2.0, 0.0]])


def test_boltzmann_roulette():
    f = np.array([3.0, 1.0, 2.0, np.inf])
    u = np.random.default_rng(0).random(20000)
    assert np.all(boltzmann_roulette(f, 1e-300, u) == 1)  # cold: always the best
    counts = np.bincount(boltzmann_roulette(f, 1.0, u), minlength=4) / u.size
    expected = np.exp(-(f[:3] - 1.0))
    np.testing.assert_allclose(counts[:3], expected / expected.sum(), atol=0.015)
    assert counts[3] == 0  # infinite values are never picked
    picks = boltzmann_roulette(np.full(4, np.inf), 1.0, u)
    np.testing.assert_allclose(np.bincount(picks, minlength=4) / u.size, 0.25, atol=0.015)


def test_initial_temperature():
    assert initial_temperature(10.0) == pytest.approx(10.0 / np.log(5.0))
    assert initial_temperature(-10.0) == pytest.approx(10.0 / np.log(5.0))
    assert initial_temperature(0.0) == 1.0
    assert initial_temperature(np.inf) == 1.0


def test_has_converged():
    assert not has_converged([5.0, 4.0, 4.0, 4.0], 0.0, None, 0.0, 1.0)
    assert has_converged([5.0, 4.0, 4.0, 4.0], 0.0, 2, 0.0, 1e-6)
    assert not has_converged([5.0, 4.0, 4.0, 4.0], 0.0, 3, 0.0, 1e-6)  # improved in window
    assert not has_converged([5.0, 4.0, 4.0, 4.0], 1e-3, 2, 0.0, 1e-6)  # still spread out
    assert not has_converged([np.inf] * 5, 0.0, 2, 0.0, 1e-6)  # nothing feasible yet
    assert swarm_spread(np.array([[0.0, 1.0], [1.0, 1.5]]), np.zeros(2), np.full(2, 4.0)) == 0.25


@pytest.mark.parametrize("name", TUNED)
def test_convergence_stops_the_run(name):
    params_class = OPTIMIZERS[name].params
    result = run(name, sphere, SPHERE_BOX, 0, with_generations(params_class(), 2000))
    assert result.status == "converged" and not result.interrupted
    assert result.generations < 2000 and result.fun < 1e-10
    no_test = dataclasses.replace(params_class(), generations=60, convergence_patience=None)
    assert run(name, sphere, SPHERE_BOX, 0, no_test).generations == 60


# --- contract: determinism, non-finite values, interruption, batching ------------------------


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_result(name):
    a = run(name, rastrigin, RASTRIGIN_BOX, 42, small_params(name))
    b = run(name, rastrigin, RASTRIGIN_BOX, 42, small_params(name))
    c = run(name, rastrigin, RASTRIGIN_BOX, 43, small_params(name))
    np.testing.assert_array_equal(a.x, b.x)
    assert a.fun == b.fun
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.array_equal(a.history, c.history)


@pytest.mark.parametrize("name", NAMES)
def test_result_does_not_depend_on_how_the_objective_splits_work(name):
    def row_by_row(X):
        return np.array([rastrigin(x[None, :])[0] for x in X])

    chunker = np.random.default_rng(99)  # independent of the optimizer's generator

    def chunked(X):
        cuts = np.sort(chunker.integers(0, len(X), size=3))
        return np.concatenate([rastrigin(part) for part in np.split(X, cuts)])

    reference = run(name, rastrigin, RASTRIGIN_BOX, 5, small_params(name))
    for objective in (row_by_row, chunked):
        other = run(name, objective, RASTRIGIN_BOX, 5, small_params(name))
        np.testing.assert_array_equal(other.x, reference.x)
        np.testing.assert_array_equal(other.history, reference.history)


@pytest.mark.parametrize("name", NAMES)
def test_objective_sees_big_batches(name):
    sizes = []

    def objective(X):
        sizes.append(len(X))
        return sphere(X)

    result = run(name, objective, SPHERE_BOX, 0, with_generations(OPTIMIZERS[name].params(), 3))
    swarm_calls = 1 + 3 * calls_per_generation(name)
    if name == "mspso":
        assert sizes[:swarm_calls] == [200] + [200, 40] * 3
    elif name in TUNED:
        assert sizes[:swarm_calls] == [40] * 4
    else:  # a whole population per call, never one row at a time
        assert min(sizes[:swarm_calls]) > 1
    # then the polish: one call of D + 1 rows per gradient
    assert len(sizes) > swarm_calls and set(sizes[swarm_calls:]) == {D + 1}
    assert sum(sizes[swarm_calls:]) == result.polish.evaluations


@pytest.mark.parametrize("name", NAMES)
def test_non_finite_values_count_as_plus_infinity(name):
    centre = np.zeros(D)
    centre[0] = -1.0

    def objective(X):
        f = np.sum((X - centre) ** 2, axis=1)
        f[X[:, 0] > 0.0] = np.nan
        f[X[:, 1] > 2.0] = -np.inf  # a trap if -inf were taken at face value
        f[X[:, 2] > 2.0] = np.inf
        return f

    result = run(name, objective, SPHERE_BOX, 0)
    assert np.isfinite(result.fun) and result.fun < 1e-2
    assert result.x[0] <= 0.0 and result.x[1] <= 2.0 and result.x[2] <= 2.0
    assert np.all(np.isfinite(result.history[-1]))


@pytest.mark.parametrize("name", NAMES)
def test_objective_that_is_never_finite_does_not_stall(name):
    result = run(name, lambda X: np.full(len(X), np.nan), SPHERE_BOX, 0, small_params(name))
    assert result.status == "max_generations" and result.generations == 6
    assert result.fun == np.inf and np.all(result.history == np.inf)
    assert np.all(result.x >= SPHERE_BOX[0]) and np.all(result.x <= SPHERE_BOX[1])


@pytest.mark.parametrize("name", NAMES)
def test_positions_stay_in_the_box(name):
    lower, upper = np.full(3, -1.0), np.array([0.5, 1.0, 2.0])
    seen = []

    def objective(X):
        seen.append(X.copy())
        return np.sum((X - 5.0) ** 2, axis=1)  # minimum outside the box, at the corner

    result = run(name, objective, (lower, upper), 0, small_params(name, generations=20))
    X = np.concatenate(seen)
    assert np.all(X >= lower) and np.all(X <= upper)
    np.testing.assert_allclose(result.x, upper, atol=0.05)


@pytest.mark.parametrize("name", NAMES)
def test_callback_sees_every_generation_and_can_stop(name):
    infos = []

    def callback(info):
        infos.append(info)
        return info.generation == 3

    result = run(name, sphere, SPHERE_BOX, 0, small_params(name), callback)
    assert result.status == "interrupted" and result.interrupted
    assert result.generations == 3 and result.history.shape[0] == 4
    assert [i.generation for i in infos] == [0, 1, 2, 3]
    assert all(isinstance(i, GenerationInfo) for i in infos)
    assert infos[-1].evaluations == result.evaluations
    assert infos[-1].best_f == result.fun == result.history[-1].min()
    np.testing.assert_array_equal(infos[2].swarm_best_f, result.history[2])
    assert np.all(np.diff([i.best_f for i in infos]) <= 0)
    full = run(name, sphere, SPHERE_BOX, 0, small_params(name), lambda info: None)
    assert full.status == "max_generations" and full.generations == 6


@pytest.mark.parametrize("name", NAMES)
def test_keyboard_interrupt_in_objective_returns_best_so_far(name):
    returned = []

    def objective(X):
        if len(returned) == 4:
            raise KeyboardInterrupt
        returned.append(sphere(X))
        return returned[-1]

    result = run(name, objective, SPHERE_BOX, 0, small_params(name))
    assert result.status == "interrupted"
    # The result is the state after the last completed generation (calls that finished
    # inside the interrupted generation are not counted).
    completed = 1 + 3 // calls_per_generation(name) * calls_per_generation(name)
    assert result.generations == 3 // calls_per_generation(name)
    assert result.fun == np.concatenate(returned[:completed]).min()
    assert result.fun == sphere(result.x[None, :])[0]
    assert result.evaluations == sum(len(f) for f in returned[:completed])
    assert "KeyboardInterrupt" in result.message


@pytest.mark.parametrize("name", NAMES)
def test_keyboard_interrupt_in_callback_or_initialisation(name):
    def callback(info):
        if info.generation == 2:
            raise KeyboardInterrupt

    result = run(name, sphere, SPHERE_BOX, 0, small_params(name), callback)
    assert result.status == "interrupted" and result.generations == 2

    def objective(X):
        raise KeyboardInterrupt

    result = run(name, objective, SPHERE_BOX, 0, small_params(name))
    assert result.status == "interrupted" and result.fun == np.inf
    assert result.generations == 0 and result.evaluations == 0
    np.testing.assert_array_equal(result.x, np.zeros(D))  # centre of the box, not evaluated


def test_other_exceptions_propagate():
    def objective(X):
        raise RuntimeError("worker died")

    with pytest.raises(RuntimeError, match="worker died"):
        minimize_pso(objective, *SPHERE_BOX, np.random.default_rng(0))


# --- validation ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "lower, upper, message",
    [
        (np.zeros(3), np.ones(4), "same length"),
        (np.zeros((2, 2)), np.ones((2, 2)), "1-D"),
        (np.zeros(0), np.zeros(0), "D >= 1"),
        (np.array([0.0, 1.0]), np.array([1.0, 1.0]), r"lower must be < upper.*\[1\]"),
        (np.array([0.0, -np.inf]), np.ones(2), "finite"),
    ],
)
@pytest.mark.parametrize("name", NAMES)
def test_bad_search_box(name, lower, upper, message):
    with pytest.raises(ValueError, match=message):
        run(name, sphere, (lower, upper), 0)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: MultiSwarmPSOParams(generations=-1), "generations"),
        (lambda: MultiSwarmPSOParams(elite_size=0), "elite_size"),
        (lambda: MultiSwarmPSOParams(child_size=0), "child_size"),
        (lambda: MultiSwarmPSOParams(child_inertia=()), "child_inertia"),
        (lambda: MultiSwarmPSOParams(elite_size=201), "elite_size"),
        (lambda: MultiSwarmPSOParams(velocity_clamp=0.0), "velocity_clamp"),
        (lambda: MultiSwarmPSOParams(c3=-1.0), "c3"),
        (lambda: MultiSwarmPSOParams(mutation=np.nan), "mutation"),
        (lambda: MultiSwarmPSOParams(convergence_patience=0), "convergence_patience"),
        (lambda: GlobalBestPSOParams(swarm_size=0), "swarm_size"),
        (lambda: GlobalBestPSOParams(generations=2.5), "generations"),
        (lambda: SimulatedAnnealingPSOParams(annealing=1.5), "annealing"),
        (lambda: SimulatedAnnealingPSOParams(swarm_size=0), "swarm_size"),
        (lambda: SimulatedAnnealingPSOParams(initial_temperature=0.0), "initial_temperature"),
    ],
)
def test_bad_params(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_bad_rng_params_or_objective():
    with pytest.raises(TypeError, match="Generator"):
        minimize_pso(sphere, *SPHERE_BOX, 0)
    with pytest.raises(TypeError, match="MultiSwarmPSOParams"):
        minimize_mspso(sphere, *SPHERE_BOX, np.random.default_rng(0), GlobalBestPSOParams())
    with pytest.raises(ValueError, match=r"shape \(40,\)"):
        minimize_sapso(lambda X: np.zeros((len(X), 1)), *SPHERE_BOX, np.random.default_rng(0))


def test_result_is_a_checked_value():
    result = minimize_pso(sphere, *SPHERE_BOX, np.random.default_rng(0), small_params("pso"))
    with pytest.raises(ValueError):
        result.x[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.fun = 0.0
    with pytest.raises(ValueError, match="status"):
        dataclasses.replace(result, status="done")
    with pytest.raises(ValueError, match="history"):
        dataclasses.replace(result, generations=2)
    assert isinstance(result, OptimizeResult)


def imported_modules(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            yield node.module or ""


def test_optimizers_import_only_numpy_and_each_other():
    """The optimizers see arrays only: numpy, each other, scipy's L-BFGS-B in the polish and
    the numerical differentiation of planner.core (itself numpy only), pycma in cmaes.py, the
    entry points and the planner's error base class in the registry."""
    allowed = {"__future__", "dataclasses", "typing", "numpy"}
    extra = {"polish.py": ("scipy.optimize", "planner.core.numdiff"), "cmaes.py": ("cma",),
             "registry.py": ("importlib.metadata", "planner.core.errors")}
    for path in pathlib.Path(mspso_module.__file__).parent.glob("*.py"):
        for name in imported_modules(path):
            ok = name.split(".")[0] in allowed or name.startswith("planner.optimizers")
            ok = ok or name in extra.get(path.name, ())
            assert ok, f"{path.name} imports {name}"
    numdiff = pathlib.Path(mspso_module.__file__).parent.parent / "core" / "numdiff.py"
    assert {name.split(".")[0] for name in imported_modules(numdiff)} <= allowed


def test_mspso_alone_reaches_the_rosenbrock_minimum_with_a_larger_budget():
    """At the paper's 40 generations mspso alone stops in the valley; given 1000 it reaches
    the minimum without the polish (f = 5e-7 for this seed)."""
    params = with_generations(swarm_only("mspso"), 1000)
    result = minimize_mspso(rosenbrock, *ROSENBROCK_BOX, np.random.default_rng(0), params)
    assert result.fun < 1e-5
    np.testing.assert_allclose(result.x, 1.0, atol=1e-2)  # the last coordinates are stiff
