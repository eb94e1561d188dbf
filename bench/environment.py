"""What the bodies of the environment cost the search: the capture plan with and without them.

``configs/capture.toml``'s task (the paper's arm, the B-spline family, the target at the client's
handle) planned twice, interleaved round by round in one run: with the client as an
``[[environment]]`` body (every arm link keeps the clearance from its bus, panels and handle
bar: the capsules moved by the interpolated base pose against the objects' signed distance
functions, one more recorded rollout per evaluation) and without it (the same target position,
no body). The attitude stage is left out (``attitude_tolerance_deg`` unset), so the times are
the swarm's and the refine's. Reported: per evaluation of F (a batch of random rows) and the
plan's wall time, best and median of the rounds, and the ratio with / without.

``python -m bench.environment [--quick]``; docs/benchmarks.md has the figures.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from planner.api import load_problem, solve_problem
from planner.config.files import load_settings

from .common import fmt, machine, table

ROOT = Path(__file__).resolve().parents[1]
CAPTURE = ROOT / "configs" / "capture.toml"
COMMON = '[trajectory]\nkind = "bspline"\ncontrol_points = 4\n'


def problems(folder: Path) -> dict:
    """The two problems: ``with`` the client, ``without`` it (same target position)."""
    task = load_settings(CAPTURE).task
    target = task.target_position.tolist()
    client = task.environment[0]
    body = (f'[[environment]]\nname = "{client.name}"\nurdf = "{client.urdf}"\n'
            f"position = {client.position.tolist()}\n"
            f"quaternion_wxyz = {client.quaternion_wxyz.tolist()}\n\n")
    with_client = folder / "with.toml"
    with_client.write_text(body + '[task]\ntarget_frame = "client/handle"\n' + COMMON)
    without = folder / "without.toml"
    without.write_text(f"[task]\ntarget_position = {target}\n" + COMMON)
    return {"without": load_problem(without), "with": load_problem(with_client)}


def evaluation_table(cases: dict, particles: int, rounds: int) -> str:
    """F of a batch of random rows (the swarm's ranking rollout), per evaluation."""
    rng = np.random.default_rng(0)
    any_problem = cases["without"]
    x = rng.uniform(any_problem.box_lower, any_problem.box_upper,
                    (particles, any_problem.dimension))
    times = {name: [] for name in cases}
    for problem in cases.values():
        problem.objective(x[:2])  # build the clearance model, compile
    for _ in range(rounds):
        for name, problem in cases.items():
            start = time.perf_counter()
            problem.objective(x)
            times[name].append((time.perf_counter() - start) / particles * 1e6)
    base = min(times["without"])
    rows = [[name, fmt(min(v)), fmt(float(np.median(v))), fmt(min(v) / base)]
            for name, v in times.items()]
    return (f"{particles} random rows of the search box, {rounds} rounds interleaved; "
            "per evaluation (one plan: its reach iteration, rollouts and terms).\n\n"
            + table(["client", "best [us/eval]", "median [us/eval]", "best / without"], rows))


def plan_table(cases: dict, generations: int, rounds: int) -> str:
    """Wall time of the swarm and the refine, seed 0, one worker, with and without the client."""
    times, found = {name: [] for name in cases}, {}
    for _ in range(rounds):
        for name, problem in cases.items():
            start = time.perf_counter()
            plan = solve_problem(problem, seed=0, workers=1, generations=generations)
            times[name].append(time.perf_counter() - start)
            found[name] = plan
    base = min(times["without"])
    rows = []
    for name, v in times.items():
        outcome = found[name].outcome
        rows.append([name, fmt(min(v)), fmt(float(np.median(v))), fmt(min(v) / base),
                     fmt(found[name].plan.evaluation().fitness[0]),
                     f"{1e3 * outcome.collision.min_distance:.1f} mm "
                     f"({'-'.join(outcome.collision.pair)})"])
    return (f"The capture task, mspso, {generations} generations then the refine (no attitude "
            f"stage), seed 0, one worker, {rounds} rounds interleaved; closest approach: the "
            "saved plan's coal check (2001 samples; with the client, its pairs count).\n\n"
            + table(["client", "best [s]", "median [s]", "best / without", "F",
                     "closest approach"], rows))


def main(argv=None) -> int:
    """Run the benchmark and print its tables."""
    parser = argparse.ArgumentParser(prog="python -m bench.environment", description=__doc__)
    parser.add_argument("--generations", type=int, default=40, help="swarm budget (default 40)")
    parser.add_argument("--rounds", type=int, default=2, help="plan rounds (default 2)")
    parser.add_argument("--quick", action="store_true", help="2 generations, 1 round")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        cases = problems(Path(folder))
        print(f"Machine: {machine()}\n")
        print("## Cost of the client per evaluation of F\n")
        print(evaluation_table(cases, 40 if args.quick else 200, 2 if args.quick else 7) + "\n")
        print("## Plan wall time with the client\n")
        print(plan_table(cases, 2 if args.quick else args.generations,
                         1 if args.quick else args.rounds) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
