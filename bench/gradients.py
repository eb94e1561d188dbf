"""Cost of a gradient vs one evaluation: ``python -m bench.gradients [--quick]``.

For the paper's case (``configs/paper.toml``, exact reach) with the paper's family and the
B-spline family (K = 4), at the path variables y = [neutral shape, the paper's Theta_d]: the
wall time of one :func:`planner.problem.gradients.path_outputs` row (one rollout and F), of the
central-difference Jacobian (one batch of 2D + 1 rows) and of the forward-difference one
(D + 1 rows). The ratio is what a gradient costs in evaluations; batching makes it far below
2D + 1. Timings interleaved round by round, best of the rounds.
"""

from __future__ import annotations

import argparse

import numpy as np

from planner.api import load_problem
from planner.config.files import PAPER_CONFIG
from planner.core.numdiff import central_differences, forward_differences
from planner.problem.gradients import path_outputs

from .common import machine, table, timings


def _problems():
    paper = load_problem(PAPER_CONFIG)
    yield "paper", paper
    from planner.config.assemble import build_problem

    yield "bspline K=4", build_problem(paper.robot, paper.task, trajectory="bspline",
                                       trajectory_options={"control_points": 4})


def main(argv=None) -> int:
    """Print the table (markdown)."""
    parser = argparse.ArgumentParser(prog="python -m bench.gradients", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="2 rounds: checks that it runs")
    args = parser.parse_args(argv)
    rounds = 2 if args.quick else 15
    rows = []
    for name, problem in _problems():
        y = np.concatenate([problem.trajectory.neutral_shape(), problem.ik.joints])

        def outputs(r, problem=problem):
            return path_outputs(problem, r)

        one = min(timings(lambda: outputs(y[None]), rounds, 3))
        central = min(timings(lambda: central_differences(outputs, y), rounds))
        forward = min(timings(lambda: forward_differences(outputs, y), rounds))
        rows.append([name, y.size, f"{one * 1e3:.2f}", f"{central * 1e3:.2f}",
                     f"{central / one:.1f}", 2 * y.size + 1, f"{forward * 1e3:.2f}",
                     f"{forward / one:.1f}", y.size + 1])
    print(machine())
    print(table(["family", "D", "1 eval [ms]", "central [ms]", "central / eval", "rows",
                 "forward [ms]", "forward / eval", "rows"], rows, "lrrrrrrrr"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
