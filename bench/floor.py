"""The paper-settings plan against the bare Pinocchio calls it needs: ``python -m bench.floor``.

Issue 16's figures, in one run:

- the paper-settings plan (the paper's case, the multi-swarm PSO with the paper's settings and
  its polish, ``reach = "paper"``, 2 workers), as shipped (with the 20 mm clearance term) and
  with the paper's own objective (``[task] clearance = 0``: the four terms of eq. (6.2)), wall
  time against the *floor*: the plan's evaluations x the accurate rollout's 84 nodes of bare
  single-state ``pin.computeCentroidalMap`` calls, split over 2 cores (rounds interleaved, the
  floor measured in each round);
- F on the accurate rollout per node against the grouped Pinocchio floor (the engine's own
  calls, :data:`planner.dynamics.grouped.GROUP_SIZE` states each), and F as the swarm ranks it, on
  the
  plans the swarm evaluates;
- the peak memory of the plan, in a fresh process.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections import deque
from itertools import repeat
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.api import load_problem
from planner.config.files import PAPER_CONFIG
from planner.dynamics.grouped import GROUP_SIZE, grouped_model
from planner.model.coupling import identity_base_configurations
from planner.optimizers import OPTIMIZERS
from planner.solve.plan import optimize

from .common import best_and_median, machine, paper_problem, table, timings

#: The repository (the memory probe runs there, importing bench and planner).
ROOT = Path(__file__).resolve().parent.parent


def single_state_floor(problem, states: int = 14400, rounds: int = 5) -> float:
    """Best time [s] of one bare ``pin.computeCentroidalMap(model, data, q)`` call, one state each.

    The issue's floor: plain calls on the robot's own model over prepared configurations, the
    results discarded, no Python loop body (``map`` into a zero-length deque).
    """
    robot = problem.robot
    rng = np.random.default_rng(0)
    rows = list(identity_base_configurations(robot, rng.uniform(-1, 1, (states,
                                                                        robot.n_joints))))
    model, data, f = robot.model, robot.model.createData(), pin.computeCentroidalMap
    return min(timings(lambda: deque(map(f, repeat(model), repeat(data), rows), maxlen=0),
                       rounds)) / states


def print_floor(problem, rounds: int, seed: int) -> None:
    """The issue's figure: the plan, on 1 and 2 workers, against the bare single-state floor."""
    problems = {"paper case as shipped (clearance 20 mm)": problem,
                "the paper's objective, eq. (6.2) (`[task] clearance = 0`)":
                    load_problem(PAPER_CONFIG, reach="paper", clearance=0.0)}
    runs = [(name, workers) for name in problems for workers in (1, 2)]
    walls, floors, results = {run: [] for run in runs}, [], {}
    for name, p in problems.items():  # build, load the kernels, fork once: not in the rounds
        optimize(p, "mspso", seed=seed, workers=2, generations=1)
    for _ in range(rounds):
        floors.append(single_state_floor(problem, rounds=3))
        for name, workers in runs:
            start = time.perf_counter()
            results[name] = optimize(problems[name], "mspso", seed=seed,
                                     workers=workers).optimization
            walls[name, workers].append(time.perf_counter() - start)
    floor = min(floors)
    nodes = problem.discretization.nodes
    rows = []
    for name, workers in runs:
        evaluations = results[name].evaluations
        bare = floor * evaluations * nodes / 2
        b, m = best_and_median(walls[name, workers])
        rows.append([name, workers, f"{results[name].fun:.6f}", evaluations, b, m, bare,
                     b / bare, m / bare])
    print("## The paper-settings plan against the bare Pinocchio calls it needs\n")
    print(f"Seed {seed}, multi-swarm PSO with the paper's settings and its polish, `reach = "
          f"\"paper\"`, {rounds} interleaved rounds (pool start-up included). The floor: the "
          f"plan's evaluations × {nodes} nodes (the accurate rollout's) of bare single-state "
          f"`pin.computeCentroidalMap` calls, {floor * 1e6:.3f} µs each (best of the rounds), "
          "split over 2 cores. The swarm ranks on the "
          f"{problem.ranking_problem.discretization.steps}-step rollout "
          f"({problem.ranking_problem.discretization.nodes} nodes); the polish and the result "
          "use the accurate one.\n")
    print(table(["plan", "workers", "F", "evaluations", "best wall [s]", "median wall [s]",
                 "floor over 2 cores [s]", "best / floor", "median / floor"], rows) + "\n")


_MEMORY_SCRIPT = """
import json, resource, sys
from bench.common import paper_problem
from planner.optimizers import OPTIMIZERS
from planner.solve.plan import optimize
problem = paper_problem()
problem.objective(0.5 * (problem.box_lower + problem.box_upper)[None])
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
generations = None if sys.argv[1] == "None" else int(sys.argv[1])
optimize(problem, "mspso", seed=int(sys.argv[2]), workers=2, generations=generations)
print(json.dumps({"before": before,
                  "main": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  "worker": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}))
"""


def print_memory(seed: int, generations=None) -> None:
    """Peak resident memory of a paper-settings plan with 2 workers, in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT, str(generations), str(seed)],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    peak = {k: v / 1024 for k, v in json.loads(out.stdout.splitlines()[-1]).items()}  # MiB
    print("## Peak memory of the paper-settings plan\n")
    print("A fresh process (`ru_maxrss`), 2 workers: the main process after the imports and "
          "the problem (its clearance model and compiled kernels loaded), at the end of the "
          "plan, and the largest worker (a fork: its resident pages include those it shares "
          "with the main process).\n")
    print(table(["process", "peak resident [MiB]"],
                [["main, before the plan", peak["before"]], ["main, after the plan",
                                                             peak["main"]],
                 ["largest worker", peak["worker"]]]) + "\n")


def swarm_rows(problem, seed: int, count: int, generations=None) -> np.ndarray:
    """The last ``count`` plans the paper-settings swarm evaluates (what F is timed on)."""
    rows = []

    def recording(x):
        rows.append(np.array(x))
        return problem.objective(x)

    spec = OPTIMIZERS["mspso"]
    params = spec.params(polish_evaluations=0, **({} if generations is None
                                                  else {"generations": generations}))
    spec.minimize(recording, problem.box_lower, problem.box_upper,
                  np.random.default_rng(seed), params)
    return np.vstack(rows)[-count:]


def print_objective(problem, rounds: int, seed: int, generations=None,
                    particles: int = 100) -> None:
    """F per node on the accurate rollout, and as the swarm ranks it, against both floors.

    For the paper case as shipped and for the paper's objective (``clearance = 0``), each
    timed on the last plans its own swarm evaluates.
    """
    rng = np.random.default_rng(0)
    problems = {"as shipped": problem,
                "the paper's objective": load_problem(PAPER_CONFIG, reach="paper", clearance=0.0)}
    rows_of = {name: swarm_rows(p, seed, particles, generations) for name, p in problems.items()}
    nodes, ranking = problem.discretization.nodes, problem.ranking_problem.discretization.nodes
    robot = problem.robot
    q = identity_base_configurations(robot, rng.uniform(-1, 1, (particles * nodes,
                                                                robot.n_joints)))
    grouped, data = grouped_model(robot.model)
    rows = list(q.reshape(-1, GROUP_SIZE * robot.model.nq))
    f = pin.computeCentroidalMap
    runs = {"grouped": [], "single": []}
    for name in problems:
        runs[name, "fitness"], runs[name, "objective"] = [], []
    for _ in range(rounds):
        for name, p in problems.items():
            x = rows_of[name]
            runs[name, "fitness"] += timings(lambda: p.fitness(x), 1)
            runs[name, "objective"] += timings(lambda: p.objective(x), 1)
        runs["grouped"] += timings(lambda: deque(map(f, repeat(grouped), repeat(data), rows),
                                                 maxlen=0), 1)
        runs["single"].append(single_state_floor(problem, rounds=3))
    grouped_floor = min(runs["grouped"]) / (particles * nodes)
    single = min(runs["single"])
    body = []
    for name in problems:
        fit = min(runs[name, "fitness"]) / (particles * nodes)
        obj = min(runs[name, "objective"])
        body += [
            [f"{name}: F on the accurate rollout ({nodes} nodes, `problem.fitness`)", fit * 1e6,
             fit / grouped_floor, fit / single],
            [f"{name}: F as the swarm ranks it ({ranking} nodes, `problem.objective`), per "
             "accurate node", obj / (particles * nodes) * 1e6,
             obj / (particles * nodes) / grouped_floor, obj / (particles * nodes) / single],
            [f"  the same per node of its own ({ranking})", obj / (particles * ranking) * 1e6,
             obj / (particles * ranking) / grouped_floor, obj / (particles * ranking) / single]]
    print("## F per node against the Pinocchio floors\n")
    print(f"The last {particles} plans each paper-settings swarm evaluates (seed {seed}; a call "
          f"of that size is what each of 2 workers gets), best of {rounds} interleaved rounds; "
          "the single-state floor is the best of all its measurements.\n")
    print(table(["", "µs per node", "× grouped floor", "× single-state floor"], body + [
        [f"bare calls on {GROUP_SIZE} robot copies (the grouped floor)", grouped_floor * 1e6, 1,
         grouped_floor / single],
        ["bare single-state calls (the single-state floor)", single * 1e6,
         single / grouped_floor, 1]]) + "\n")


def main(argv=None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(prog="python -m bench.floor", description=__doc__)
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds (5)")
    parser.add_argument("--seed", type=int, default=0, help="optimizer seed (0)")
    parser.add_argument("--quick", action="store_true", help="2 rounds, a 2-generation plan "
                        "for the memory probe")
    args = parser.parse_args(argv)
    rounds = 2 if args.quick else args.rounds
    problem = paper_problem()
    print(f"Machine: {machine()}\n")
    print_floor(problem, rounds, args.seed)
    print_objective(problem, rounds, args.seed, generations=2 if args.quick else None)
    print_memory(args.seed, generations=2 if args.quick else None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
