"""The paper family's least final attitude per IK branch: ``python -m bench.branches [--quick]``.

Issue 11 asks, on the paper case (``configs/paper.toml``: exact reach, paper weights and
limits, 20 mm clearance), for a plan ending within 1 deg of base attitude and 25 mm of base
position. This benchmark searches the paper family for one beyond the default pipeline's local
stage. Kinematic IK with the base held (:func:`planner.model.ik.fixed_base_ik`) runs from uniform
seeds in the joint box; the solutions are sorted into branch classes by the quadrants of
joints 1, 3 and 4 and the sign of joint 2 (:func:`planner.solve.branches.branch_classes`). From
each class the neutral path (shape 0) to the member with the least F (its Theta_d put on the
target by the plan's own reach iteration) starts the attitude stage's least-attitude phase
(:func:`planner.solve.attitude.least_attitude`: reach, limits and clearance as constraints,
no F).

Per class, the start's F and the phase's end are printed: attitude, base position, F, whether
it is admissible (on target to 1e-6 m, F's rate, acceleration and clearance terms zero, and
collision-free on coal's 2001 samples) and the wall time. The summary counts the classes whose
end is admissible within 1 deg and 25 mm (docs/paper-notes.md, "The base attitude with the
clearance").
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from planner.api import load_problem
from planner.config.files import PAPER_CONFIG
from planner.problem.objective import attitude_degrees
from planner.solve.attitude import least_attitude
from planner.solve.branches import branch_classes

from .common import machine, table

#: The issue's bounds: final base attitude change [deg] and base position error [m].
ATTITUDE_DEG, POSITION = 1.0, 0.025


def _start(problem, members: np.ndarray):
    """The neutral path to the class member with the least F: (shape, Theta_d, F) or None."""
    neutral = problem.trajectory.neutral_shape()
    ev = problem.evaluate(np.column_stack([np.tile(neutral, (len(members), 1)), members]))
    ok = np.isfinite(ev.fitness) & (ev.reach_miss <= 1e-6)
    if not ok.any():
        return None
    j = np.flatnonzero(ok)[np.argmin(ev.fitness[ok])]
    return neutral, ev.theta_final[j], float(ev.fitness[j])


def _row(problem, key, members):
    """The table row of one branch class and whether its end meets the issue's bounds."""
    label = " ".join(f"{v:+d}" for v in key)
    start = _start(problem, members)
    if start is None:
        return [label, len(members), "no reach", "", "", "", "", ""], False
    shape, theta, f0 = start
    tic = time.perf_counter()
    y = least_attitude(problem, shape, theta)
    wall = time.perf_counter() - tic
    m = problem.shape_dimension
    ev = problem.evaluate_path(y[None, :m], y[None, m:])
    degrees = float(attitude_degrees(ev.terms["attitude"][0]))
    position = float(np.linalg.norm(ev.position_error[0]))
    clear = problem.clearance_term.check_path(problem.trajectory, y[:m], theta_final=y[m:])
    admissible = bool(ev.reach_miss[0] <= 1e-6 and clear.min_distance > 0.0
                      and all(ev.terms[k][0] == 0.0 for k in ("rate", "acceleration",
                                                              "clearance")))
    meets = admissible and degrees <= ATTITUDE_DEG and position <= POSITION
    return [label, len(members), f"{f0:.2f}", f"{degrees:.3f}", f"{position * 1e3:.1f}",
            f"{float(ev.fitness[0]):.3f}", "yes" if admissible else "no", f"{wall:.1f}"], meets


def main(argv=None) -> int:
    """Print the table (markdown) and the summary."""
    parser = argparse.ArgumentParser(prog="python -m bench.branches", description=__doc__)
    parser.add_argument("--seeds", type=int, default=400, help="IK seeds (400)")
    parser.add_argument("--quick", action="store_true",
                        help="40 seeds, the 2 most populated classes: checks that it runs")
    args = parser.parse_args(argv)
    problem = load_problem(PAPER_CONFIG)
    classes = branch_classes(problem, 40 if args.quick else args.seeds,
                             np.random.default_rng(0))
    order = sorted(classes, key=lambda k: -len(classes[k]))[:2 if args.quick else None]
    rows, meets = [], 0
    for key in order:
        row, ok = _row(problem, key, classes[key])
        rows.append(row)
        meets += ok
    rows.sort(key=lambda r: float(r[3]) if r[3] and np.isfinite(float(r[3])) else np.inf)
    print(machine())
    print(table(["class (q1 s2 q3 q4)", "members", "start F", "attitude [deg]",
                 "base position [mm]", "F", "admissible", "wall [s]"], rows))
    print(f"\n{len(order)} branch classes, {sum(r[2] != 'no reach' for r in rows)} reach from "
          f"the neutral path; {meets} end admissible within {ATTITUDE_DEG:g} deg and "
          f"{POSITION * 1e3:g} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
