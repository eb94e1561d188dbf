"""The paper-settings plan end to end: ``python -m bench.plan``.

Multi-swarm PSO with the paper's settings (5 child swarms of 40, an elite swarm of 40,
40 generations: 9,800 evaluations) on the paper's case, through
:func:`planner.solve.plan.optimize`,
with 1 and 2 worker processes: wall time, evaluations per second, and where the time goes.

For comparison, the per-step-loop engine (:func:`planner.dynamics.reference.rollout_stepwise`, one
trajectory at a time, one ``computeCentroidalMap`` + one 6x6 solve + one ``pin.integrate`` per
step): its step count is the one that reaches the batched engine's accuracy target (final attitude
within 1e-8 rad of DOP853) on a sample; its per-rollout cost at that count is measured and
extrapolated to the plan's evaluation count. ``--full`` really runs the plan with it (slow).

Exact reach against the paper's reach (``--reach`` for this part alone): the default plan
(``reach = "exact"``: the swarm, then the refine stage) and the paper-settings plan
(``reach = "paper"``: the swarm, its polish, then the (6.8)-(6.9) correction), each timed from
:func:`planner.solve.plan.optimize` to its :func:`~planner.results.outcome.finish` (what
``planner.cli.solve`` does before it writes), 2 workers, rounds interleaved; the ratio of their
medians. The issue's figure (at most 3) is against the paper-settings plan of the day it was
written: ``--baseline CHECKOUT`` times, in the same rounds, the paper-settings plan of another
checkout of the project (``git worktree add ../issue-day 7a22404``, the last commit before exact
reach).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time
from itertools import repeat
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.core.lie import quaternion_xyzw_to_rotation, rotation_to_quaternion_wxyz
from planner.dynamics.grouped import GROUP_SIZE, grouped_model
from planner.dynamics.reference import rollout_stepwise
from planner.model.coupling import identity_base_configurations
from planner.optimizers import OPTIMIZERS
from planner.problem.objective import combine, quaternion_error
from planner.results.outcome import finish
from planner.solve.parallel import ParallelObjective
from planner.solve.plan import optimize

from .common import (
    attitude_error,
    best_and_median,
    box_samples,
    machine,
    paper_problem,
    reference_final_pose,
    table,
    timings,
)

#: Final-attitude accuracy the per-step loop must reach to be compared [rad].
TARGET_ATTITUDE_ERROR = 1e-8


class StepwiseObjective:
    """F of the problem with the base pose from the per-step loop, one row at a time."""

    def __init__(self, problem, steps: int):
        self.problem = problem
        self.steps = steps
        task = problem.task
        self.q0 = problem.robot.configuration(task.base_position, task.base_quaternion_wxyz,
                                              problem.trajectory.theta_initial)
        self.data = problem.robot.model.createData()

    def __call__(self, x):
        """F for each row of ``x`` (P, 2n)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        p, task = self.problem, self.problem.task
        finals = np.array([rollout_stepwise(p.robot, p.trajectory, xi, self.q0, self.steps,
                                            self.data)[-1] for xi in x])
        rot = np.array([quaternion_xyzw_to_rotation(q[3:7]) for q in finals])
        dquat = quaternion_error(task.desired_base_quaternion_wxyz,
                                 rotation_to_quaternion_wxyz(rot))
        rate, acc = p.limit_violations(x)
        terms = {"attitude": np.linalg.norm(dquat[:, 1:], axis=1),
                 "position": np.linalg.norm(finals[:, :3] - task.desired_base_position, axis=1),
                 "rate": rate, "acceleration": acc}
        return combine(terms, p.weights)


def loop_steps_for_target(problem, x, target: float = TARGET_ATTITUDE_ERROR):
    """Smallest power-of-2-ish step count at which the per-step loop is within ``target``.

    The loop is of order 2: from the error at 1,000 steps, predict the count, then double-check
    (and step up by 25% until the target is met).
    """
    robot, traj, task = problem.robot, problem.trajectory, problem.task
    rot_ref, _ = reference_final_pose(problem, x)
    q0 = robot.configuration(task.base_position, task.base_quaternion_wxyz, traj.theta_initial)

    def error(steps):
        q = rollout_stepwise(robot, traj, x, q0, steps)[-1]
        return attitude_error(quaternion_xyzw_to_rotation(q[3:7]), rot_ref)

    e0 = error(1000)
    steps = max(100, int(math.ceil(1000 * math.sqrt(e0 / target) / 100.0)) * 100)
    err = error(steps)
    while err > target:
        steps = int(steps * 1.25)
        err = error(steps)
    return steps, err, e0


def plan_rows(problem, workers_list, rounds: int, optimizer: str = "mspso", seed: int = 0):
    """Wall time of ``optimize`` for each worker count (rounds interleaved)."""
    walls = {w: [] for w in workers_list}
    results = {}
    for _ in range(rounds):
        for w in workers_list:
            start = time.perf_counter()
            plan = optimize(problem, optimizer, seed=seed, workers=w)
            walls[w].append(time.perf_counter() - start)
            results[w] = plan.optimization
    return walls, results


def reach_rows(rounds: int, workers: int = 2, seed: int = 0, generations=None, baseline=None):
    """Wall times [s] of the paper-reach and exact-reach plans, rounds interleaved, and F.

    With ``baseline`` (another checkout) each round also times that checkout's paper-settings
    plan (``"baseline"`` in the walls; the same seed, 2 workers).
    """
    problems = {reach: paper_problem(reach=reach) for reach in ("paper", "exact")}
    walls, fitness = {reach: [] for reach in problems}, {}
    cpus = {reach: [] for reach in problems}
    refine = []
    if baseline is not None:
        walls["baseline"] = []
    for _ in range(rounds):
        if baseline is not None:
            walls["baseline"].append(baseline_wall(baseline, generations, seed))
        for reach, problem in problems.items():
            cpu = _cpu_time()
            start = time.perf_counter()
            stages = {}
            plan = optimize(problem, "mspso", seed=seed, workers=workers,
                            generations=generations,
                            stage_callback=lambda s: stages.setdefault(s, time.perf_counter()))
            fitness[reach] = finish(plan).fitness
            walls[reach].append(time.perf_counter() - start)
            cpus[reach].append(_cpu_time() - cpu)
            if "refine" in stages:
                refine.append(start + plan.wall_time_s - stages["refine"])
    return walls, cpus, fitness, refine


#: Run in another checkout of this project (``--baseline``): one timed paper-settings plan
#: there, as its ``planner.cli.solve`` computes it before writing, after a warm-up (fork, caches).
#: Older checkouts had no ``reach`` key (the paper's reach was the only one) and computed the
#: correction in ``planner.results.document.result_document``.
BASELINE_SCRIPT = """
import json, sys, time
from planner.api import load_problem
from planner.core.errors import TaskError
from planner.solve.plan import optimize
generations, seed = json.loads(sys.argv[1]), int(sys.argv[2])
try:
    problem = load_problem("configs/paper.toml", reach="paper")
except TaskError:
    problem = load_problem("configs/paper.toml")
def finish(plan):
    if hasattr(plan, "outcome"):
        return plan.outcome
    try:
        from planner.results.outcome import finish
    except ImportError:
        from planner.results.document import result_document
        return result_document(plan)
    return finish(plan)
finish(optimize(problem, "mspso", seed=seed, workers=2, generations=1))
start = time.perf_counter()
finish(optimize(problem, "mspso", seed=seed, workers=2, generations=generations))
print(json.dumps({"wall": time.perf_counter() - start}))
"""


def baseline_wall(checkout: Path, generations=None, seed: int = 0) -> float:
    """Wall time [s] of the paper-settings plan of the planner in ``checkout`` (a subprocess)."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    done = subprocess.run([sys.executable, "-c", BASELINE_SCRIPT, json.dumps(generations),
                           str(seed)],
                          cwd=checkout, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise SystemExit(f"error: the baseline plan in {checkout} failed: {tail}")
    return json.loads(done.stdout.strip().splitlines()[-1])["wall"]


def _cpu_time() -> float:
    """CPU seconds of this process and of its finished (joined) children, the workers."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                          resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def print_reach(rounds: int, seed: int, generations=None, baseline=None) -> float:
    """Print the exact-vs-paper reach table; returns the ratio of the median walls."""
    walls, cpus, fitness, refine = reach_rows(rounds, seed=seed, generations=generations,
                                              baseline=baseline)
    base = walls.pop("baseline", None)
    med = statistics.median
    ratio = med(walls["exact"]) / med(walls["paper"])
    print("## Exact reach vs the paper's reach (multi-swarm PSO, paper settings, 2 workers)\n")
    print(f"Seed {seed}; {rounds} interleaved rounds; wall from `optimize` to the plan's "
          "outcome.\n")
    print(table(["reach", "F at the end", "best wall [s]", "median wall [s]", "median CPU [s]"],
                [[reach, f"{fitness[reach]:.6f}", min(w), med(w), med(cpus[reach])]
                 for reach, w in walls.items()]) + "\n")
    print(f"Of the exact-reach plan, the refine stage: median {med(refine):.2f} s.\n")
    print(f"Wall time of the exact-reach plan / the paper-reach plan (medians, this run): "
          f"{ratio:.2f}; of the CPU time (main process and workers, "
          f"less sensitive to other load): {med(cpus['exact']) / med(cpus['paper']):.2f}\n")
    if base is not None:
        print(f"The paper-settings plan of {baseline} (seed {seed}, 2 workers, same rounds): "
              f"best {min(base):.3f} s, median {med(base):.3f} s; the exact-reach plan / it "
              f"(medians): {med(walls['exact']) / med(base):.2f} (issue 11 asks at most 3)\n")
    return ratio


def breakdown(problem, workers: int, optimizer: str = "mspso", seed: int = 0):
    """Time inside objective calls vs in the optimizer, for one run with ``workers``."""
    spec = OPTIMIZERS[optimizer]
    spent = [0.0, 0, 0]
    problem.objective(0.5 * (problem.box_lower + problem.box_upper)[None])  # as optimize does
    start = time.perf_counter()
    with ParallelObjective(problem, workers) as objective:
        started = time.perf_counter()

        def timed(x):
            t0 = time.perf_counter()
            out = objective(x)
            spent[0] += time.perf_counter() - t0
            spent[1] += 1
            spent[2] += len(x)
            return out

        spec.minimize(timed, problem.box_lower, problem.box_upper, np.random.default_rng(seed),
                      spec.params(polish_evaluations=0))
        searched = time.perf_counter()
    total = time.perf_counter() - start
    return {"total": total, "start": started - start, "search": searched - started,
            "in_objective": spent[0], "calls": spent[1], "rows": spent[2],
            "stop": total - (searched - start)}


def main(argv=None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(prog="python -m bench.plan", description=__doc__)
    parser.add_argument("--rounds", type=int, default=5, help="runs per worker count (5)")
    parser.add_argument("--seed", type=int, default=0, help="optimizer seed (0)")
    parser.add_argument("--quick", action="store_true", help="2 rounds")
    parser.add_argument("--reach", action="store_true",
                        help="only the exact-vs-paper reach table")
    parser.add_argument("--baseline", type=Path, metavar="CHECKOUT",
                        help="also time the paper-settings plan of another checkout of this "
                             "project in the same rounds (e.g. a git worktree of an older "
                             "commit)")
    parser.add_argument("--full", action="store_true",
                        help="really run the plan with the per-step loop (tens of minutes)")
    args = parser.parse_args(argv)
    rounds = 2 if args.quick else args.rounds
    problem = paper_problem()
    print(f"Machine: {machine()}\n")
    if args.baseline is not None and not (args.baseline / "planner").is_dir():
        parser.error(f"--baseline {args.baseline}: no planner/ folder there")
    print_reach(rounds, args.seed, generations=2 if args.quick else None,
                baseline=args.baseline)
    if args.reach:
        return 0

    print_engines(problem, rounds, args.seed, args.full)
    print_breakdown(problem, args.seed)
    return 0


def print_engines(problem, rounds: int, seed: int, full_run: bool):
    """The paper-settings plan with 1 and 2 workers against the per-step loop; its walls."""
    disc = problem.discretization
    walls, results = plan_rows(problem, (1, 2), rounds, seed=seed)
    evaluations = results[1].evaluations
    same = results[1].fun == results[2].fun and np.array_equal(results[1].x, results[2].x)
    print("## The paper-settings plan (multi-swarm PSO, 40 generations)\n")
    print(f"Seed {seed}; Magnus-{disc.order}, {disc.steps} steps ({disc.nodes} nodes); "
          f"best and median of {rounds} runs of `planner.solve.plan.optimize` (pool start-up "
          f"included). Same F and x with 1 and 2 workers: {'yes' if same else 'NO'} "
          f"(F = {results[1].fun:.6g}).\n")
    rows = []
    for w in (1, 2):
        b, m = best_and_median(walls[w])
        rows.append([f"batched engine, {w} worker{'s' if w > 1 else ''}", evaluations, b, m,
                     evaluations / b, min(walls[1]) / b])
    base_rows = rows

    # the per-step loop at the accuracy target
    x = box_samples(problem, 1, seed=3)[0]
    steps, err, e1000 = loop_steps_for_target(problem, x)
    q0 = problem.robot.configuration(problem.task.base_position,
                                     problem.task.base_quaternion_wxyz,
                                     problem.trajectory.theta_initial)
    data = problem.robot.model.createData()
    per_rollout = min(timings(lambda: rollout_stepwise(problem.robot, problem.trajectory, x, q0,
                                                       steps, data), 3))
    per_rollout_default = min(timings(lambda: rollout_stepwise(
        problem.robot, problem.trajectory, x, q0, disc.nodes, data), 5, number=5))
    loop_wall = per_rollout * evaluations
    loop_wall_nodes = per_rollout_default * evaluations
    rows.append([f"per-step loop, {steps} steps (≤ 1e-8 rad), extrapolated", evaluations,
                 loop_wall, None, evaluations / loop_wall, min(walls[1]) / loop_wall])
    rows.append([f"per-step loop, {disc.nodes} steps (as many nodes, less accurate), "
                 "extrapolated", evaluations, loop_wall_nodes, None,
                 evaluations / loop_wall_nodes, min(walls[1]) / loop_wall_nodes])
    if full_run:
        start = time.perf_counter()
        spec = OPTIMIZERS["mspso"]
        full = spec.minimize(StepwiseObjective(problem, steps), problem.box_lower,
                             problem.box_upper, np.random.default_rng(seed), spec.params())
        wall = time.perf_counter() - start
        rows.append([f"per-step loop, {steps} steps, run (F = {full.fun:.6g})",
                     full.evaluations, wall, None, full.evaluations / wall,
                     min(walls[1]) / wall])
    print(table(["engine", "evaluations", "best wall [s]", "median wall [s]",
                 "evaluations / s", "speed-up vs 1 worker"], base_rows) + "\n")
    print(f"Per-step loop: final attitude error {e1000:.2e} rad at 1,000 steps, {err:.2e} rad at "
          f"{steps} steps (sample: seed 3); {per_rollout * 1e3:.1f} ms per rollout at {steps} "
          f"steps, {per_rollout_default * 1e3:.2f} ms at {disc.nodes}. Speed-up of the "
          f"2-worker batched plan over the loop at the accuracy target: "
          f"{loop_wall / min(walls[2]):.0f}×.\n")

    return walls, evaluations


def print_breakdown(problem, seed: int) -> None:
    """Where the time of the swarm goes, with 1 and 2 workers."""
    disc = problem.ranking_problem.discretization
    print("## Where the time of the swarm goes\n")
    one = breakdown(problem, 1, seed=seed)
    two = breakdown(problem, 2, seed=seed)
    floor = _floor_per_node(problem)
    pin_total = floor * one["rows"] * disc.nodes
    rows = [
        ["wall, whole run", one["total"], two["total"]],
        ["  worker start-up and shut-down", one["start"] + one["stop"],
         two["start"] + two["stop"]],
        ["  optimizer, in the main process", one["search"] - one["in_objective"],
         two["search"] - two["in_objective"]],
        ["  waiting for objective calls", one["in_objective"], two["in_objective"]],
        ["    bare computeCentroidalMap calls (floor × nodes / workers)", pin_total,
         pin_total / 2],
        ["    rest of the objective (per worker)", one["in_objective"] - pin_total,
         one["in_objective"] / 2 - pin_total / 2],
        ["    parallel overhead (pipes, imbalance, per-call costs paid twice)", 0.0,
         two["in_objective"] - one["in_objective"] / 2],
    ]
    print(f"The swarm alone ({one['rows']} evaluations on the {disc.steps}-step ranking rollout, "
          f"{disc.nodes} nodes each), {one['calls']} objective calls; seconds; the 2-worker "
          "objective time is split as if perfectly parallel, the remainder being the parallel "
          "overhead; floor: the engine's bare Pinocchio calls, "
          f"{floor * 1e6:.2f} µs per node ({GROUP_SIZE} states per call).\n")
    print(table(["", "1 worker [s]", "2 workers [s]"], rows) + "\n")




def _floor_per_node(problem) -> float:
    """Best per-state time of the bare ``computeCentroidalMap`` calls the engine makes [s].

    :data:`planner.dynamics.grouped.GROUP_SIZE` joint states per call, on the model of as many
    copies.
    """
    robot = problem.robot
    rng = np.random.default_rng(0)
    q = identity_base_configurations(robot, rng.uniform(-1, 1, (14400, robot.n_joints)))
    rows = list(q.reshape(-1, GROUP_SIZE * robot.model.nq))
    grouped, data = grouped_model(robot.model)
    f = pin.computeCentroidalMap
    return min(timings(lambda: list(map(f, repeat(grouped), repeat(data), rows)), 5)) / 14400


if __name__ == "__main__":
    raise SystemExit(main())
