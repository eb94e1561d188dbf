"""The disturbance map of a sweep as heatmap slices: ``python -m viz.map OUT``.

One panel per height z of the targets (at most :data:`MAX_SLICES`, evenly chosen), x across and
y up, each cell coloured by the final base attitude change [deg] of the plan to that target, on
one colour scale for all panels. Unreachable targets are marked ``x``, targets not planned yet
are blank, the least disturbed target is a white star. Writes ``OUT/map.png`` (or ``--out``).
Bad input prints one line on stderr and exits with code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from planner.exceptions import OutputError, PlannerError
from planner.io import atomic_write_bytes
from planner.sweep_rows import SweepStore

#: Most panels drawn; more heights are subsampled evenly.
MAX_SLICES = 12
#: The quantity mapped, and its label.
VALUE, LABEL = "attitude_final_deg", "final base attitude change [deg]"


def load_sweep(out) -> tuple:
    """``(manifest, rows)`` of a sweep folder.

    Raises
    ------
    PlannerError
        If ``out`` holds no sweep or no finished point.
    """
    store = SweepStore(out)
    manifest = store.manifest() if Path(out).is_dir() else None
    if manifest is None:
        raise PlannerError(f"{out} is not a sweep folder (no manifest.json): run "
                           "python -m planner.sweep --out there first")
    rows = store.read()
    if rows.empty:
        raise PlannerError(f"{out} has no finished point yet")
    return manifest, rows


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centre values (a single value gets a unit-less 0.1 m cell)."""
    if values.size == 1:
        return np.array([values[0] - 0.05, values[0] + 0.05])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def _slices(rows) -> list:
    heights = np.unique(rows["z"].to_numpy())
    if heights.size > MAX_SLICES:
        heights = heights[np.unique(np.linspace(0, heights.size - 1, MAX_SLICES).round()
                                    .astype(int))]
    return [rows[rows["z"] == z] for z in heights]


def _panel(ax, part, norm, cmap):
    """Draw one height: a heatmap on the x-y lattice, or coloured dots if it is not one."""
    reached = part[part["reached"]]
    xs, ys = np.unique(part["x"].to_numpy()), np.unique(part["y"].to_numpy())
    image = None
    if xs.size * ys.size <= 4 * len(part):  # a lattice (possibly with gaps): heatmap
        grid = np.full((ys.size, xs.size), np.nan)
        grid[np.searchsorted(ys, reached["y"]), np.searchsorted(xs, reached["x"])] = \
            reached[VALUE].to_numpy()
        image = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(grid), norm=norm,
                              cmap=cmap)
    else:
        image = ax.scatter(reached["x"], reached["y"], c=reached[VALUE], norm=norm, cmap=cmap,
                           s=40, marker="s")
    lost = part[~part["reached"]]
    if len(lost):
        ax.scatter(lost["x"], lost["y"], marker="x", color="black", s=30, label="unreachable")
    if len(reached):
        best = reached.loc[reached[VALUE].idxmin()]
        ax.plot(best["x"], best["y"], marker="*", color="white", markeredgecolor="black",
                markersize=14, label=f"least: {best[VALUE]:.3g} deg")
    ax.set_title(f"z = {part['z'].iloc[0]:.4g} m")
    ax.set_xlabel("target x [m]")
    ax.set_ylabel("target y [m]")
    ax.set_aspect("equal")
    ax.set_facecolor("0.85")
    ax.legend(loc="best", fontsize="small")
    return image


def draw_map(manifest: dict, rows):
    """A matplotlib figure of the map (one panel per height)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    parts = _slices(rows)
    columns = min(len(parts), 3)
    lines = -(-len(parts) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(5.2 * columns, 4.4 * lines), squeeze=False,
                             layout="constrained")
    values = rows.loc[rows["reached"], VALUE].to_numpy(dtype=float)
    norm = Normalize(*(np.nanmin(values), np.nanmax(values)) if values.size else (0, 1))
    image = None
    for ax, part in zip(axes.flat, parts):
        image = _panel(ax, part, norm, "viridis")
    for ax in axes.flat[len(parts):]:
        ax.set_visible(False)
    fig.colorbar(image, ax=axes, label=LABEL)
    fig.suptitle(f"{Path(str(manifest.get('robot'))).stem}: {len(rows)} of "
                 f"{manifest.get('points')} targets planned\ngrid {manifest.get('grid')}, "
                 f"generations {manifest.get('generations')}, seed {manifest.get('seed')}",
                 fontsize="medium")
    return fig


def write_map(out, path=None) -> Path:
    """Draw the map of the sweep folder ``out`` into ``path`` (default ``OUT/map.png``)."""
    import io

    manifest, rows = load_sweep(out)
    path = Path(out) / "map.png" if path is None else Path(path)
    if not path.resolve().parent.is_dir():
        raise OutputError(f"cannot write {path}: folder {path.resolve().parent} does not exist")
    fig = draw_map(manifest, rows)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def main(argv=None) -> int:
    """Run the command line; return the exit code."""
    parser = argparse.ArgumentParser(prog="python -m viz.map", description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="folder written by python -m planner.sweep")
    parser.add_argument("--out", type=Path, metavar="PNG", help="image file (default OUT/map.png)")
    args = parser.parse_args(argv)
    try:
        path = write_map(args.sweep, args.out)
    except PlannerError as exc:
        print(f"viz.map: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
