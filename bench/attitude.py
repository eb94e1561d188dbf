"""Final attitude reached vs B-spline control points K: ``python -m bench.attitude [--quick]``.

The paper's case (``configs/paper.toml``, exact reach, clearance 20 mm) with the B-spline
family of K free control points per joint and, for comparison, the paper's family: the
attitude-first stage (:mod:`planner.solve.attitude`, tolerance 0.001 deg) from the straight line
with
the paper's Theta_d (no swarm, so the figure is the local stage's alone). Per row: the final
attitude change, the end-effector miss, the peak rate and acceleration over their limits on
2001 samples, the exact (coal) closest approach on 2001 samples, the rest of F (the base
position error term) and the wall time of the stage.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from planner.api import load_problem
from planner.config.assemble import build_problem
from planner.config.files import PAPER_CONFIG
from planner.problem.objective import attitude_degrees
from planner.solve.attitude import attitude_first

from .common import machine, table

TOLERANCE_DEG = 0.001


def _row(label, problem):
    problem = dataclasses.replace(problem, attitude_tolerance_deg=TOLERANCE_DEG)
    start = time.perf_counter()
    found = attitude_first(problem, problem.trajectory.neutral_shape(), problem.ik.joints,
                           TOLERANCE_DEG)
    wall = time.perf_counter() - start
    ev = problem.evaluate_path(found.shape[None], found.theta_final[None])
    t = np.linspace(0.0, problem.task.duration, 2001)
    _, rate, acc = problem.trajectory.evaluate(found.shape[None], t,
                                               theta_final=found.theta_final[None])
    over = max((np.abs(rate[0]) / problem.task.rate_limit).max(),
               (np.abs(acc[0]) / problem.task.acceleration_limit).max())
    clear = problem.clearance_term.check_path(problem.trajectory, found.shape,
                                              theta_final=found.theta_final)
    return [label, problem.dimension, f"{attitude_degrees(ev.terms['attitude'][0]):.2e}",
            f"{found.miss:.1e}", f"{over:.3f}", f"{clear.min_distance * 1e3:.1f}",
            f"{ev.terms['position'][0] / problem.weights['position']:.3f}", f"{wall:.1f}"]


def main(argv=None) -> int:
    """Print the table (markdown)."""
    parser = argparse.ArgumentParser(prog="python -m bench.attitude", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="K = 2 only: checks that it runs")
    args = parser.parse_args(argv)
    paper = load_problem(PAPER_CONFIG)
    rows = [] if args.quick else [_row("paper family", paper)]
    for k in (2,) if args.quick else (1, 2, 3, 4, 6, 8):
        problem = build_problem(paper.robot, paper.task, trajectory="bspline",
                                trajectory_options={"control_points": k})
        rows.append(_row(f"bspline K={k}", problem))
    print(machine())
    print(table(["family", "D", "attitude [deg]", "EE miss [m]", "peak / limit",
                 "closest [mm]", "position term", "wall [s]"], rows, "lrrrrrrr"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
