"""The swarm ranks on a coarser rollout; the polish, plan and report on the accurate one."""

import numpy as np

from planner.problem.problem import RANKING_STEPS
from planner.solve.parallel import ParallelObjective
from planner.solve.plan import optimize


def test_paper_reach_ranks_on_the_coarser_rollout(paper_reach_problem, rng):
    p = paper_reach_problem
    assert p.ranking_problem.discretization.steps == RANKING_STEPS < p.discretization.steps
    x = rng.uniform(-1, 1, (20, p.dimension))
    ranking, accurate = p.objective(x), p.fitness(x)
    np.testing.assert_array_equal(accurate, p.evaluate(x).fitness)
    assert np.all(ranking != accurate)  # a different rollout ...
    np.testing.assert_allclose(ranking, accurate, rtol=1e-4)  # ... far below F's resolution


def test_workers_evaluate_either_method_as_the_main_process(paper_reach_problem, rng):
    p = paper_reach_problem
    x = rng.uniform(-1, 1, (40, p.dimension))  # enough rows for both processes
    with ParallelObjective(p, 2) as pool:
        np.testing.assert_array_equal(pool(x), p.objective(x))
        np.testing.assert_array_equal(pool.method("fitness")(x), p.fitness(x))
        try:
            pool.method("no_such_method")
        except AttributeError:
            pass
        else:
            raise AssertionError("an unknown method must fail in the main process")


def test_the_paper_reach_plan_reports_the_accurate_f(paper_reach_problem):
    p = paper_reach_problem
    runs = [optimize(p, "mspso", seed=0, generations=3, workers=2,
                     polish_evaluations=budget).optimization for budget in (0, 200)]
    swarm, polished = runs
    assert swarm.fun == p.objective(np.asarray(swarm.x)[None])[0]  # the swarm's ranking F
    assert polished.polish.start_fun == p.fitness(np.asarray(swarm.x)[None])[0]
    assert polished.fun == p.fitness(np.asarray(polished.x)[None])[0]
