"""Our three optimizers with their paper settings on the paper's case: ``python -m bench.compare``.

For each of ``mspso`` (multi-swarm PSO: 5 x 40 children, 40 elite, 40 generations), ``sapso``
(Simu-APSO: 40 particles, 100 generations) and ``pso`` (global-best PSO: 40 particles, 245
generations, the multi-swarm budget), over several seeds, through :func:`planner.plan.optimize`
and :func:`planner.report.result_document` (the numbers ``result.json`` reports): F, the base
attitude and position errors, the end-effector error after the correction (paper 6.8-6.9), the
generations to converge (the first generation whose best F is within 1% of the final best), the
F of the swarms before the final polish and the wall time, beside the paper's claim
(multi-swarm F = 4.83 vs Simu-APSO 20.82, F flat after about 30 generations).
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from planner.plan import optimize
from planner.report import result_document

from .common import machine, paper_problem, table

#: The paper's reported F for each optimizer (section 6), where it gives one.
PAPER_F = {"mspso": 4.83, "sapso": 20.82, "pso": None}


def generations_to_converge(history, tolerance: float = 0.01) -> int:
    """First generation whose best F (over all swarms) is within ``tolerance`` of the final."""
    best = np.minimum.accumulate(np.asarray(history).min(axis=1))
    final = best[-1]
    return int(np.flatnonzero(best <= final + tolerance * abs(final))[0])


def run(problem, name: str, seeds, workers: int) -> dict:
    """Plan with optimizer ``name`` for each seed; the numbers of each result document."""
    out = {k: [] for k in ("F", "swarm_F", "att", "pos", "ee", "gen", "wall", "evals",
                           "polish_evals")}
    for seed in seeds:
        doc = result_document(optimize(problem, name, seed=seed, workers=workers))
        out["F"].append(doc["fitness"])
        polish = doc["polish"] or {"start_fitness": doc["fitness"], "evaluations": 0}
        out["swarm_F"].append(polish["start_fitness"])
        out["polish_evals"].append(polish["evaluations"])
        out["att"].append(doc["base_error"]["attitude_deg"])
        out["pos"].append(1e3 * float(np.linalg.norm(doc["base_error"]["position"])))
        out["ee"].append(1e3 * float(np.linalg.norm(doc["ee_error"])))
        out["gen"].append(generations_to_converge(doc["history"]))
        out["wall"].append(doc["wall_time_s"])
        out["evals"].append(doc["evaluations"])
    return out


def main(argv=None) -> int:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(prog="python -m bench.compare", description=__doc__)
    parser.add_argument("--seeds", type=int, default=10, help="seeds per optimizer (10)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--quick", action="store_true", help="3 seeds")
    args = parser.parse_args(argv)
    seeds = range(3 if args.quick else args.seeds)
    problem = paper_problem()
    print(f"Machine: {machine()}\n")
    rows = []
    med = statistics.median
    for name in ("mspso", "sapso", "pso"):
        r = run(problem, name, seeds, args.workers)
        f5 = "{:.5f}".format
        rows.append([name, int(med(r["evals"])), int(med(r["polish_evals"])),
                     f5(med(r["swarm_F"])), f5(max(r["swarm_F"])),
                     f5(med(r["F"])), f5(min(r["F"])), f5(max(r["F"])), med(r["att"]),
                     med(r["pos"]), med(r["ee"]), med(r["gen"]), max(r["gen"]), med(r["wall"]),
                     PAPER_F[name] if PAPER_F[name] is not None else "–"])
    print(f"## Our optimizers with the paper's settings, {len(seeds)} seeds, {args.workers} "
          "workers\n")
    print(table(["optimizer", "evaluations", "of which polish", "median F before polish",
                 "worst F before polish", "median F", "best F", "worst F",
                 "median attitude err [deg]",
                 "median position err [mm]", "median EE err after correction [mm]",
                 "median generations to 1%", "max generations to 1%", "median wall [s]",
                 "paper's F"], rows) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
