"""Solution quality at the paper's budget against standard optimizers: ``python -m bench.quality``.

On the paper's case, with the budget of the paper-settings multi-swarm PSO (9,800 evaluations of
F), over several seeds:

- our multi-swarm PSO with the paper's settings, alone (``polish_evaluations=0``) and with the
  final L-BFGS-B polish it runs by default (which spends a few hundred evaluations more);
- PySwarms' ``GlobalBestPSO``: 40 particles x 245 iterations, Clerc's constriction constants
  (``w = 0.7298``, ``c1 = c2 = 1.49618``), its default boundary handling;
- pycma's CMA-ES: default population (11), ``sigma0`` = 30% of the box width, start uniform in the
  box, the box as bounds, stopped at 9,800 evaluations;
- scipy's ``differential_evolution``: ``popsize=15`` (180 per generation), 53 generations (9,720
  evaluations), ``tol=0`` so it uses the whole budget, no polishing (it would spend more).

All evaluate F in batches through the same 2-worker
:class:`planner.solve.parallel.ParallelObjective`,
on the swarm's ranking rollout (``problem.objective``); the table reports F of each method's
final point on the accurate rollout (``problem.fitness``).
PySwarms draws from numpy's global generator, so it is seeded with ``np.random.seed`` (the
only place here that does). Needs the ``bench`` extra (``pip install -e .[bench]``).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planner.optimizers import MultiSwarmPSOParams, minimize
from planner.solve.parallel import ParallelObjective

from .common import machine, paper_problem, table

_PAPER = MultiSwarmPSOParams()
#: Evaluations of the paper-settings multi-swarm PSO: the initial children, then 40 generations.
BUDGET = _PAPER.n_child_swarms * _PAPER.child_size + _PAPER.generations * \
    _PAPER.evaluations_per_generation


def run_mspso(objective, problem, seed, polish_evaluations=0):
    params = MultiSwarmPSOParams(polish_evaluations=polish_evaluations)
    # as planner.solve.plan.optimize: the polish minimizes F on the accurate rollout (its rows are
    # evaluated in this process, beside the counted swarm's)
    result = minimize("mspso", objective, problem.box_lower, problem.box_upper,
                      np.random.default_rng(seed), params,
                      polish_objective=problem.fitness if polish_evaluations else None)
    return result.x, result.fun


def run_mspso_polished(objective, problem, seed):
    return run_mspso(objective, problem, seed, MultiSwarmPSOParams().polish_evaluations)


def run_pyswarms(objective, problem, seed):
    import pyswarms

    particles = 40
    np.random.seed(seed)  # PySwarms has no generator argument
    opt = pyswarms.single.GlobalBestPSO(
        n_particles=particles, dimensions=problem.dimension,
        options={"c1": 1.49618, "c2": 1.49618, "w": 0.7298},
        bounds=(problem.box_lower, problem.box_upper))
    cost, pos = opt.optimize(objective, iters=BUDGET // particles, verbose=False)
    return np.asarray(pos), float(cost)


def run_cma(objective, problem, seed):
    import cma

    rng = np.random.default_rng(seed)
    x0 = rng.uniform(problem.box_lower, problem.box_upper)
    sigma0 = 0.3 * (problem.box_upper[0] - problem.box_lower[0])
    es = cma.CMAEvolutionStrategy(x0, sigma0, {
        "bounds": [list(problem.box_lower), list(problem.box_upper)], "seed": seed + 1,
        "maxfevals": BUDGET, "verbose": -9})
    while not es.stop():
        xs = es.ask()
        es.tell(xs, list(objective(np.array(xs))))
    return np.asarray(es.result.xbest), float(es.result.fbest)


def run_de(objective, problem, seed):
    from scipy.optimize import differential_evolution

    popsize = 15
    population = popsize * problem.dimension
    generations = BUDGET // population - 1
    res = differential_evolution(lambda xt: objective(xt.T), list(zip(problem.box_lower,
                                                                      problem.box_upper)),
                                 popsize=popsize, maxiter=generations, tol=0.0, atol=0.0,
                                 polish=False, vectorized=True, updating="deferred", rng=seed)
    return res.x, float(res.fun)


METHODS = {
    "multi-swarm PSO (ours, paper settings, swarm alone)": run_mspso,
    "multi-swarm PSO + L-BFGS-B polish (ours, default)": run_mspso_polished,
    "PySwarms GlobalBestPSO (40 x 245)": run_pyswarms,
    "pycma CMA-ES (popsize 11)": run_cma,
    "scipy differential_evolution (180 x 54)": run_de,
}


class _Counted:
    """An objective that counts the rows it evaluates."""

    def __init__(self, objective):
        self.objective = objective
        self.rows = 0

    def __call__(self, x):
        x = np.atleast_2d(x)
        self.rows += x.shape[0]
        return self.objective(x)


def attitude_deg(problem, x) -> float:
    """Base attitude error of the plan ``x`` [deg]."""
    dq = problem.evaluate(np.asarray(x)[None]).terms["attitude"][0]
    return float(np.degrees(2.0 * np.arcsin(min(1.0, dq))))


def main(argv=None) -> int:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(prog="python -m bench.quality", description=__doc__)
    parser.add_argument("--seeds", type=int, default=10, help="seeds per method (10)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--quick", action="store_true", help="3 seeds")
    args = parser.parse_args(argv)
    seeds = range(3 if args.quick else args.seeds)
    problem = paper_problem()
    print(f"Machine: {machine()}\n")
    rows = []
    with ParallelObjective(problem, args.workers) as objective:
        for name, run in METHODS.items():
            fs, atts, evals, walls = [], [], [], []
            for seed in seeds:
                counted = _Counted(objective)
                start = time.perf_counter()
                x, _ = run(counted, problem, seed)  # each method ranks on the swarm's rollout
                walls.append(time.perf_counter() - start)
                fs.append(float(problem.fitness(np.asarray(x)[None])[0]))  # F, accurate
                atts.append(attitude_deg(problem, x))
                evals.append(counted.rows)
            rows.append([name, int(statistics.median(evals)), statistics.median(fs), min(fs),
                         max(fs), statistics.median(atts), min(atts),
                         statistics.median(walls)])
    print(f"## Quality at the paper's budget ({BUDGET} evaluations), {len(seeds)} seeds\n")
    print(table(["method", "evaluations", "median F", "best F", "worst F",
                 "median attitude err [deg]", "best attitude err [deg]", "median wall [s]"],
                rows) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
