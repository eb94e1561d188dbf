"""The optimizers on 12-D test functions with known minima: ``python -m bench.functions``.

Sphere and Rastrigin shifted by ``s = linspace(-2, 3, 12)`` in the box ``[-5.12, 5.12]^12``;
Rosenbrock unshifted in ``[-2.048, 2.048]^12``. The known minimum is 0 for all three (12-D
Rosenbrock also has a local minimum, f = 3.98662 near ``x_1 = -0.993``). Each optimizer runs with
its default parameters (paper budgets and the final L-BFGS-B polish) and as the swarm alone
(``polish_evaluations=0``), over seeds 0..N-1. Random search is the best of 9,800 uniform
samples. These are the figures of ``docs/paper-notes-optimizers.md`` and the tolerances of
``tests/test_optimizers.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import time

import numpy as np

from planner.optimizers import OPTIMIZERS
from planner.optimizers.functions import (
    ROSENBROCK_LOCAL_MINIMUM_12D,
    rastrigin,
    rosenbrock,
    sphere,
)

from .common import machine, table

D = 12
SHIFT = np.linspace(-2.0, 3.0, D)

#: name -> (function, half-width of the box)
FUNCTIONS = {
    "sphere": (functools.partial(sphere, shift=SHIFT), 5.12),
    "Rosenbrock": (rosenbrock, 2.048),
    "Rastrigin": (functools.partial(rastrigin, shift=SHIFT), 5.12),
}


def summary(values) -> str:
    """``median (min-max)`` of a list of values."""
    v = np.asarray(values)
    return f"{np.median(v):.2g} ({v.min():.2g}-{v.max():.2g})"


def run(name: str, function, half_width: float, seeds, polish: bool):
    """Best values and evaluations of optimizer ``name`` on ``function``, one per seed."""
    spec = OPTIMIZERS[name]
    params = spec.params() if polish else dataclasses.replace(spec.params(), polish_evaluations=0)
    lower, upper = np.full(D, -half_width), np.full(D, half_width)
    results = [spec.minimize(function, lower, upper, np.random.default_rng(s), params)
               for s in seeds]
    return [r.fun for r in results], [r.evaluations for r in results]


def main(argv=None) -> int:
    """Run the benchmark and print its table."""
    parser = argparse.ArgumentParser(prog="python -m bench.functions", description=__doc__)
    parser.add_argument("--seeds", type=int, default=20, help="seeds per optimizer (20)")
    parser.add_argument("--quick", action="store_true", help="1 seed: checks that it runs")
    args = parser.parse_args(argv)
    seeds = range(1 if args.quick else args.seeds)
    print(f"Machine: {machine()}\n")
    start = time.perf_counter()
    rows = []
    for name in OPTIMIZERS:
        for polish in (True, False):
            row = [f"{name}{'' if polish else ' (swarm alone)'}"]
            evaluations = []
            for label, (function, half_width) in FUNCTIONS.items():
                f, ev = run(name, function, half_width, seeds, polish)
                evaluations += ev
                row.append(summary(f))
                if label == "Rosenbrock":
                    f = np.asarray(f)
                    local = int(np.sum(np.abs(f - ROSENBROCK_LOCAL_MINIMUM_12D) < 1e-5))
                    row.append(f"{int(np.sum(f < 1e-8))} / {local}")
            row.insert(1, f"{min(evaluations)}-{max(evaluations)}")
            rows.append(row)
    rng = np.random.default_rng(12345)
    row = ["random search", "9800"]
    for label, (function, half_width) in FUNCTIONS.items():
        best = [function(rng.uniform(-half_width, half_width, (9800, D))).min() for _ in seeds]
        row.append(summary(best))
        if label == "Rosenbrock":
            row.append("0 / 0")
    rows.append(row)
    print(f"## 12-D test functions, seeds 0-{args.seeds - 1}: best value, median (min-max)\n")
    print(table(["optimizer", "evaluations", "sphere", "Rosenbrock",
                 "Rosenbrock: seeds at the global / local minimum", "Rastrigin"], rows,
                align="lrrrrr") + "\n")
    print(f"({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
