"""Cost and resolution of the clearance term: ``python -m bench.collision``.

Cost (one run, interleaved round by round, best and median of the rounds) per evaluation of a
generation of the paper's case: the batched rollout (:func:`planner.dynamics.rollout.rollout`, the
shipped
discretization) against the capsule proxy (:mod:`planner.collision.proxy`) at T time samples per
trajectory, and against the exact coal check (:mod:`planner.collision.geometry`) at the same
samples.

Plan: the planner's default plan of the paper's case (swarm and refine) with and without the
term, interleaved in one run.

Resolution: for coefficient vectors across the search box, the smallest proxy distance over the
whole path on a dense grid (2001 samples) against the one seen on T uniform samples (the
sampled minimum can only be larger): the worst miss per T, and how often the clearance penalty
of the sampled path is zero while the dense one is not.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from planner.api import load_problem, solve_problem
from planner.collision.geometry import DEFAULT_CLEARANCE, build_collision_model, clearance_penalty
from planner.collision.proxy import build_proxy
from planner.config.files import PAPER_CONFIG
from planner.dynamics.rollout import rollout

from .common import best_and_median, box_samples, fmt, machine, paper_problem, table, timings

#: Time samples per trajectory compared against the dense grid.
RESOLUTIONS = (8, 12, 16, 24, 32, 48, 64)
DENSE = 2001


def path_distances(problem, proxy, x, samples: int) -> np.ndarray:
    """Proxy distances (P, T, K) along the paths of ``x`` at ``samples`` uniform times."""
    t = np.linspace(0.0, problem.task.duration, samples)
    theta, = problem.trajectory.evaluate(x, t, derivatives=0)
    return proxy.distances(theta)


def cost_table(problem, collision, proxy, particles: int, samples: int, rounds: int) -> str:
    """Per-evaluation cost of the rollout, the proxy term and the exact check."""
    x = np.random.default_rng(0).uniform(-problem.search_bound, problem.search_bound,
                                         (particles, problem.dimension))
    t = np.linspace(0.0, problem.task.duration, samples)
    theta = problem.trajectory.evaluate(x, t, derivatives=0)[0]
    flat = theta.reshape(-1, theta.shape[-1])
    engines = {
        "rollout (planner.dynamics.rollout.rollout)": lambda: rollout(
            problem.robot, problem.trajectory, x, problem.initial_rotation,
            problem.task.base_position, problem.discretization),
        f"clearance term, capsule proxy, T = {samples}": lambda: clearance_penalty(
            path_distances(problem, proxy, x, samples)),
        f"exact coal check, T = {samples}": lambda: collision.distances(flat),
    }
    times = {name: [] for name in engines}
    for _ in range(rounds):
        for name, fn in engines.items():
            times[name] += timings(fn, 1)
    base = best_and_median(times["rollout (planner.dynamics.rollout.rollout)"])[0]
    rows = []
    for name, values in times.items():
        best, median = best_and_median(values)
        rows.append([name, fmt(best / particles * 1e6), fmt(median / particles * 1e6),
                     fmt(best / base)])
    return (f"{particles} particles, {rounds} rounds; per evaluation (one trajectory).\n\n"
            + table(["stage", "best [us/eval]", "median [us/eval]", "best / rollout"], rows))


def resolution_table(problem, proxy, count: int) -> str:
    """Per path and pair, the minimum distance on T samples against the dense grid."""
    x = np.vstack([box_samples(problem, count, seed) * scale
                   for seed, scale in ((7, 1.0), (8, 1 / 3), (9, 0.1))])
    dense = path_distances(problem, proxy, x, DENSE)
    dense_min = dense.min(axis=1)  # (P, K)
    # pairs that come near touching along the path and move (not a constant gap)
    near = (dense_min > -0.05) & (dense_min < 0.2) & (np.ptp(dense, axis=1) > 1e-3)
    short = dense_min < DEFAULT_CLEARANCE
    rows = []
    for samples in RESOLUTIONS:
        coarse_min = path_distances(problem, proxy, x, samples).min(axis=1)
        miss = (coarse_min - dense_min)[near]
        hidden = np.sum(short & (coarse_min >= DEFAULT_CLEARANCE)) / max(short.sum(), 1)
        rows.append([samples, fmt(miss.max() * 1e3), fmt(np.percentile(miss, 95) * 1e3),
                     fmt(np.median(miss) * 1e3), f"{100 * hidden:.2f} %"])
    note = (f"{len(x)} paths (box samples, seeds 7-9, scaled by 1, 1/3, 1/10 for a spread "
            f"of path amplitudes), t_f = {problem.task.duration:g} s; {near.sum()} (path, "
            f"pair) entries whose dense minimum is in [-5, 20] cm and that move; dense grid "
            f"{DENSE} samples; miss = sampled minimum - dense minimum; hidden: of the "
            f"{short.sum()} entries closer than the clearance ({DEFAULT_CLEARANCE} m) on the "
            "dense grid, the share the samples see as clear.")
    return note + "\n\n" + table(["T", "worst miss [mm]", "95 % miss [mm]",
                                  "median miss [mm]", "shortfall hidden"], rows)


def plan_table(generations: int, rounds: int) -> str:
    """Wall time of the planner's default plan with and without the clearance term.

    The CLI's problem (exact reach, mspso) of the paper's case, seed 0, one worker process,
    the swarm alone and the swarm then the refine, each with ``[task] clearance`` = 0 (no term)
    and at its default, interleaved round by round.
    """
    problems = {"without": load_problem(PAPER_CONFIG, clearance=0.0),
                "with": load_problem(PAPER_CONFIG)}
    assert problems["without"].clearance_term is None
    runs = [(stage, refine, term) for stage, refine in (("swarm", False), ("swarm + refine", True))
            for term in problems]
    times, fitness = {run: [] for run in runs}, {}
    for _ in range(rounds):
        for run in runs:
            start = time.perf_counter()
            plan = solve_problem(problems[run[2]], seed=0, workers=1, generations=generations,
                                 refine=run[1])
            times[run].append(time.perf_counter() - start)
            fitness[run] = plan.evaluation().fitness[0]
    rows = [[stage, term, fmt(min(v)), fmt(float(np.median(v))),
             fmt(min(v) / min(times[(stage, refine, "without")])), fmt(fitness[(stage, refine,
                                                                               term)])]
            for (stage, refine, term), v in times.items()]
    return (f"The paper's case as the CLI plans it (exact reach, mspso, {generations} "
            f"generations; then the refine or not), seed 0, one worker, {rounds} rounds "
            "interleaved; without the term: `[task] clearance = 0`; with it: the default "
            f"{DEFAULT_CLEARANCE:g} m (F includes the term).\n\n"
            + table(["stage", "clearance term", "best [s]", "median [s]", "best / without",
                     "F"], rows))


def main(argv=None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(prog="python -m bench.collision", description=__doc__)
    parser.add_argument("--particles", type=int, default=200, help="batch size (default 200)")
    parser.add_argument("--samples", type=int, default=32,
                        help="time samples per trajectory of the cost table (default 32)")
    parser.add_argument("--rounds", type=int, default=7, help="timing rounds (default 7)")
    parser.add_argument("--paths", type=int, default=200,
                        help="coefficient vectors of the resolution table (default 200)")
    parser.add_argument("--quick", action="store_true", help="fewer rounds and paths")
    args = parser.parse_args(argv)
    problem = paper_problem()
    collision = build_collision_model(problem.robot)
    proxy = build_proxy(collision)
    print(f"Machine: {machine()}\n")
    print("## Cost of the clearance term per evaluation\n")
    print(cost_table(problem, collision, proxy, 40 if args.quick else args.particles,
                     args.samples, 2 if args.quick else args.rounds) + "\n")
    print("## Plan wall time with the clearance term\n")
    print(plan_table(3 if args.quick else 40, 1 if args.quick else 2) + "\n")
    print("## Time samples the proxy needs along the path\n")
    print(resolution_table(problem, proxy, 20 if args.quick else args.paths) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
