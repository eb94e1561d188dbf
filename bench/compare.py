"""Reach paper vs exact, our optimizers and CMA-ES, the paper case: ``python -m bench.compare``.

For each reach mode (``paper``: section 6, Theta_d by IK at the initial base then the
eqs. (6.8)-(6.9) correction; ``exact``: Theta_d planned with the path, the default) and each of
``mspso`` (5 x 40 children, 40 elite, 40 generations), ``sapso`` (40 particles, 100
generations), ``pso`` (40 particles, 245 generations) and ``cma`` (CMA-ES through pycma, 40 per
generation, 245 generations: :mod:`planner.optimizers.cmaes`), every registered optimizer, over
several seeds, through the planner's own path
(:func:`planner.solve.plan.optimize`, then :func:`planner.results.outcome.finish`: the numbers
``result.json`` reports, at the end of everything the user executes): F, the final and peak base
attitude, the base position error, the end-effector miss and the wall time. Exact reach is
multimodal (IK branches): the tables of end configurations group the Theta_d of every run, where
the search ended and where the refine stage left it, into branches (joint-space clusters 0.3 rad
apart) with their F; "refine kept" counts which start of :mod:`planner.solve.refine` gave each plan
(``none``: the search's own plan). The paper's claim: multi-swarm F = 4.83 vs Simu-APSO 20.82.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from planner.model.momentum import base_offset
from planner.optimizers import OPTIMIZERS
from planner.problem.target_ik import solve_ik_min_base_offset
from planner.results.outcome import finish
from planner.solve.plan import optimize

from .common import machine, paper_problem, table

#: The paper's reported F for each optimizer (section 6), where it gives one.
PAPER_F = {"mspso": 4.83, "sapso": 20.82}
def run(problem, name: str, seeds, workers: int, generations: int | None) -> dict:
    """Plan with optimizer ``name`` for each seed; what the outcome of each plan reports."""
    out = {k: [] for k in ("F", "att", "peak", "pos", "miss", "wall", "theta", "swarm_F",
                           "swarm_theta", "start")}
    for seed in seeds:
        plan = optimize(problem, name, seed=seed, workers=workers, generations=generations)
        found = plan.optimization.x
        outcome = finish(plan)
        out["F"].append(outcome.fitness)
        out["att"].append(outcome.attitude_deg)
        out["peak"].append(outcome.base_peak()["attitude_deg"])
        out["pos"].append(1e3 * float(np.linalg.norm(outcome.position_error)))
        out["miss"].append(1e3 * outcome.ee_miss)
        out["wall"].append(plan.wall_time_s)
        out["theta"].append(outcome.segments[0].theta_final)
        if problem.exact_reach:  # where the search ended, before the refine
            ev = problem.evaluate(np.asarray(found, dtype=float)[None])
            out["swarm_F"].append(float(ev.fitness[0]))
            out["swarm_theta"].append(ev.theta_final[0])
            out["start"].append("none" if plan.refinement is None else plan.refinement.start)
    return out


def branches(results: list, radius: float = 0.3) -> list:
    """Group final joint angles (name, theta, F) into clusters; rows of the branch table."""
    clusters = []
    for name, theta, f in results:
        for c in clusters:
            if np.linalg.norm(theta - c["theta"]) < radius:
                c["F"].append(f)
                c["who"].add(name)
                break
        else:
            clusters.append({"theta": theta, "F": [f], "who": {name}})
    clusters.sort(key=lambda c: min(c["F"]))
    return [[" ".join(f"{v:.2f}" for v in c["theta"]), len(c["F"]), min(c["F"]),
             statistics.median(c["F"]), ", ".join(sorted(c["who"]))] for c in clusters]


def main(argv=None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(prog="python -m bench.compare", description=__doc__)
    parser.add_argument("--seeds", type=int, default=10, help="seeds per optimizer (10)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--quick", action="store_true",
                        help="1 seed, 2 generations: checks that it runs")
    args = parser.parse_args(argv)
    seeds = range(1 if args.quick else args.seeds)
    generations = 2 if args.quick else None
    names = list(OPTIMIZERS)
    print(f"Machine: {machine()}\n")
    rows, walls, results = [], {}, {}
    med = statistics.median
    for reach in ("paper", "exact"):
        problem = paper_problem(reach=reach)
        for name in names:
            r = results[reach, name] = run(problem, name, seeds, args.workers, generations)
            walls[reach, name] = med(r["wall"])
            searched = f"{med(r['swarm_F']):.4f}" if r["swarm_F"] else "-"
            won = ", ".join(f"{s} {r['start'].count(s)}" for s in sorted(set(r["start"])))
            rows.append([reach, name, f"{med(r['F']):.4f}", f"{min(r['F']):.4f}", searched,
                         won or "-", f"{med(r['att']):.3f}", f"{med(r['peak']):.2f}",
                         f"{med(r['pos']):.2f}", f"{max(r['miss']):.2e}",
                         f"{med(r['wall']):.2f}", PAPER_F.get(name, "-")])
    print(f"## Reach paper vs exact, {len(seeds)} seeds, {args.workers} workers\n")
    print(table(["reach", "optimizer", "median F", "best F", "median F of the search",
                 "refine kept (start: runs)", "median final attitude [deg]",
                 "median peak attitude [deg]", "median base position [mm]",
                 "worst EE miss [mm]", "median wall [s]", "paper's F"], rows) + "\n")
    ratio = walls["exact", "mspso"] / walls["paper", "mspso"]
    print(f"Wall time of the exact-reach mspso plan / the paper-reach one (medians, this run): "
          f"{ratio:.2f}\n")
    for title, key, f_key in (("the searches end (before the refine)", "swarm_theta",
                               "swarm_F"), ("the plans end (after the refine)", "theta", "F")):
        ends = [(name, th, f) for name in names
                for th, f in zip(results["exact", name][key], results["exact", name][f_key])]
        print(f"## Exact reach: where {title}, branches of Theta_d over all runs\n")
        print(table(["Theta_d (rounded) [rad]", "runs", "best F", "median F", "optimizers"],
                    branches(ends), align="lrrrl") + "\n")
    problem = paper_problem(reach="paper")
    robot, task = problem.robot, problem.task
    floor = solve_ik_min_base_offset(robot, task, problem.ik)
    print(f"Momentum floor of the base position (least offset over the IK solution set): "
          f"{1e3 * base_offset(robot, task, floor.joints):.2f} mm; the paper's Theta_d: "
          f"{1e3 * base_offset(robot, task, problem.ik.joints):.2f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
