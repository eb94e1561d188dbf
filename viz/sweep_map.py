"""The disturbance map of a sweep as heatmap slices, written to ``OUT/map.png``.

One panel per height z of the targets (at most :data:`MAX_SLICES`, evenly chosen), x across and
y up, each cell coloured by the final base attitude change [deg] of the plan to that target, on
one colour scale for all panels. Unreachable targets are marked ``x``, targets not planned yet
are blank, the least disturbed target is a white star.

``python -m planner.sweep`` writes the map when it finishes (also when it resumes a finished
sweep); ``python -m viz.map OUT`` redraws it, e.g. of a sweep still running. The figure lives
in ``viz`` with the plan's figures (:mod:`viz.plots`); the sweep, which does not import
``viz``, finds :func:`save_map` as the entry point ``sweep`` of the group ``ffplanner.figures``
(:mod:`planner.cli.hooks`). Matplotlib is used through its object API with the Agg
canvas (no pyplot, no global backend); the file is written beside, then renamed.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from planner.core.errors import PlannerError
from planner.core.io import atomic_write_bytes, check_output_file, check_parent_folder
from planner.sweep.grid import parse_grid
from planner.sweep.rows import SweepStore

#: Most panels drawn; more heights are subsampled evenly.
MAX_SLICES = 12
#: The quantity mapped, and its label.
VALUE, LABEL = "attitude_final_deg", "final base attitude change [deg]"
#: Resolution of ``map.png`` [dots per inch] and size of one panel [in].
DPI, PANEL = 110, (5.2, 4.4)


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
    rows = store.read(**_grid_of(manifest, store.manifest_path))
    if rows.empty:
        raise PlannerError(f"{out} has no finished point yet")
    return manifest, rows


def _grid_of(manifest: dict, path) -> dict:
    """``points`` (and the ``targets`` of a box grid) of a manifest, to check the rows against."""
    points = manifest.get("points")
    if type(points) is not int or points < 1:
        raise PlannerError(f"{path}: field points must be a positive integer, got "
                           f"{str(points)[:40]!r}")
    spec = manifest.get("grid")
    if isinstance(spec, str) and spec.startswith("box:"):  # a CSV list may have moved away
        try:
            targets = parse_grid(spec).targets
        except PlannerError as exc:
            raise PlannerError(f"{path}: field grid: {exc}") from None
        if len(targets) != points:
            raise PlannerError(f"{path}: field grid has {len(targets)} points, field points "
                               f"says {points}")
        return {"targets": targets}
    return {"points": points}


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centre values [m] (a single value gets a 0.1 m cell)."""
    if values.size == 1:
        return np.array([values[0] - 0.05, values[0] + 0.05])
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def map_slices(rows) -> list:
    """The rows of each drawn height, lowest first (at most :data:`MAX_SLICES` heights)."""
    heights = np.unique(rows["z"].to_numpy())
    if heights.size > MAX_SLICES:
        heights = heights[np.unique(np.linspace(0, heights.size - 1, MAX_SLICES).round()
                                    .astype(int))]
    return [rows[rows["z"] == z] for z in heights]


def _panel(ax, part, norm, cmap):
    """Draw one height: a heatmap on the x-y lattice, or coloured dots if it is not one."""
    reached = part[part["reached"]]
    xs, ys = np.unique(part["x"].to_numpy()), np.unique(part["y"].to_numpy())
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
    """A matplotlib ``Figure`` of the map: one panel per height, one colour bar.

    Parameters
    ----------
    manifest : dict
        The sweep's manifest (``OUT/manifest.json``), for the title.
    rows : pandas.DataFrame
        Its rows (:meth:`planner.sweep.rows.SweepStore.read`), at least one.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    parts = map_slices(rows)
    columns = min(len(parts), 3)
    lines = -(-len(parts) // columns)
    fig = Figure(figsize=(PANEL[0] * columns, PANEL[1] * lines), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(lines, columns, squeeze=False)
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
    """Draw the map of the sweep folder ``out`` into ``path`` (default ``OUT/map.png``).

    ``path`` is checked (:func:`check_map_file`) before the rows are read.

    Raises
    ------
    PlannerError
        If ``out`` holds no sweep or no finished point (nothing is written).
    OutputError
        If the file cannot be written.
    """
    target = Path(out) / "map.png" if path is None else Path(path)
    if path is not None or Path(out).is_dir():
        check_map_file(target)
    manifest, rows = load_sweep(out)
    return save_map(manifest, rows, target)


def check_map_file(path) -> Path:
    """Check that the image ``path`` may be written; return it.

    The rules of ``python -m planner.solve``'s output: only a regular file is replaced (a
    symlink, FIFO, device or folder in the way is refused), names fit NAME_MAX, and the folder
    exists and is writable.

    Raises
    ------
    OutputError
        One line naming ``path`` and the problem.
    """
    path = check_output_file(path)
    return check_parent_folder(path, f"cannot write {path}")


def save_map(manifest: dict, rows, path) -> Path:
    """Write the map of ``rows`` (at least one) to the PNG file ``path``, atomically.

    ``path`` is checked (:func:`check_map_file`) before the figure is drawn.
    """
    path = check_map_file(path)
    buffer = io.BytesIO()
    draw_map(manifest, rows).savefig(buffer, format="png", dpi=DPI)
    return atomic_write_bytes(path, buffer.getvalue())
