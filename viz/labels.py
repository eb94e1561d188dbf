"""What the figures read from a result besides its samples: the search record and the names.

Plain functions of a result dict (no drawing): the polish record if usable, the history of the
swarms' best F, and the labels that name the robot and how the plan was made.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np


def polish(result):
    """The result's polish record, if it has a usable one (``polish`` in result.json)."""
    polish = result.get("polish")
    if not isinstance(polish, dict):
        return None
    fitness, evaluations = polish.get("fitness"), polish.get("evaluations")
    usable = (isinstance(fitness, (int, float)) and np.isfinite(fitness)
              and isinstance(evaluations, (int, float)) and evaluations >= 0)
    return polish if usable else None


def history(result):
    """The history of the swarms' best F as a (rows, swarms) array, or None."""
    history = result.get("history") or []
    if not history:
        return None
    return np.asarray([row if isinstance(row, (list, tuple)) else [row] for row in history],
                      dtype=float)


def best_so_far(history) -> np.ndarray:
    """Best F over the swarms and the generations so far (NaN entries are ignored)."""
    return np.fmin.accumulate(np.fmin.reduce(history, axis=1))


def generations(result, rows) -> np.ndarray:
    """Generation numbers of the history rows: from 0 when row 0 is the initial swarm."""
    first = 0 if result.get("generations") == rows - 1 else 1
    return np.arange(first, first + rows)


def mode(result) -> str:
    """How the plan was made: optimizer and seed (and "swarm only"), or given coefficients."""
    if not result.get("optimizer"):
        return "given coefficients"
    seed = "" if result.get("seed") is None else f" (seed {result['seed']})"
    alone = "polish" in result and polish(result) is None and not result.get("refine")
    return f"{result['optimizer']}{seed}" + (", swarm only" if alone else "")


def label(result) -> str:
    """Robot and mode, e.g. ``ur5_on_satellite, mspso (seed 0)``."""
    robot = Path(str(result.get("robot", ""))).stem
    return f"{robot}, {mode(result)}" if robot else mode(result)


def title(result, what) -> str:
    """``what: robot, mode``."""
    return f"{what}: {label(result)}"


def slug(text) -> str:
    """``text`` as a file-name part."""
    return re.sub(r"[^A-Za-z0-9_.]+", "-", str(text)).strip("-") or "result"
