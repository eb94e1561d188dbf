"""Sweep throughput on Dask: ``python -m bench.sweep [--quick]``.

The same points are planned three ways, in one run, on two ``LocalCluster`` s started (and
warmed up by one plan per worker) before any timing; their start is reported apart:

- **direct**: one task on the 1-worker cluster that calls :func:`planner.cli.sweep.plan_point`
point
  after point and writes each row, timed inside the task: the same process, environment (one
  BLAS thread) and warm caches as the Dask way, without a task per point;
- **Dask, 1 worker** and **Dask, 2 workers**: :func:`planner.cli.sweep.run_points` as the sweep
runs
  it (``client.submit`` per point, rows written by the client as ``as_completed`` yields them).

The ways run in rounds, in alternating order (direct, 1, 2, then 2, 1, direct, ...), and every
ratio is taken within a round, then the median over the rounds: load from other processes that
changes between rounds then hits the two sides of a ratio alike. Each way also counts CPU
seconds (``getrusage`` of the worker processes and of this process, which holds the client and
the schedulers), which the load does not inflate.

Reported: plans per minute, the speed-up of 2 workers over 1 (the target is 1.8 or more on 2
cores) and Dask's overhead per plan against the direct call (the target is 5 % or less), in
wall time and in CPU time. On a shared machine the wall speed-up is capped by the cores the
other processes leave (the second worker competes with them for a core): the cores each way got
(its workers' CPU seconds over its wall) are printed beside it, with the load average, and the
speed-up a core per worker would give, 2 x (busy time per worker, 2 over 1) / (CPU per plan, 2
over 1). The table's columns are medians per way, the ratios medians of per-round ratios: under
a changing load the two differ. Every way must give the same F for every point.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import statistics
import tempfile
import time
from dataclasses import replace

import numpy as np
from tqdm import tqdm

from planner.cli.sweep import dask_client, plan_point, run_points
from planner.config.files import PAPER_CONFIG, load_settings
from planner.sweep.grid import parse_grid, point_seed
from planner.sweep.rows import SweepStore

from .common import machine, table

FULL = {"grid": "box:0.3,0.9,0.9,1.5,0.1714,0.1714:4", "generations": 5, "rounds": 3}
QUICK = {"grid": "box:0.4,0.8,0.9,1.3,0.1714,0.1714:2", "generations": 1, "rounds": 2}
WAYS = ("direct", "one", "two")
LABELS = {"direct": "direct (one task, a loop of plan_point)", "one": "Dask, 1 worker",
          "two": "Dask, 2 workers"}


def _process_cpu() -> float:
    """CPU seconds of this process so far (all its threads)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _direct_loop(settings, targets, seeds, generations, out) -> float:
    """Plan the targets one after the other in this process, writing rows; the wall [s]."""
    store = SweepStore(out)
    store.rows_dir.mkdir(parents=True)
    start = time.perf_counter()
    for i, target in enumerate(targets):
        store.write(plan_point(settings, i, tuple(target), seeds[i], generations))
    return time.perf_counter() - start


def _warm(client, settings, grid) -> None:
    """One plan on every worker (the import of the planner, caches)."""
    client.gather([client.submit(plan_point, settings, -1, tuple(grid.targets[0]), 0, 0,
                                 pure=False, workers=[w])
                   for w in client.scheduler_info()["workers"]])


def _cpu_now(clients) -> float:
    """CPU seconds so far of this process and of every worker of ``clients``."""
    return _process_cpu() + sum(sum(c.run(_process_cpu).values()) for c in clients)


def _background(clients, seconds: float = 3.0) -> float:
    """CPU seconds per second the idle clusters use (heartbeats, event loops)."""
    before, start = _cpu_now(clients), time.perf_counter()
    time.sleep(seconds)
    return (_cpu_now(clients) - before) / (time.perf_counter() - start)


def _run_way(name, client, settings, grid, seeds, generations, out) -> dict:
    """Run one way once; its wall [s] and CPU seconds of the workers and of this process."""
    workers_before, own_before = sum(client.run(_process_cpu).values()), _process_cpu()
    start = time.perf_counter()
    if name == "direct":
        wall = client.submit(_direct_loop, settings, grid.targets, seeds, generations, out,
                             pure=False).result()
    else:
        store = SweepStore(out)
        store.rows_dir.mkdir(parents=True)
        with tqdm(total=len(grid), disable=True) as progress:
            failures = run_points(client, settings, grid, range(len(grid)), seeds,
                                  generations, store, progress)
        assert not failures, failures
        wall = time.perf_counter() - start
    own = _process_cpu() - own_before
    workers = sum(client.run(_process_cpu).values()) - workers_before
    plans_wall = SweepStore(out).read()["wall_s"].sum()
    count = 1 if name == "direct" else len(client.scheduler_info()["workers"])
    return {"wall": wall, "cpu_all": workers + own, "cores": workers / wall,
            "plans_wall": plans_wall, "busy": plans_wall / (count * wall)}


def measure(settings, grid, seeds, generations, rounds, tmp) -> tuple:
    """Every way in ``rounds`` rounds of alternating order; the runs and the cluster starts."""
    runs = {name: [] for name in WAYS}
    starts = {}
    with contextlib.ExitStack() as stack:
        clients = {}
        for name, workers in (("one", 1), ("two", 2)):
            begin = time.perf_counter()
            clients[name] = stack.enter_context(dask_client(None, workers))
            _warm(clients[name], settings, grid)
            starts[name] = time.perf_counter() - begin
        background = _background([clients["one"], clients["two"]])
        clients["direct"] = clients["one"]
        for k in range(rounds):
            for name in WAYS if k % 2 == 0 else WAYS[::-1]:
                run = _run_way(name, clients[name], settings, grid, seeds, generations,
                               f"{tmp}/{name}{k}")
                # the clusters' idle chatter over this run's wall is not this way's cost
                run["cpu"] = run["cpu_all"] - background * run["wall"]
                runs[name].append(run)
    fits = [SweepStore(f"{tmp}/{name}{k}").read()["F"].to_numpy()
            for name in WAYS for k in range(rounds)]
    assert all(np.array_equal(fits[0], f) for f in fits[1:]), "F differs between the ways"
    starts["background"] = background
    return runs, starts


def _ratio(runs, a, b, key) -> tuple:
    """Median, min and max over the rounds of ``runs[a][k][key] / runs[b][k][key]``."""
    values = [x[key] / y[key] for x, y in zip(runs[a], runs[b])]
    return statistics.median(values), min(values), max(values)


def report(case, runs, starts, loads) -> None:
    """Print the table and the ratios."""
    n = len(parse_grid(case["grid"]))
    rounds = len(runs["direct"])
    print(f"{n} points of grid {case['grid']}, mspso {case['generations']} generations, no "
          f"polish, no refine; {rounds} rounds of the three ways in alternating order, medians "
          "over rounds")
    print(machine())
    print(f"load average (1 min) {loads[0]:.1f} before, {loads[1]:.1f} after; the idle "
          f"clusters use {100 * starts['background']:.1f} % of a core (subtracted from the CPU "
          "columns)")
    rows = []
    for name in WAYS:
        wall = statistics.median(r["wall"] for r in runs[name])
        start = f" (start {starts[name]:.1f} s)" if name in ("one", "two") else ""
        rows.append([LABELS[name] + start,
                     wall / n, 60 * n / wall,
                     statistics.median(r["cpu"] for r in runs[name]) / n,
                     statistics.median(r["cores"] for r in runs[name])])
    print(table(["way", "s per plan", "plans per minute", "CPU s per plan", "cores got"], rows))
    speed = _ratio(runs, "one", "two", "wall")
    cores = _ratio(runs, "two", "one", "cores")
    cpu_two = _ratio(runs, "two", "one", "cpu")
    busy = _ratio(runs, "two", "one", "busy")
    print(f"\nspeed-up of 2 workers over 1: {speed[0]:.2f}x wall (rounds {speed[1]:.2f}-"
          f"{speed[2]:.2f}; target >= 1.8), where the 2 workers got {cores[0]:.2f}x the cores "
          f"of the 1 worker from the machine; CPU per plan with 2 workers / with 1: "
          f"{cpu_two[0]:.3f}, time inside a plan per worker with 2 / with 1: {busy[0]:.3f}; "
          f"so with a core per worker (at the CPU per plan measured here): 2 x {busy[0]:.3f} / "
          f"{cpu_two[0]:.3f} = {2 * busy[0] / cpu_two[0]:.2f}x")
    wall = _ratio(runs, "one", "direct", "wall")
    cpu = _ratio(runs, "one", "direct", "cpu")
    inside = statistics.median(r["wall"] / r["plans_wall"] for r in runs["one"])
    print(f"Dask overhead per plan (1 worker vs direct): {100 * (wall[0] - 1):+.1f} % wall "
          f"(rounds {100 * (wall[1] - 1):+.1f} to {100 * (wall[2] - 1):+.1f}), "
          f"{100 * (cpu[0] - 1):+.1f} % CPU (target <= 5 %); the client's wall against the "
          f"plans' own wall on the worker: {100 * (inside - 1):+.1f} %")
    print("F equal for every point in every way and round")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.sweep", description=__doc__.split(
        "\n")[0])
    parser.add_argument("--quick", action="store_true", help="4 points of 1 generation, 2 rounds")
    args = parser.parse_args(argv)
    case = QUICK if args.quick else FULL
    settings = load_settings(PAPER_CONFIG)
    # the swarm alone (about 1 s a plan): the polish and the exact-reach refinement take 5-10 s
    # more per plan and add nothing to what is measured here (Dask's cost per task)
    settings = replace(settings, optimizer=replace(settings.optimizer, polish_evaluations=0,
                                                   refine=False))
    grid = parse_grid(case["grid"])
    seeds = [point_seed(0, t) for t in grid.targets]
    before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        runs, starts = measure(settings, grid, seeds, case["generations"], case["rounds"], tmp)
    report(case, runs, starts, (before, os.getloadavg()[0]))


if __name__ == "__main__":
    main()
