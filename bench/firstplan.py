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
"""

from __future__ import annotations

import argparse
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


def run_plan(cache: Path, out: Path, config: Path, generations: int | None) -> tuple:
    """``(wall [s], told)`` of one ``python -m planner.solve`` with numba's cache in ``cache``.

    ``told``: its progress showed the compile stage's line before the search's bar.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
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


def measure(rounds: int, generations: int | None) -> list[tuple]:
    """``rounds`` (cold, warm, cold told, warm told) pairs, each cold on a fresh cache."""
    out = []
    with tempfile.TemporaryDirectory(prefix="firstplan-") as folder:
        folder = Path(folder)
        config = folder / "default.toml"
        config.write_text(CONFIG)
        for r in range(rounds):
            cache = folder / f"cache{r}"
            cache.mkdir()
            cold, cold_told = run_plan(cache, folder / f"cold{r}", config, generations)
            warm, warm_told = run_plan(cache, folder / f"warm{r}", config, generations)
            out.append((cold, warm, cold_told, warm_told))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one round, 2 generations")
    parser.add_argument("--rounds", type=int, default=3, help="cold/warm pairs (default 3)")
    args = parser.parse_args(argv)
    rounds, generations = (1, 2) if args.quick else (args.rounds, None)
    results = measure(rounds, generations)
    print(machine())
    print(f"plan: the default settings{' (--generations 2)' if generations else ''}; "
          "cold = empty NUMBA_CACHE_DIR, warm = the same folder after it\n")
    rows = [[r + 1, f"{cold:.2f}", f"{warm:.2f}", f"{cold / warm:.2f}",
             "yes" if told else "NO", "no" if not warm_told else "YES"]
            for r, (cold, warm, told, warm_told) in enumerate(results)]
    print(table(["round", "cold [s]", "warm [s]", "cold / warm", "cold: compile line",
                 "warm: compile line"], rows))
    ratio = statistics.median(cold / warm for cold, warm, _, _ in results)
    print(f"\nmedian cold / warm: {ratio:.2f}")
    print(f"ratio {ratio:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
