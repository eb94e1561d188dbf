"""Shared pieces of the benchmarks: the paper's problem, timers, the machine, markdown tables.

Every benchmark builds the problem exactly as ``python -m planner.solve`` does with no config
(``configs/paper.toml``), so the numbers are for the paper's case and the shipped defaults.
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
from scipy.integrate import solve_ivp

from planner.api import load_problem
from planner.coupling import base_twists
from planner.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.rollout import Discretization


def paper_problem(discretization: Discretization | None = None, reach: str = "paper"):
    """The planning problem of ``configs/paper.toml``, as the CLI builds it without --config.

    ``reach = "paper"`` (the default here: the engine benchmarks time the paper's own problem,
    one rollout per evaluation) or ``"exact"`` (the CLI's default).
    """
    problem = load_problem(reach=reach)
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
    """Final base pose by DOP853 (rtol 1e-11) on the quaternion + position ODE.

    An integrator independent of the Magnus rollout (the one of tests/test_rollout.py): the
    base twist at each right-hand-side call from the centroidal map, the attitude as a
    quaternion, the position in the inertial frame.
    """
    robot, traj = problem.robot, problem.trajectory

    def rhs(t, y):
        theta, theta_dot = traj.evaluate(x, [t], derivatives=1)
        xi = base_twists(robot, theta[0], theta_dot[0])[0]
        ox, oy, oz = xi[3:]
        omega = np.array([[0, -ox, -oy, -oz], [ox, 0, oz, -oy], [oy, -oz, 0, ox],
                          [oz, oy, -ox, 0]])
        quat = y[:4] / np.linalg.norm(y[:4])
        return np.concatenate([0.5 * omega @ y[:4], quaternion_wxyz_to_rotation(quat) @ xi[:3]])

    y0 = np.concatenate([rotation_to_quaternion_wxyz(problem.initial_rotation),
                         problem.task.base_position])
    sol = solve_ivp(rhs, (0.0, traj.duration), y0, method="DOP853", rtol=1e-11, atol=1e-13)
    quat = sol.y[:4, -1] / np.linalg.norm(sol.y[:4, -1])
    return quaternion_wxyz_to_rotation(quat), sol.y[4:, -1]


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
