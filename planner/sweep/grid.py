"""The targets of a sweep: a grid spec parsed into points, and the seed of each point.

Two spellings (``python -m planner.sweep --grid SPEC``):

- ``box:x0,x1,y0,y1,z0,z1:n``: ``n`` evenly spaced values per axis, ends included; an axis with
  equal ends has one value. Points are ordered x fastest, then y, then z.
- ``csv:FILE``: one target per row, ``x,y,z`` in metres (inertial frame); an optional header row
  ``x,y,z``; blank lines and lines starting with ``#`` are skipped.

The seed of a point depends only on the sweep's seed and the point's coordinates
(:func:`point_seed`), so the same target gets the same plan in any grid, in any order, and
reruns alone with ``python -m planner.solve --seed S``.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from planner.core.errors import ConfigError
from planner.core.io import read_bytes

GRID_SYNTAX = "box:x0,x1,y0,y1,z0,z1:n or csv:FILE"


class GridError(ConfigError):
    """A ``--grid`` spec (or its CSV file) is invalid."""


@dataclass(frozen=True)
class Grid:
    """The targets of a sweep.

    Attributes
    ----------
    spec : str
        The spec as given.
    targets : ndarray, shape (N, 3)
        Target positions in the inertial frame [m], in sweep order.
    shape : tuple of int or None
        ``(nx, ny, nz)`` of a box grid; None for a CSV list.
    """

    spec: str
    targets: np.ndarray
    shape: tuple | None = None

    @property
    def digest(self) -> str:
        """SHA-256 of the targets' float64 bytes: equal for equal point lists."""
        return hashlib.sha256(np.ascontiguousarray(self.targets, "<f8").tobytes()).hexdigest()

    def __len__(self) -> int:
        return int(self.targets.shape[0])


def _float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise GridError(f"{what} must be a number, got '{text.strip()}'") from None
    if not math.isfinite(value):
        raise GridError(f"{what} must be a finite number, got '{text.strip()}'")
    return value


def parse_box(body: str, spec: str) -> Grid:
    """Parse the part after ``box:`` (``x0,x1,y0,y1,z0,z1:n``)."""
    parts = body.split(":")
    if len(parts) != 2:
        raise GridError(f"grid '{spec}': a box is box:x0,x1,y0,y1,z0,z1:n")
    ends = parts[0].split(",")
    if len(ends) != 6:
        raise GridError(f"grid '{spec}': a box needs 6 numbers x0,x1,y0,y1,z0,z1, got "
                        f"{len(ends)}")
    names = ("x0", "x1", "y0", "y1", "z0", "z1")
    values = [_float(v, f"grid '{spec}': {name}") for v, name in zip(ends, names)]
    try:
        n = int(parts[1])
    except ValueError:
        raise GridError(f"grid '{spec}': n must be an integer, got '{parts[1]}'") from None
    if n < 1:
        raise GridError(f"grid '{spec}': n must be >= 1, got {n}")
    axes = []
    for axis, (lo, hi) in zip("xyz", zip(values[0::2], values[1::2])):
        if lo > hi:
            raise GridError(f"grid '{spec}': {axis}0 must be <= {axis}1, got {lo:g} > {hi:g}")
        if lo == hi:
            axes.append(np.array([lo]))
        elif n == 1:
            raise GridError(f"grid '{spec}': n = 1 needs equal ends on every axis ({axis} "
                            f"spans {lo:g} to {hi:g})")
        else:
            axes.append(np.linspace(lo, hi, n))
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    targets = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    return Grid(spec=spec, targets=targets, shape=tuple(a.size for a in axes))


def parse_csv(path: str, spec: str) -> Grid:
    """Read a CSV file of targets (``x,y,z`` per row)."""
    try:
        text = read_bytes(path, "grid CSV file", GridError).decode("utf-8")
    except UnicodeDecodeError:
        raise GridError(f"grid CSV file {path} is not UTF-8 text") from None
    rows, seen = [], {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip() for c in line.split(",")]
        if not rows and [c.lower() for c in cells] == ["x", "y", "z"]:
            continue
        if len(cells) != 3:
            raise GridError(f"grid CSV {path} line {number}: expected x,y,z, got {len(cells)} "
                            "values")
        point = tuple(_float(c, f"grid CSV {path} line {number}: {a}")
                      for c, a in zip(cells, "xyz"))
        if point in seen:
            raise GridError(f"grid CSV {path} line {number}: target {point} repeats line "
                            f"{seen[point]}")
        seen[point] = number
        rows.append(point)
    if not rows:
        raise GridError(f"grid CSV {path} has no targets (one x,y,z row per target)")
    return Grid(spec=spec, targets=np.array(rows, dtype=float))


def parse_grid(spec: str) -> Grid:
    """Parse a ``--grid`` spec.

    Raises
    ------
    GridError
        Naming what is wrong with the spec or the CSV file.
    """
    kind, _, body = spec.partition(":")
    if kind == "box" and body:
        return parse_box(body, spec)
    if kind == "csv" and body:
        return parse_csv(body, spec)
    raise GridError(f"grid spec must be {GRID_SYNTAX}, got '{spec}'")


def point_seed(seed: int, target) -> int:
    """The optimizer seed of the point at ``target`` [m] in a sweep seeded ``seed``.

    A ``numpy.random.SeedSequence`` of the sweep seed and the 32-bit words of the target's
    float64 coordinates; its first 32-bit state word (so any ``--seed`` parser accepts it).
    """
    words = np.ascontiguousarray(target, "<f8").view("<u4")
    entropy = [int(seed), *(int(w) for w in words)]
    return int(np.random.SeedSequence(entropy).generate_state(1, np.uint32)[0])
