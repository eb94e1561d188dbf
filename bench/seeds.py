"""The 10-seed table: the default search against its alternatives, ``python -m bench.seeds``.

Issue 30 item 4: over 10 seeds the default plan should end within 0.1 % of the best F a thorough
multi-start finds, in at least 9. Each variant plans the config's case (``--config``, with
``[objective] attitude_tolerance_deg`` of ``--attitude-tolerance``) through the planner's own
path (:func:`planner.solve.plan.optimize`, then :func:`planner.results.outcome.finish`: the
numbers ``result.json`` reports) for seeds 0..9, and the table gives per seed its final F, final
and peak base attitude, IK branch class of Theta_d (:func:`planner.solve.branches.branch_key`),
the branches its search visited and its wall time, with the time spent in each stage.

Variants (``--variants``): ``default`` (the pipeline as shipped), ``nobranch`` (the default
without the branch-wise starts of :mod:`planner.solve.branches`), ``cma`` (CMA-ES in place of
the multi-swarm), ``long`` (the multi-swarm with twice its generations).

The reference F is the least final F over every run of every variant printed and over the
multi-start of ``--reference`` (:func:`reference_multistart`: the refine's SLSQP from every
branch class 400 IK seeds find, then the attitude stage from the best distinct ends), so a
seed counts as a success when its F is within 0.1 % of the best plan anything here found.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from planner.api import load_problem
from planner.results.outcome import finish
from planner.solve.branches import branch_key
from planner.solve.observer import Observer
from planner.solve.plan import optimize

from .common import machine, table
from .targets import plan_options

#: A seed succeeds when its final F is within this share of the reference.
SHARE = 1e-3
#: ``name: (optimizer, optimize keyword arguments, generations factor)``.
VARIANTS = {
    "default": ("mspso", {}, 1),
    "nobranch": ("mspso", {"branch_starts": 0}, 1),
    "cma": ("cma", {}, 1),
    "long": ("mspso", {}, 2),
}


class StageTimer(Observer):
    """The wall time [s] of each stage of one run (``search``, ``refine``, ``attitude``, ...)."""

    def __init__(self):
        self.times, self._stage, self._tic = {}, None, None

    def on_stage(self, name, total=None):
        """Close the running stage, start ``name``."""
        self._close()
        self._stage, self._tic = name, time.perf_counter()

    def on_end(self):
        """Close the last stage."""
        self._close()

    def _close(self):
        if self._stage is not None:
            self.times[self._stage] = (self.times.get(self._stage, 0.0)
                                       + time.perf_counter() - self._tic)
            self._stage = None


def run(problem, variant: str, seed: int, workers: int, generations) -> dict:
    """One plan of ``variant``: F, attitudes, branch, branches visited, stage times, wall."""
    optimizer, extra, factor = VARIANTS[variant]
    if generations is None and factor != 1:
        from planner.optimizers import OPTIMIZERS
        generations = factor * OPTIMIZERS[optimizer].params().generations
    timer = StageTimer()
    tic = time.perf_counter()
    plan = optimize(problem, optimizer, seed=seed, workers=workers, generations=generations,
                    observer=timer, **extra)
    outcome = finish(plan)
    timer.on_end()
    theta = outcome.segments[0].theta_final
    visited = None if plan.branches is None else plan.branches.classes
    return {"F": outcome.fitness, "att": outcome.attitude_deg,
            "peak": outcome.base_peak()["attitude_deg"], "theta": theta,
            "branch": branch_key(theta), "visited": visited, "wall": time.perf_counter() - tic,
            "stages": dict(timer.times), "shape": plan.x[:problem.shape_dimension]}


def reference_multistart(problem, seeds: int = 400, ends: int = 6) -> tuple:
    """A thorough multi-start: the refine's SLSQP from every branch class, then the attitude stage.

    ``seeds`` uniform IK seeds with the base held (:func:`planner.solve.branches.branch_classes`)
    give the branch classes at the target; from each class's best member under the neutral
    path shape the refine's SLSQP runs (:data:`planner.solve.refine.PAPER_START_ITERATIONS`
    iterations, as the refine's paper start); the ``ends`` best distinct end classes then
    start the attitude stage (:func:`planner.solve.attitude.attitude_first`). Returns the least
    final F of a plan that keeps every promise (:func:`planner.results.outcome.finish`: on
    target, within the tolerance, collision-free, within the limits), its branch class and
    the number of classes started from.
    """
    from planner.solve.attitude import attitude_first
    from planner.solve.branches import branch_classes, class_starts
    from planner.solve.refine import PAPER_START_ITERATIONS
    from planner.solve.refine import _start as slsqp_start

    neutral = problem.trajectory.neutral_shape()
    starts = class_starts(problem, branch_classes(problem, seeds, np.random.default_rng(12345)),
                          neutral)
    found = {}
    for _, key, theta in starts:
        r = slsqp_start(problem, "branch", np.concatenate([neutral, theta]),
                        PAPER_START_ITERATIONS)
        end = branch_key(r.theta_final)
        if np.isfinite(r.fitness) and (end not in found or r.fitness < found[end].fitness):
            found[end] = r
    best = (np.inf, None, len(starts))
    for r in sorted(found.values(), key=lambda r: r.fitness)[:ends]:
        stage = attitude_first(problem, r.shape, r.theta_final, problem.attitude_tolerance_deg)
        outcome = finish(_plan_of(problem, stage))
        if (outcome.reached and outcome.attitude_deg <= problem.attitude_tolerance_deg
                and outcome.collision_free and outcome.limits.within
                and outcome.fitness < best[0]):
            best = (outcome.fitness, branch_key(stage.theta_final), len(starts))
        print(f"reference: end {branch_key(r.theta_final)} refine F {r.fitness:.6f} -> "
              f"{outcome.fitness:.6f} at {outcome.attitude_deg:.2e} deg", flush=True)
    return best


def _plan_of(problem, refinement):
    from planner.solve.plan import Plan

    x = np.concatenate([refinement.shape, refinement.theta_final])
    return Plan(problem=problem, x=x, optimizer=None, seed=None, optimization=None,
                wall_time_s=0.0, theta_final=refinement.theta_final, refinement=refinement)


def main(argv=None) -> int:
    """Run the variants over the seeds, print the table and the summary."""
    parser = argparse.ArgumentParser(prog="python -m bench.seeds", description=__doc__)
    plan_options(parser)
    parser.add_argument("--seeds", type=int, default=10, help="seeds per variant (10)")
    parser.add_argument("--variants", default="default,nobranch,cma",
                        help=f"comma-separated, of {', '.join(VARIANTS)} (default,nobranch,cma)")
    parser.add_argument("--reference", action="store_true",
                        help="also run the branch-class multi-start for the reference F")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--quick", action="store_true",
                        help="2 seeds, 2 generations, the default variant: checks that it runs")
    args = parser.parse_args(argv)
    variants = ["default"] if args.quick else args.variants.split(",")
    for name in variants:
        if name not in VARIANTS:
            parser.error(f"unknown variant {name!r}: one of {', '.join(VARIANTS)}")
    seeds = range(2 if args.quick else args.seeds)
    generations = 2 if args.quick else None
    problem = load_problem(args.config,
                           objective={"attitude_tolerance_deg": args.attitude_tolerance})
    print(f"Machine: {machine()}\n", flush=True)
    results = {}
    for name in variants:
        for seed in seeds:
            r = results[name, seed] = run(problem, name, seed, args.workers, generations)
            print(f"{name} seed {seed}: F {r['F']:.6f} att {r['att']:.2e} peak "
                  f"{r['peak']:.2f} branch "
                  f"{r['branch']} visited {r['visited']} wall {r['wall']:.1f} "
                  f"stages {({k: round(v, 1) for k, v in r['stages'].items()})}", flush=True)
    reference, where = min((r["F"], "run") for r in results.values())
    if args.reference:
        f, key, classes = reference_multistart(problem, *((40, 1) if args.quick else ()))
        print(f"Multi-start reference: F {f:.6f}, branch {key}, from {classes} classes\n")
        if f < reference:
            reference, where = f, "the multi-start"
    rows = []
    for (name, seed), r in results.items():
        gap = r["F"] / reference - 1.0
        stages = " / ".join(f"{r['stages'].get(k, 0.0):.1f}"
                            for k in ("search", "refine", "attitude"))
        rows.append([name, seed, f"{r['F']:.6f}", f"{100 * gap:.3f}", f"{r['att']:.2e}",
                     f"{r['peak']:.2f}", " ".join(f"{v:+d}" for v in r["branch"]),
                     "-" if r["visited"] is None else r["visited"], f"{r['wall']:.1f}",
                     stages])
    print(f"\n## {len(seeds)} seeds, {os.path.basename(args.config)}, attitude_tolerance_deg = "
          f"{args.attitude_tolerance:g}, {args.workers} workers\n")
    print(table(["variant", "seed", "final F", "above reference [%]", "final attitude [deg]",
                 "peak attitude [deg]", "branch (q1 s2 q3 q4)", "branches visited",
                 "wall [s]", "search / refine / attitude [s]"], rows,
                align="lrrrrrlrrl") + "\n")
    print(f"Reference F = {reference:.6f} (least of {where})\n")
    summary = []
    for name in variants:
        rs = [results[name, s] for s in seeds]
        hits = sum(r["F"] <= reference * (1 + SHARE) for r in rs)
        median_f = statistics.median(r["F"] for r in rs)
        summary.append([name, f"{hits} of {len(rs)}", f"{median_f:.6f}",
                        f"{statistics.median(r['wall'] for r in rs):.1f}"])
    base = statistics.median(results["default", s]["wall"] for s in seeds) \
        if "default" in variants else None
    for row in summary:
        row.append("-" if base is None else f"{float(row[3]) / base:.2f}")
    print(table(["variant", "within 0.1 % of the reference", "median F", "median wall [s]",
                 "wall / default's"], summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
