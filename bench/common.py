"""Shared pieces of the benchmarks: the paper's problem, timers, the machine, markdown tables.

Every benchmark builds the problem exactly as ``python -m planner.solve --config
configs/paper.toml`` does (the paper's case and method), so the numbers are for the paper's case
and its family.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import statistics
import subprocess
import time

import numpy as np
import pinocchio as pin
import scipy

from planner import reference
from planner.api import load_problem
from planner.config.files import PAPER_CONFIG
from planner.dynamics.rollout import Discretization


def paper_problem(discretization: Discretization | None = None, reach: str = "paper"):
    """The planning problem of ``configs/paper.toml``, as the CLI builds it with that --config.

    ``reach = "paper"`` (the default here: the engine benchmarks time the paper's own problem,
    one rollout per evaluation) or ``"exact"`` (the CLI's default).
    """
    problem = load_problem(PAPER_CONFIG, reach=reach)
    if discretization is not None:
        problem = dataclasses.replace(problem, discretization=discretization)
    return problem


def box_samples(problem, count: int, seed: int = 7) -> np.ndarray:
    """Coefficient vectors across the search box: uniform draws, then a few corners."""
    rng = np.random.default_rng(seed)
    b = problem.search_bound
    corners = max(1, count // 5)
    uniform = rng.uniform(-b, b, (count - corners, problem.dimension))
    return np.vstack([uniform, b * np.sign(rng.normal(size=(corners, problem.dimension)))])


def timings(fn, repeat: int, number: int = 1) -> list[float]:
    """Wall times [s] of ``repeat`` runs of ``number`` calls of ``fn``, per call."""
    out = []
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        out.append((time.perf_counter() - start) / number)
    return out


def best_and_median(values) -> tuple[float, float]:
    """``(min, median)`` of a list of timings."""
    return min(values), statistics.median(values)


def machine() -> str:
    """One line on the machine and the library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        fields = dict(line.split(":", 1) for line in lscpu.splitlines() if ":" in line)
        cpu = fields.get("Model name", cpu).strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        cores = os.cpu_count()
    return (f"{cpu}, {cores} cores usable; Python {platform.python_version()}, numpy "
            f"{np.__version__}, scipy {scipy.__version__}, pinocchio {pin.__version__}")


def reference_final_pose(problem, x):
    """Final base pose of ``problem``'s path ``x`` by DOP853 (``dynamics.reference``)."""
    return reference.reference_final_pose(problem.robot, problem.trajectory, x,
                                          problem.initial_rotation, problem.task.base_position)


def attitude_error(rot_a, rot_b) -> float:
    """Angle [rad] of ``rot_a^T rot_b``."""
    return float(np.linalg.norm(pin.log3(np.asarray(rot_a).T @ np.asarray(rot_b))))


def table(header: list[str], rows: list[list], align: str | None = None) -> str:
    """A markdown table; ``align`` is one of 'l'/'r' per column (numbers right by default)."""
    cells = [[_cell(c) for c in row] for row in rows]
    align = align or "l" + "r" * (len(header) - 1)
    rule = ["---:" if a == "r" else "---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join(lines)


def _cell(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)):
        return str(value)
    if value is None or not np.isfinite(value):
        return "-"
    magnitude = abs(value)
    if magnitude != 0 and (magnitude < 1e-3 or magnitude >= 1e5):
        return f"{value:.2e}"
    return f"{value:.4g}"


def fmt(value, digits: int = 3) -> str:
    """A number with ``digits`` significant digits (scientific below 1e-3)."""
    if value is None or not np.isfinite(value):
        return "-"
    if value != 0 and abs(value) < 1e-3:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}g}"
