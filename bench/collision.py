"""Cost and resolution of the clearance term: ``python -m bench.collision``.

Cost (one run, interleaved round by round, best and median of the rounds) per evaluation of a
generation of the paper's case: the batched rollout (:func:`planner.rollout.rollout`, the shipped
discretization) against the capsule proxy (:mod:`planner.proxy`) at T time samples per
trajectory, and against the exact coal check (:mod:`planner.collision`) at the same samples.

Plan: the paper's swarm with and without the term, interleaved in one run.

Resolution: for coefficient vectors across the search box, the smallest proxy distance over the
whole path on a dense grid (2001 samples) against the one seen on T uniform samples (the
sampled minimum can only be larger): the worst miss per T, and how often the clearance penalty
of the sampled path is zero while the dense one is not.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from planner.clearance import ClearanceTerm
from planner.collision import DEFAULT_CLEARANCE, build_collision_model, clearance_penalty
from planner.optimizers import OPTIMIZERS
from planner.proxy import build_proxy
from planner.rollout import rollout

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
        "rollout (planner.rollout.rollout)": lambda: rollout(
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
    base = best_and_median(times["rollout (planner.rollout.rollout)"])[0]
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


def plan_table(problem, term, generations: int, rounds: int) -> str:
    """Wall time of the paper's swarm (mspso, one process, no polish) with and without the term.

    The clearance term enters as ``F + penalty / K_clear`` with ``K_clear = 2 mm`` (the weight
    of the base position error): the cost is what matters here, not the weight.
    """
    spec = OPTIMIZERS["mspso"]
    params = dataclasses.replace(spec.params(), generations=generations, polish_evaluations=0)

    def with_clearance(x):
        return problem.objective(x) + term.penalty(problem.trajectory, x) / 2e-3

    runs = {"F (the paper's)": problem.objective, "F + clearance term": with_clearance}
    times = {name: [] for name in runs}
    for _ in range(rounds):
        for name, f in runs.items():
            start = time.perf_counter()
            spec.minimize(f, problem.lower, problem.upper, np.random.default_rng(0), params)
            times[name].append(time.perf_counter() - start)
    base = min(times["F (the paper's)"])
    rows = [[name, fmt(min(v)), fmt(float(np.median(v))), fmt(min(v) / base)]
            for name, v in times.items()]
    return (f"mspso, {generations} generations, seed 0, one process, no polish, {rounds} "
            "rounds interleaved.\n\n"
            + table(["objective", "best [s]", "median [s]", "best / F"], rows))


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
    term = ClearanceTerm(collision, proxy, DEFAULT_CLEARANCE, args.samples)
    print(plan_table(problem, term, 3 if args.quick else 40, 1 if args.quick else 3) + "\n")
    print("## Time samples the proxy needs along the path\n")
    print(resolution_table(problem, proxy, 20 if args.quick else args.paths) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
