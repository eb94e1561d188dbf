"""Sweep throughput on Dask: ``python -m bench.sweep [--quick]``.

The same points are planned three ways, one after the other, in one run:

- **direct**: :func:`planner.sweep.plan_point` called in this process, point after point, each
  row written to Parquet as the sweep writes it;
- **Dask, 1 worker** and **Dask, 2 workers**: :func:`planner.sweep.run_points` (``client.submit``
  per point, rows written as ``as_completed`` yields them) on a ``LocalCluster`` of that many
  single-threaded processes. The cluster's start and one warm-up plan per worker (the import of
  the planner) are timed apart.

Reported: plans per minute, the speed-up of 2 workers over 1 (the target is 1.8 or more on 2
cores) and Dask's overhead per plan, (Dask 1 worker - direct) / direct (the target is 5 % or
less). Every way must give the same F for every point.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from planner.config import load_settings
from planner.grid import parse_grid, point_seed
from planner.sweep import dask_client, plan_point, run_points
from planner.sweep_rows import SweepStore

from .common import machine, table

FULL = {"grid": "box:0.3,0.9,0.9,1.5,0.1714,0.1714:4", "generations": 10}
QUICK = {"grid": "box:0.4,0.8,0.9,1.3,0.1714,0.1714:2", "generations": 1}


def _direct(settings, grid, seeds, generations, out) -> float:
    store = SweepStore(out)
    store.rows_dir.mkdir(parents=True)
    start = time.perf_counter()
    for i, target in enumerate(grid.targets):
        store.write(plan_point(settings, i, tuple(target), seeds[i], generations))
    return time.perf_counter() - start


def _dask(settings, grid, seeds, generations, out, workers) -> tuple:
    """``(wall of the points, start of the cluster + warm-up)`` [s]."""
    store = SweepStore(out)
    store.rows_dir.mkdir(parents=True)
    start = time.perf_counter()
    with dask_client(None, workers) as client:
        warm = [client.submit(plan_point, settings, -1, tuple(grid.targets[0]), 0, 0,
                              pure=False, workers=[w]) for w in client.scheduler_info()["workers"]]
        client.gather(warm)
        ready = time.perf_counter()
        with tqdm(total=len(grid), disable=True) as progress:
            failures = run_points(client, settings, grid, range(len(grid)), seeds, generations,
                                  store, progress)
        done = time.perf_counter()
    assert not failures, failures
    return done - ready, ready - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.sweep", description=__doc__.split(
        "\n")[0])
    parser.add_argument("--quick", action="store_true", help="4 points of 1 generation")
    args = parser.parse_args(argv)
    case = QUICK if args.quick else FULL
    settings = load_settings()
    settings = replace(settings, optimizer={**settings.optimizer, "polish_evaluations": 0})
    grid = parse_grid(case["grid"])
    seeds = [point_seed(0, t) for t in grid.targets]
    generations = case["generations"]
    plan_point(settings, -1, tuple(grid.targets[0]), 0, 0)  # imports and caches, once
    with tempfile.TemporaryDirectory() as tmp:
        direct = _direct(settings, grid, seeds, generations, f"{tmp}/direct")
        one, start1 = _dask(settings, grid, seeds, generations, f"{tmp}/one", 1)
        two, start2 = _dask(settings, grid, seeds, generations, f"{tmp}/two", 2)
        fits = [SweepStore(f"{tmp}/{name}").read()["F"].to_numpy()
                for name in ("direct", "one", "two")]
    assert all(np.array_equal(fits[0], f) for f in fits[1:]), "F differs between the ways"
    n = len(grid)
    rows = [["direct (this process)", direct / n, 60 * n / direct],
            [f"Dask, 1 worker (start {start1:.1f} s)", one / n, 60 * n / one],
            [f"Dask, 2 workers (start {start2:.1f} s)", two / n, 60 * n / two]]
    print(f"{n} points of grid {case['grid']}, mspso {generations} generations, no polish")
    print(machine())
    print(table(["way", "s per plan", "plans per minute"], rows))
    print(f"\nspeed-up of 2 workers over 1: {one / two:.2f}x (target >= 1.8)")
    print(f"Dask overhead per plan (1 worker vs direct): {100 * (one - direct) / direct:+.1f} % "
          "(target <= 5 %)")
    print("F equal for every point in all three ways")


if __name__ == "__main__":
    main()
