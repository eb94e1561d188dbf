"""Success over many random reachable targets: ``python -m bench.targets [--quick]``.

Issue 30 asks that at least 95 % of 50 random reachable targets of the paper arm plan at exit 0
with every promise kept, and that the rest exit 3 with a warning saying why. The targets are
drawn, from a seeded ``np.random.Generator``, as the end-effector positions of uniform joint
states inside the arm's limits with the base held at its start pose (so each has an IK
solution) that keep the task's clearance on the exact (coal) geometry (so none lies inside the
satellite or needs a colliding arm); the arm starts from the config's start pose.

Each target is planned as ``python -m planner.solve --config CONFIG --target X Y Z`` would
(:func:`planner.api.load_problem` with the target, :func:`planner.api.solve_problem`), with the
tolerance ``[objective] attitude_tolerance_deg`` of ``--attitude-tolerance``. Its exit code is
the command line's (0, or 3 when ``result.json`` carries warnings; 2 for an error before the
plan). Every promise is then re-checked from the document: the end effector within 1e-6 m of
the target in the saved motion, the final attitude within the tolerance, the exact clearance
kept on coal's dense samples and the joint limits kept. A plan at exit 0 that breaks one is a
*silent failure*, counted apart. The table of failure reasons groups the warnings of the rest.
One line per target is printed as it finishes, so a partial run still gives a count.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter

import numpy as np

from planner.api import load_problem, solve_problem
from planner.core.data import CONFIG_DIR
from planner.core.errors import PlannerError
from planner.model.kinematics import arm_kinematics

from .common import machine, table

#: The end effector's promise in the saved motion [m].
TARGET_TOLERANCE = 1e-6
#: The default plan's settings (issue 30): the B-spline family, the attitude stage at 0.001 deg.
#: (the shipped config file, found from any working folder).
DEFAULT_CONFIG, DEFAULT_TOLERANCE = str(CONFIG_DIR / "paper_bspline.toml"), 0.001


def draw_targets(problem, count: int, rng: np.random.Generator, batch: int = 64) -> np.ndarray:
    """``count`` reachable targets (count, 3) [m]: FK of uniform joint states keeping clearance.

    The base is held at its start pose; a state counts when every checked pair of the exact
    collision model keeps the task's clearance (``problem.clearance_term``), so the target is
    outside the satellite and reached by a collision-free arm.
    """
    lower, upper = problem.robot.lower, problem.robot.upper
    task, rotation = problem.task, problem.initial_rotation
    term = problem.clearance_term
    out = []
    while len(out) < count:
        theta = rng.uniform(lower, upper, (batch, lower.size))
        if term is not None:
            theta = theta[term.collision.check(theta).min_distance >= task.clearance]
        ee = task.base_position + arm_kinematics(problem.robot, theta, with_base=False,
                                                 with_com=False).ee @ rotation.T
        out.extend(ee[: count - len(out)])
    return np.array(out)


def check_promises(doc: dict, tolerance: float) -> list:
    """The promises the saved plan ``doc`` (result.json) breaks, each named; [] when all kept."""
    broken = []
    ee = np.asarray(doc["trajectory"]["ee_position"][-1]) - np.asarray(doc["ee_target"])
    if float(np.linalg.norm(ee)) > TARGET_TOLERANCE:
        broken.append("target")
    if doc["base_error"]["attitude_deg"] > tolerance:
        broken.append("attitude")
    collision = doc["collision"]
    if collision is None or collision["min_distance"] < min(doc["clearance"],
                                                            collision["clearance"]) - 1e-9:
        broken.append("clearance")
    if not doc["limits"]["within"]:
        broken.append("limits")
    return broken


def reason(warning: str) -> str:
    """A warning line shortened to its kind (the failure table's row)."""
    for key, name in (("final attitude", "attitude above the tolerance"),
                      ("collides", "collision"), ("limits exceeded", "joint limits"),
                      ("not reached", "target not reached"),
                      ("search bound", "outside the search box"),
                      ("rollout", "rollout resolution")):
        if key in warning:
            return name
    return warning.split(":")[0]


def plan_target(config, tolerance, target, seed, workers, generations) -> dict:
    """Plan one target; its exit code, promises broken, warnings, figures and wall time."""
    tic = time.perf_counter()
    try:
        problem = load_problem(config, objective={"attitude_tolerance_deg": tolerance},
                               target_position=[float(v) for v in target])
        result = solve_problem(problem, seed=seed, workers=workers, generations=generations)
    except PlannerError as exc:
        return {"exit": 2, "warnings": [f"error: {exc}"], "broken": [], "wall": 0.0,
                "attitude": np.nan, "miss": np.nan, "F": np.nan}
    doc = result.document
    return {"exit": 3 if doc["warnings"] else 0, "warnings": list(doc["warnings"]),
            "broken": check_promises(doc, tolerance), "wall": time.perf_counter() - tic,
            "attitude": doc["base_error"]["attitude_deg"], "miss": doc["ee_miss"],
            "F": doc["fitness"]}


def plan_options(parser: argparse.ArgumentParser) -> None:
    """The options of the plan's settings: ``--config``, ``--attitude-tolerance``."""
    parser.add_argument("--config", default=DEFAULT_CONFIG,
                        help="config file of the plans (configs/paper_bspline.toml)")
    parser.add_argument("--attitude-tolerance", type=float, default=DEFAULT_TOLERANCE,
                        help=f"[objective] attitude_tolerance_deg ({DEFAULT_TOLERANCE:g})")


def main(argv=None) -> int:
    """Draw the targets, plan each, print one line per target, the summary and the tables."""
    parser = argparse.ArgumentParser(prog="python -m bench.targets", description=__doc__)
    plan_options(parser)
    parser.add_argument("--targets", type=int, default=50, help="random targets (50)")
    parser.add_argument("--draw-seed", type=int, default=0, help="seed of the targets (0)")
    parser.add_argument("--seed", type=int, default=0, help="seed of each plan's search (0)")
    parser.add_argument("--first", type=int, default=0,
                        help="skip the first targets drawn (resume a partial run)")
    parser.add_argument("--generations", type=int, default=None,
                        help="generation budget (the config's)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--quick", action="store_true",
                        help="2 targets, 2 generations: checks that it runs")
    args = parser.parse_args(argv)
    count, generations = (2, 2) if args.quick else (args.targets, args.generations)
    base = load_problem(args.config)
    targets = draw_targets(base, count, np.random.default_rng(args.draw_seed))
    print(f"Machine: {machine()}\n", flush=True)
    rows, results = [], []
    for i, target in enumerate(targets):
        if i < args.first:
            continue
        r = plan_target(args.config, args.attitude_tolerance, target, args.seed, args.workers,
                        generations)
        results.append(r)
        row = [i, " ".join(f"{v:+.3f}" for v in target), r["exit"], f"{r['attitude']:.2e}",
               f"{r['miss']:.1e}", f"{r['F']:.4f}", ", ".join(r["broken"]) or "-",
               f"{r['wall']:.1f}", "; ".join(reason(w) for w in r["warnings"]) or "-"]
        rows.append(row)
        print("target " + " | ".join(str(v) for v in row), flush=True)
    ok = sum(r["exit"] == 0 and not r["broken"] for r in results)
    silent = sum(r["exit"] == 0 and bool(r["broken"]) for r in results)
    unexplained = sum(r["exit"] != 0 and not r["warnings"] for r in results)
    print(f"\n## {len(results)} random reachable targets (draw seed {args.draw_seed}), "
          f"{os.path.basename(args.config)}, "
          f"attitude_tolerance_deg = {args.attitude_tolerance:g}\n")
    print(table(["#", "target [m]", "exit", "attitude [deg]", "EE miss [m]", "F",
                 "promises broken", "wall [s]", "warnings"], rows, align="lllrrrlrl") + "\n")
    print(f"Planned at exit 0 with every promise kept: {ok} of {len(results)} "
          f"({100.0 * ok / max(len(results), 1):.0f} %); silent failures (exit 0, a promise "
          f"broken): {silent}; flagged without a warning: {unexplained}\n")
    reasons = Counter(reason(w) for r in results if r["exit"] != 0 for w in r["warnings"])
    if reasons:
        print(table(["failure reason (warning)", "plans"],
                    [[k, v] for k, v in reasons.most_common()], align="lr"))
    walls = [r["wall"] for r in results if r["exit"] != 2]
    if walls:
        print(f"\nMedian wall time per plan: {np.median(walls):.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
