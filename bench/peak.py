"""The peak base attitude against t_f and the final attitude: ``python -m bench.peak [--quick]``.

The paper case with the B-spline family (``configs/paper_bspline.toml``) and
``[objective] attitude_tolerance_deg = 0.001``, at each t_f of ``--durations``: the least
``[objective] peak_attitude_deg`` X that plans at exit 0, found by bisection on X (in log
space, to a relative ``--resolution``). The swarm and the refine do not depend on X (F has no
peak term), so they run once per t_f; each X then runs the attitude stage
(:func:`planner.solve.attitude.attitude_first`) from the refined plan, exactly as
``python -m planner.solve`` does with the key set, and the plan is finished and judged as the
command line judges it (exit 0: no warning in its result document). Each X is judged twice:
at the fixed t_f, and retimed to its minimum-time duration (``[task] duration = "min"``, the
same path: the base motion, and so the peak and the final attitude, depend on the path only).

One CSV row per (t_f, X) tried: the nominal t_f, the mode (``fixed`` or ``min``), the executed
duration, X, the dense peak of the saved motion (result.json's ``base_peak``,
:func:`planner.results.outcome.dense_base_peak`), the final attitude, the exit code and its
warnings. ``--figure`` draws it
(:func:`viz.peak.tradeoff_figure`): the least X against the duration, and the final attitude
against the peak. ``--quick``: t_f = 8 s, 2 generations, X in {5.3, 2.65}, one bisection step,
written to ``peak-quick.csv`` and ``.png`` in the working folder.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import time
from pathlib import Path

import numpy as np

from planner.api import load_problem
from planner.config.files import CONFIG_DIR
from planner.results.document import result_document
from planner.results.outcome import finish
from planner.solve.attitude import attitude_first
from planner.solve.mintime import retime
from planner.solve.plan import optimize

from .common import machine, table

#: The paper case's B-spline config (the issue's "paper case").
CONFIG = CONFIG_DIR / "paper_bspline.toml"
#: Where the full run writes its CSV and figure (``--quick``: peak-quick.csv / .png here).
DOCS = Path(__file__).resolve().parent.parent / "docs"
#: ``[objective] attitude_tolerance_deg`` of every plan [deg].
TOLERANCE_DEG = 0.001
#: The bracket of the bisection on X [deg]: the upper end is the swarm's plan's peak on the
#: paper case (about 5.3 deg), the lower end a bound no plan of the paper case keeps.
BRACKET = (0.25, 6.0)
#: Columns of the CSV.
COLUMNS = ("duration_nominal", "mode", "duration", "peak_bound_deg", "peak_deg",
           "final_attitude_deg", "exit", "wall_s", "warnings")


def _searched(duration: float, generations, seed: int):
    """The refined plan at t_f = ``duration`` (no attitude stage) and its problem."""
    base = load_problem(CONFIG, duration=duration)
    plan = optimize(dataclasses.replace(base, attitude_tolerance_deg=None), seed=seed,
                    generations=generations, workers=1)
    return base, plan


def _judge(base, plan, bound: float) -> list:
    """The rows of one X: the attitude stage from ``plan``, finished at t_f and at min time."""
    m = base.shape_dimension
    problem = dataclasses.replace(base, attitude_tolerance_deg=TOLERANCE_DEG,
                                  peak_attitude_deg=float(bound))
    start = time.perf_counter()
    found = attitude_first(problem, plan.x[:m], plan.theta_final, TOLERANCE_DEG)
    wall = time.perf_counter() - start
    x = np.concatenate([found.shape, found.theta_final])
    rows = []
    for mode in ("fixed", "min"):
        timed = dataclasses.replace(problem, minimum_time=None if mode == "fixed" else "min")
        timed, law = retime(timed, x, found.theta_final)
        final = dataclasses.replace(plan, problem=timed, x=x, theta_final=found.theta_final,
                                    refinement=found, retiming=law)
        outcome = finish(final)
        warnings = result_document(final, outcome, searched=problem)["warnings"]
        peak = outcome.base_peak()["attitude_deg"]
        end = outcome.segments[-1]
        rows.append({"duration_nominal": base.task.duration, "mode": mode,
                     "duration": end.start_time + end.duration, "peak_bound_deg": bound,
                     "peak_deg": peak, "final_attitude_deg": outcome.attitude_deg,
                     "exit": 3 if warnings else 0, "wall_s": wall,
                     "warnings": " | ".join(warnings)})
    return rows


def least_bound(duration: float, generations=None, seed: int = 0, resolution: float = 0.02,
                bracket=BRACKET, steps: int | None = None) -> list:
    """Every row tried at t_f = ``duration`` while bisecting X (see the module docstring).

    The bisection keeps ``lo`` failing and ``hi`` planning at exit 0 at the fixed t_f; it
    stops when ``hi / lo <= 1 + resolution`` or after ``steps`` bisections.
    """
    base, plan = _searched(duration, generations, seed)
    rows = []

    def ok(bound):
        tried = _judge(base, plan, bound)
        rows.extend(tried)
        return tried[0]["exit"] == 0
    lo, hi = bracket
    if not ok(hi):
        return rows
    if ok(lo):
        return rows
    count = 0
    while hi / lo > 1.0 + resolution and (steps is None or count < steps):
        mid = float(np.sqrt(lo * hi))
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
        count += 1
    return rows


def summary(rows: list) -> list:
    """Per (t_f, mode): the least X at exit 0, its peak, final attitude and duration."""
    out = []
    for key in sorted({(r["duration_nominal"], r["mode"]) for r in rows}):
        kept = [r for r in rows if (r["duration_nominal"], r["mode"]) == key and r["exit"] == 0]
        best = min(kept, key=lambda r: r["peak_bound_deg"]) if kept else None
        out.append([f"{key[0]:g}", key[1],
                    "-" if best is None else f"{best['duration']:.3f}",
                    "-" if best is None else f"{best['peak_bound_deg']:.4g}",
                    "-" if best is None else f"{best['peak_deg']:.4g}",
                    "-" if best is None else f"{best['final_attitude_deg']:.2g}"])
    return out


def write_csv(rows: list, path) -> Path:
    """The rows as CSV (:data:`COLUMNS`)."""
    path = Path(path)
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k])
                             for k in COLUMNS})
    return path


def main(argv=None) -> int:
    """Run the sweep, print the table, write the CSV (and the figure)."""
    parser = argparse.ArgumentParser(prog="python -m bench.peak", description=__doc__.split(
        "\n")[0])
    parser.add_argument("--quick", action="store_true", help="t_f = 8 s, 2 generations")
    parser.add_argument("--durations", type=float, nargs="+", default=[6.0, 8.0, 12.0],
                        help="nominal t_f [s] (default: 6 8 12)")
    parser.add_argument("--resolution", type=float, default=0.02,
                        help="relative resolution of the least X (default: 0.02)")
    parser.add_argument("--csv", default=None,
                        help="the rows' CSV (default: docs/peak-tradeoff.csv)")
    parser.add_argument("--figure", default=None,
                        help="the trade-off figure (default: docs/peak-tradeoff.png)")
    args = parser.parse_args(argv)
    stem = Path("peak-quick") if args.quick else DOCS / "peak-tradeoff"
    args.csv = args.csv or stem.with_suffix(".csv")
    args.figure = args.figure or stem.with_suffix(".png")
    rows = []
    if args.quick:
        rows = least_bound(8.0, generations=2, bracket=(2.65, 5.3), steps=1)
    else:
        for duration in args.durations:
            rows += least_bound(duration, resolution=args.resolution)
            write_csv(rows, args.csv)  # each t_f's rows as soon as they are in
    write_csv(rows, args.csv)
    print(machine())
    print(table(["t_f nominal [s]", "mode", "t_f [s]", "least X [deg]", "peak [deg]",
                 "final [deg]"], summary(rows)))
    from viz.peak import write_tradeoff

    write_tradeoff(rows, args.figure)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
