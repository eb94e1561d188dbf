"""Sweep throughput on Dask: ``python -m bench.sweep [--quick]``.

The same points are planned three ways, one after the other, in one run:

- **direct**: :func:`planner.sweep.plan_point` called point after point in one fresh process
  (spawned like a Dask worker, warmed up by one plan, no Dask), each row written to Parquet as
  the sweep writes it;
- **Dask, 1 worker** and **Dask, 2 workers**: :func:`planner.sweep.run_points` (``client.submit``
  per point, rows written as ``as_completed`` yields them) on a ``LocalCluster`` of that many
  single-threaded processes. The cluster's start and one warm-up plan per worker (the import of
  the planner) are timed apart.

The three ways run interleaved, round after round, and each reports its best round, so that a
burst of load from other processes on a shared machine hits one round, not one way.

Reported: plans per minute, the speed-up of 2 workers over 1 (the target is 1.8 or more on 2
cores) and Dask's overhead per plan, (Dask 1 worker - direct) / direct (the target is 5 % or
less), and the same within the 1-worker rounds alone: the client's wall against the sum of the
plans' own wall on the worker (``wall_s`` of the rows; load from other processes hits both
alike). Every way must give the same F for every point.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from planner.config import load_settings
from planner.grid import parse_grid, point_seed
from planner.sweep import dask_client, plan_point, run_points
from planner.sweep_rows import SweepStore

from .common import machine, table

FULL = {"grid": "box:0.3,0.9,0.9,1.5,0.1714,0.1714:4", "generations": 10, "rounds": 3}
QUICK = {"grid": "box:0.4,0.8,0.9,1.3,0.1714,0.1714:2", "generations": 1, "rounds": 1}


def _direct_loop(settings, targets, seeds, generations, out) -> float:
    store = SweepStore(out)
    store.rows_dir.mkdir(parents=True)
    plan_point(settings, -1, tuple(targets[0]), 0, 0)  # imports and caches, once
    start = time.perf_counter()
    for i, target in enumerate(targets):
        store.write(plan_point(settings, i, tuple(target), seeds[i], generations))
    return time.perf_counter() - start


def _dask_loop(client, settings, grid, seeds, generations, out) -> float:
    store = SweepStore(out)
    store.rows_dir.mkdir(parents=True)
    start = time.perf_counter()
    with tqdm(total=len(grid), disable=True) as progress:
        failures = run_points(client, settings, grid, range(len(grid)), seeds, generations,
                              store, progress)
    assert not failures, failures
    return time.perf_counter() - start


def _warm(client, settings, grid) -> None:
    """One plan on every worker (the import of the planner)."""
    client.gather([client.submit(plan_point, settings, -1, tuple(grid.targets[0]), 0, 0,
                                 pure=False, workers=[w])
                   for w in client.scheduler_info()["workers"]])


def measure(settings, grid, seeds, generations, rounds, tmp) -> dict:
    """Best wall [s] of each way over ``rounds`` interleaved rounds, and the cluster starts."""
    walls = {"direct": [], "one": [], "two": []}
    starts = {}
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(
            ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")))
        clients = {}
        for name, workers in (("one", 1), ("two", 2)):
            begin = time.perf_counter()
            clients[name] = stack.enter_context(dask_client(None, workers))
            _warm(clients[name], settings, grid)
            starts[name] = time.perf_counter() - begin
        for k in range(rounds):
            walls["direct"].append(pool.submit(_direct_loop, settings, grid.targets, seeds,
                                               generations, f"{tmp}/direct{k}").result())
            for name, client in clients.items():
                walls[name].append(_dask_loop(client, settings, grid, seeds, generations,
                                              f"{tmp}/{name}{k}"))
    fits = [SweepStore(f"{tmp}/{name}{k}").read()["F"].to_numpy()
            for name in walls for k in range(rounds)]
    assert all(np.array_equal(fits[0], f) for f in fits[1:]), "F differs between the ways"
    # Within each 1-worker round: the client's wall against the plans' own time on the worker.
    inside = [walls["one"][k] / SweepStore(f"{tmp}/one{k}").read()["wall_s"].sum() - 1.0
              for k in range(rounds)]
    return {name: min(values) for name, values in walls.items()}, starts, min(inside)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.sweep", description=__doc__.split(
        "\n")[0])
    parser.add_argument("--quick", action="store_true", help="4 points of 1 generation, 1 round")
    args = parser.parse_args(argv)
    case = QUICK if args.quick else FULL
    settings = load_settings()
    settings = replace(settings, optimizer=replace(settings.optimizer, polish_evaluations=0))
    grid = parse_grid(case["grid"])
    seeds = [point_seed(0, t) for t in grid.targets]
    generations = case["generations"]
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        best, starts, inside = measure(settings, grid, seeds, generations, case["rounds"], tmp)
    n, direct, one, two = len(grid), best["direct"], best["one"], best["two"]
    rows = [["direct (one process, no Dask)", direct / n, 60 * n / direct],
            [f"Dask, 1 worker (start {starts['one']:.1f} s)", one / n, 60 * n / one],
            [f"Dask, 2 workers (start {starts['two']:.1f} s)", two / n, 60 * n / two]]
    print(f"{n} points of grid {case['grid']}, mspso {generations} generations, no polish; "
          f"best of {case['rounds']} interleaved rounds")
    print(machine())
    print(f"load average (1 min) {load:.1f} before, {os.getloadavg()[0]:.1f} after: other "
          "processes on these cores slow every way, not the same in every round")
    print(table(["way", "s per plan", "plans per minute"], rows))
    print(f"\nspeed-up of 2 workers over 1: {one / two:.2f}x (target >= 1.8)")
    print(f"Dask overhead per plan (1 worker vs direct): {100 * (one - direct) / direct:+.1f} % "
          "(target <= 5 %)")
    print(f"Dask overhead per plan within the 1-worker run (client wall vs the plans' wall on "
          f"the worker): {100 * inside:+.1f} %")
    print("F equal for every point in every way and round")


if __name__ == "__main__":
    main()
