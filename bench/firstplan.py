"""The first plan after an install against a warm one: ``python -m bench.firstplan``.

A fresh install has no compiled kernels: numba compiles each on its first call and keeps the
machine code in its cache (beside the modules, or in ``NUMBA_CACHE_DIR``), so the first plan
pays the compile and every later one loads. Each round runs the plan in a subprocess with
``NUMBA_CACHE_DIR`` set to a new empty folder (cold: everything compiles), then again with the
same folder (warm: everything loads), alternating, so both see the same load on the machine;
it prints each round's wall times, their ratio, and the median ratio. The issue's bound: the
first plan at most 2x a warm one. Cold runs also check that the progress stream shows the
compile stage (:data:`planner.cli.progress.COMPILE_LABEL`) before the search's bar, and warm
runs that it does not.

The plan is the default settings' (``configs/paper_bspline.toml`` with ``[objective]
attitude_tolerance_deg = 0.001``, written to a temporary config); ``--quick``: one round of a
two-generation plan (the compile is the same, the plan shorter, so its ratio is larger).
``--baseline CHECKOUT`` also times another checkout of the project (e.g. a worktree of the
commit before the change) in the same rounds, its pair right after this one's (its source is not
written to: no bytecode, numba's cache in the temporary folder). ``--kernels``: where the
compile goes instead, each planner kernel's compile time (numba's ``numba:compile`` events,
nested calls inside their callers' times) in one cold in-process plan of one worker, through
the API (so without the command line's background compile).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from planner.cli.progress import COMPILE_LABEL

from .common import machine, table

ROOT = Path(__file__).resolve().parent.parent
#: The default settings' plan: the B-spline family with the attitude stage at 0.001 deg.
CONFIG = """[trajectory]
kind = "bspline"
control_points = 4

[objective]
attitude_tolerance_deg = 0.001
"""


def run_plan(cache: Path, out: Path, config: Path, generations: int | None,
             root: Path = ROOT) -> tuple:
    """``(wall [s], told)`` of one ``python -m planner.solve`` with numba's cache in ``cache``.

    ``told``: its progress showed the compile stage's line before the search's bar.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(root))
    if root != ROOT:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    command = [sys.executable, "-m", "planner.solve", "--config", str(config), "--out", str(out)]
    if generations is not None:
        command += ["--generations", str(generations)]
    start = time.perf_counter()
    run = subprocess.run(command, capture_output=True, text=True, env=env, cwd=out.parent)
    wall = time.perf_counter() - start
    if run.returncode not in (0, 3):
        raise SystemExit(f"the plan failed ({run.returncode}):\n{run.stderr[-2000:]}")
    lines = run.stderr.splitlines()
    compile_at = next((i for i, line in enumerate(lines) if line.startswith(COMPILE_LABEL)), None)
    search_at = next((i for i, line in enumerate(lines) if line.startswith("search")), None)
    told = compile_at is not None and search_at is not None and compile_at < search_at
    return wall, told


def measure(rounds: int, generations: int | None, roots=(ROOT,)) -> dict:
    """Per checkout, ``rounds`` (cold, warm, cold told, warm told), each cold on a new cache."""
    out = {root: [] for root in roots}
    with tempfile.TemporaryDirectory(prefix="firstplan-") as folder:
        folder = Path(folder)
        config = folder / "default.toml"
        config.write_text(CONFIG)
        for r in range(rounds):
            for c, root in enumerate(roots):
                cache = folder / f"cache{r}-{c}"
                cache.mkdir()
                cold, cold_told = run_plan(cache, folder / f"cold{r}-{c}", config, generations,
                                           root)
                warm, warm_told = run_plan(cache, folder / f"warm{r}-{c}", config, generations,
                                           root)
                out[root].append((cold, warm, cold_told, warm_told))
    return out


#: The subprocess of ``--kernels``: a cold plan through the API, numba's compile events timed.
KERNELS_SCRIPT = """
import json, sys, time
from numba.core import event
import planner
records, stack = [], []
class Timer(event.Listener):
    def on_start(self, ev):
        stack.append(time.perf_counter())
    def on_end(self, ev):
        start = stack.pop()
        f = ev.data["dispatcher"].py_func
        records.append([f.__module__ + "." + f.__qualname__, len(stack),
                        time.perf_counter() - start])
event.register("numba:compile", Timer())
start = time.perf_counter()
problem = planner.load_problem(sys.argv[1])
loaded = time.perf_counter() - start
planner.solve_problem(problem, workers=1, generations=int(sys.argv[2]))
print(json.dumps({"records": records, "loaded": loaded, "total": time.perf_counter() - start}))
"""


def kernel_times(generations: int, root: Path = ROOT) -> dict:
    """``--kernels``: the compile events of one cold plan (a subprocess, a new cache)."""
    with tempfile.TemporaryDirectory(prefix="firstplan-") as folder:
        folder = Path(folder)
        config = folder / "default.toml"
        config.write_text(CONFIG)
        env = dict(os.environ, NUMBA_CACHE_DIR=str(folder / "cache"), PYTHONPATH=str(root),
                   PYTHONDONTWRITEBYTECODE="1")
        run = subprocess.run([sys.executable, "-c", KERNELS_SCRIPT, str(config),
                              str(generations)], capture_output=True, text=True, env=env,
                             cwd=folder, check=True)
    return json.loads(run.stdout.strip().splitlines()[-1])


def print_kernel_times(generations: int, root: Path = ROOT) -> None:
    """The ``--kernels`` table: planner kernels (top level, then the callees they compile)."""
    found = kernel_times(generations, root)
    print(f"\n{'this checkout' if root == ROOT else root}:\n")
    rows = [[name.removeprefix("planner."), "top" if depth == 0 else f"inside ({depth})",
             f"{seconds:.2f}"] for name, depth, seconds in found["records"]
            if name.startswith("planner.") or seconds >= 0.5]
    rows.sort(key=lambda row: (row[1] != "top", -float(row[2])))
    print(table(["kernel (or numba helper >= 0.5 s)", "compiled", "time [s]"], rows,
                align="llr"))
    top = sum(s for _, depth, s in found["records"] if depth == 0)
    print(f"\ncompiles at top level: {top:.2f} s of the cold plan's {found['total']:.2f} s "
          f"(problem loaded at {found['loaded']:.2f} s)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one round, 2 generations")
    parser.add_argument("--rounds", type=int, default=3, help="cold/warm pairs (default 3)")
    parser.add_argument("--baseline", metavar="CHECKOUT", type=Path,
                        help="also time this checkout of the project, in the same rounds")
    parser.add_argument("--kernels", action="store_true",
                        help="each kernel's compile time in one cold plan instead")
    args = parser.parse_args(argv)
    rounds, generations = (1, 2) if args.quick else (args.rounds, None)
    if args.kernels:
        print(machine())
        for root in (ROOT,) if args.baseline is None else (args.baseline.resolve(), ROOT):
            print_kernel_times(generations or 40, root)
        return 0
    roots = (ROOT,) if args.baseline is None else (ROOT, args.baseline.resolve())
    results = measure(rounds, generations, roots)
    print(machine())
    print(f"plan: the default settings{' (--generations 2)' if generations else ''}; "
          "cold = empty NUMBA_CACHE_DIR, warm = the same folder after it\n")
    rows = [[r + 1, "this" if root == ROOT else str(root), f"{cold:.2f}", f"{warm:.2f}",
             f"{cold / warm:.2f}", "yes" if told else "NO", "no" if not warm_told else "YES"]
            for root in roots for r, (cold, warm, told, warm_told) in enumerate(results[root])]
    print(table(["round", "checkout", "cold [s]", "warm [s]", "cold / warm",
                 "cold: compile line", "warm: compile line"], rows, align="llrrrll"))
    for root in roots[1:]:
        base = statistics.median(cold / warm for cold, warm, _, _ in results[root])
        # the compile's own cost, cold - warm, against the baseline's in the same round: the
        # load on a shared machine moves both walls of a round, less this quotient
        overhead = statistics.median((c - w) / (bc - bw) for (c, w, _, _), (bc, bw, _, _)
                                     in zip(results[ROOT], results[root]))
        print(f"\nbaseline {root}: median cold / warm {base:.2f}; this checkout's cold - warm "
              f"over the baseline's, same round: median {overhead:.2f}")
    ratio = statistics.median(cold / warm for cold, warm, _, _ in results[ROOT])
    print(f"\nmedian cold / warm: {ratio:.2f}")
    print(f"ratio {ratio:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
