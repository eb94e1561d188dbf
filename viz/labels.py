"""What the figures read from a result besides its samples: the search record and the names.

Plain functions of a result dict (no drawing): the polish record if usable, the stages that ran
after the swarm (polish, refine) and the plan's F, the history of the swarms' best F, and the
labels that name the robot and how the plan was made.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np


def polish(result):
    """The result's polish record, if it has a usable one (``polish`` in result.json)."""
    record = result.get("polish")
    return record if _usable(record) else None


def _usable(record) -> bool:
    """A stage record with a finite ``fitness`` and ``evaluations`` >= 0."""
    if not isinstance(record, dict):
        return False
    fitness, evaluations = record.get("fitness"), record.get("evaluations")
    return (isinstance(fitness, (int, float)) and np.isfinite(fitness)
            and isinstance(evaluations, (int, float)) and evaluations >= 0)


def stages(result) -> list[tuple[str, float, int]]:
    """The stages that ran after the swarm, in order: ``(name, fitness, evaluations)``.

    ``polish`` (paper reach's L-BFGS-B) and ``refine`` (exact reach's constrained refine, whose
    evaluations are its rollouts); a null or unusable record is left out. The result's
    ``evaluations`` counts these on top of the swarm's own.
    """
    found = []
    for name in ("polish", "refine"):
        record = result.get(name)
        if _usable(record):
            found.append((name, float(record["fitness"]), int(record["evaluations"])))
    return found


def swarm_evaluations(result):
    """The swarm's own evaluations: ``evaluations`` less the stages' (None if unknown)."""
    total = result.get("evaluations")
    if not isinstance(total, (int, float)) or not total > 0:
        return None
    return max(total - sum(spent for _, _, spent in stages(result)), 0)


def fitness(result, fallback):
    """The plan's F as result.json records it (``fitness``), or ``fallback`` if it has none."""
    value = result.get("fitness")
    if isinstance(value, (int, float)) and np.isfinite(value):
        return float(value)
    return float(fallback)


def number(value) -> str:
    """F as the legends print it: six significant digits (12.1948 for 12.194847...)."""
    return f"{value:.6g}"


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
