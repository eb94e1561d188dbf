"""Minimum time, TOPP-RA against the uniform scale: ``python -m bench.mintime [--quick]``.

The paper case and the Panda (``--robot panda``), planned with ``[task] duration = "min"`` at
the config's budgets and seed (``--quick``: 2 generations, seed 1). Per row: t_f of the
time-optimal law (TOPP-RA along the planned path, :func:`planner.solve.mintime.time_optimal`)
and of the uniform scale of the same path (``duration = "min-uniform"``,
:func:`planner.solve.mintime.minimum_duration`), the peak rate and acceleration over their
limits on the law's dense grid, the share of the motion at >= 95 % of some limit (the uniform
scale touches one at one instant), how far the real-time rollout along the law ends from the
8 s plan's base pose, and the time TOPP-RA took.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from planner.api import load_problem, solve_problem
from planner.config.files import CONFIG_DIR, PAPER_CONFIG
from planner.dynamics.rollout import Discretization, rollout
from planner.paths.retiming import IntervalTime, path_states
from planner.solve.mintime import minimum_duration, time_optimal

from .common import attitude_error, machine, table


def _row(label, robot, quick: bool):
    # the arm's config over the paper's method (the paper family), as measured in docs/attitude.md
    config = PAPER_CONFIG if robot is None else CONFIG_DIR / f"{robot}.toml"
    problem = dataclasses.replace(load_problem(config, robot=robot), minimum_time="min")
    plan = solve_problem(problem, workers=1, **({"generations": 2, "seed": 1} if quick else {}))
    seg = plan.outcome.segments[0]
    task = problem.task
    start = time.perf_counter()
    time_optimal(problem.trajectory, seg.shape, task.rate_limit, task.acceleration_limit,
                 seg.theta_final)
    wall = time.perf_counter() - start
    law = seg.retiming
    uniform = minimum_duration(problem.trajectory, seg.shape, task.rate_limit,
                               task.acceleration_limit, seg.theta_final)
    _, s, sd, sdd = law.dense()
    _, rate, acc = path_states(seg.trajectory, seg.shape, seg.theta_final, s, sd, sdd)
    rate, acc = np.abs(rate) / task.rate_limit, np.abs(acc) / task.acceleration_limit
    active = np.mean(np.maximum(rate, acc).max(axis=1) >= 0.95)
    rot0, pos0 = problem.initial_rotation, np.asarray(task.base_position)
    ends = seg.theta_final[None]
    nominal = rollout(problem.robot, problem.trajectory, seg.shape[None], rot0, pos0,
                      problem.discretization, theta_final=ends)
    retimed = rollout(problem.robot, IntervalTime(seg.trajectory, law), seg.shape[None], rot0,
                      pos0, Discretization(law.intervals, problem.discretization.order),
                      theta_final=ends)
    d_pos = np.abs(retimed.final_position - nominal.final_position).max()
    d_rot = attitude_error(retimed.final_rotation[0], nominal.final_rotation[0])
    return [label, f"{law.duration:.3f}", f"{uniform:.3f}", f"{law.duration / uniform:.3f}",
            f"{rate.max():.6f}", f"{acc.max():.6f}", f"{active:.2f}", f"{d_pos:.1e}",
            f"{d_rot:.1e}", f"{wall:.2f}"]


def main(argv=None) -> int:
    """Print the table (markdown)."""
    parser = argparse.ArgumentParser(prog="python -m bench.mintime", description=__doc__)
    parser.add_argument("--quick", action="store_true",
                        help="2 generations, seed 1: checks that it runs")
    args = parser.parse_args(argv)
    rows = [_row("paper", None, args.quick), _row("panda", "panda", args.quick)]
    print(machine())
    print(table(["case", "t_f TOPP-RA [s]", "t_f uniform [s]", "ratio", "peak rate / limit",
                 "peak acc / limit", "share at a limit", "base dpos [m]", "base drot [rad]",
                 "TOPP-RA [s]"], rows, "lrrrrrrrrr"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
