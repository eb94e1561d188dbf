"""Figures of a plan as PNG, PDF or SVG files: the counterparts of the paper's Figs. 3-10.

:func:`write_figures` takes result dicts (the content of ``result.json``) and writes
``fitness-per-swarm`` (Fig. 3), ``base-position`` (4), ``base-attitude`` (5, in degrees),
``peak-attitude`` (the attitude against ``[objective] peak_attitude_deg``, when it is set),
``joint-angles`` (6), ``joint-rates`` (7), ``joint-accelerations`` (8), ``ee-path`` (9) and, for
several results, ``optimizer-comparison`` (10), each with the extension of its format (``.png`` by
default); docs/viz.md lists what each shows. Titles and legends name the robot and the mode
(optimizer and seed, or given coefficients; "swarm only" without the polish). With several
results the per-result files are prefixed ``r1-<optimizer>-``, ``r2-...``;
``fitness-per-swarm`` needs a history.

Matplotlib is used through its object API with the Agg canvas (no pyplot, no global backend),
and each file is written to a temporary name in the output folder, then renamed. PDF and SVG
files carry no creation date and SVG ids come from the content, so the same results give the
same bytes.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, MaxNLocator

from planner.core.errors import OutputError, PlannerError
from planner.core.io import atomic_write_bytes
from planner.core.lie import rotation_from_first_deg

from . import labels

#: File formats :func:`write_figures` writes (the files' extensions).
FORMATS = ("png", "pdf", "svg")

#: Default resolution [dots per inch] of the PNG files (and of any raster part of a PDF or SVG).
DPI = 120

#: Least and greatest resolution accepted [dots per inch]: below 10 the text is a few pixels
#: high; at 1200 the comparison figure (11.2 x 4.3 in) is already 69 megapixels as a PNG, where
#: print needs 300-600 dpi and a PDF or SVG serves better.
DPI_RANGE = (10, 1200)

#: Metadata that would make two writes of the same figure differ (matplotlib's keys per format).
_NO_DATE = {"pdf": {"CreationDate": None}, "svg": {"Date": None}, "png": None}

_SIZE = (7.0, 4.3)  # [in]
_AXES = ("x", "y", "z")


def write_figures(results: list, out_dir, *, format: str = "png", dpi: int = DPI) -> list[Path]:
    """Write the figures of one or several results; return the written files.

    Parameters
    ----------
    results : list of dict
        Results as written to ``result.json`` by ``python -m planner.solve``.
    out_dir : str or Path
        Folder for the figure files; created if missing.
    format : {"png", "pdf", "svg"}
        File format, also the files' extension (:data:`FORMATS`).
    dpi : int
        Resolution [dots per inch] within :data:`DPI_RANGE`: the PNG's pixels per inch of the
        figure (a 7 x 4.3 in figure is 840 x 516 pixels at 120); PDF and SVG are vector files
        whose size does not depend on it.

    Raises
    ------
    PlannerError
        If ``format`` or ``dpi`` is not one of those (before anything is drawn).
    OutputError
        If ``out_dir`` cannot be created or written.
    """
    check_options(format, dpi)
    if not results:
        return []
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create figure folder {out_dir}: {exc.strerror}") from None
    written = []
    several = len(results) > 1
    for i, result in enumerate(results, start=1):
        prefix = f"r{i}-{labels.slug(result.get('optimizer', 'result'))}-" if several else ""
        for name, draw in _PER_RESULT:
            fig = draw(result)
            if fig is not None:
                written.append(_save(fig, out_dir / f"{prefix}{name}.{format}", format, dpi))
    if several:
        fig = comparison_figure(results)
        if fig is not None:
            written.append(_save(fig, out_dir / f"optimizer-comparison.{format}", format, dpi))
    return written


def check_options(format, dpi) -> None:
    """Check a figure format and resolution (see :func:`write_figures`).

    Raises
    ------
    PlannerError
        Naming the bad value and the accepted ones.
    """
    if format not in FORMATS:
        raise PlannerError(f"figure format must be one of {', '.join(FORMATS)}, got '{format}'")
    low, high = DPI_RANGE
    if isinstance(dpi, bool) or not isinstance(dpi, int) or not low <= dpi <= high:
        raise PlannerError(f"figure dpi must be an integer from {low} to {high}, got '{dpi}'")


def fitness_figure(result: dict) -> Figure | None:
    """Best F of every swarm against the generation (Fig. 3); None without history."""
    history = labels.history(result)
    if history is None:
        return None
    generations = labels.generations(result, history.shape[0])
    names = result.get("swarm_names") or [f"swarm {j + 1}" for j in range(history.shape[1])]
    fig, ax = _figure()
    for j in range(history.shape[1]):
        ax.plot(generations, history[:, j], lw=1.3, label=str(names[j]))
    shown = [history.ravel()]
    for name, fitness, evaluations in labels.stages(result):  # the polish or the refine
        ax.plot([generations[-1]], [fitness], "k*" if name == "polish" else "kP", ms=11,
                label=f"{'polished' if name == 'polish' else 'refined'} (+{evaluations} ev.)")
        shown.append([fitness])
    ax.plot(generations, labels.best_so_far(history), "k--", lw=1.6,
            label="best so far")
    _log_y(ax, np.concatenate(shown))
    ax.set_xlabel("generation (0: initial swarms)" if generations[0] == 0 else "generation")
    ax.set_ylabel("best fitness F [-]")
    ax.set_title(labels.title(result, "Best fitness of every swarm"))
    fig.legend(loc="outside right upper", fontsize=8)
    return fig


def base_position_figure(result: dict) -> Figure:
    """Base position change against time (Fig. 4), in millimetres."""
    t, p = _traj(result, "t"), _traj(result, "base_position")
    fig, ax = _figure()
    for k in range(3):
        ax.plot(t, 1e3 * (p[:, k] - p[0, k]), lw=1.5, label=f"{_AXES[k]}")
    start = ", ".join(f"{v:.4g}" for v in p[0])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("base position change p_b - p_b0 [mm]")
    ax.set_title(labels.title(result, "Base position"))
    ax.legend(title=f"p_b0 = [{start}] m", fontsize=9, title_fontsize=9)
    return fig


def base_attitude_figure(result: dict) -> Figure:
    """Base attitude change against time (Fig. 5), in degrees.

    Above: the rotation angle from the initial attitude, ``2 atan2(|v|, |w|)`` of
    ``q0^-1 q(t)``; below: that rotation as a rotation vector (axis times angle, in the
    initial base frame), component by component.
    """
    t = _traj(result, "t")
    angle, vector = rotation_from_first_deg(_traj(result, "base_quaternion_wxyz"))
    fig = Figure(figsize=(_SIZE[0], _SIZE[1] * 1.2), layout="constrained")
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(1, 2))
    top.plot(t, angle, color="k", lw=1.5, label=f"angle (final {angle[-1]:.4g}°)")
    top.set_ylabel("angle [°]")
    top.legend(loc="upper left", fontsize=8)
    for k in range(3):
        bottom.plot(t, vector[:, k], lw=1.5, label=f"{_AXES[k]}")
    bottom.set_ylabel("rotation vector [°]")
    bottom.set_xlabel("time t [s]")
    bottom.legend(title="initial base frame", fontsize=8, title_fontsize=8)
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.set_title(labels.title(result, "Base attitude change"))
    return fig


def peak_attitude_figure(result: dict) -> Figure | None:
    """The base attitude change along the motion against ``[objective] peak_attitude_deg``.

    The rotation angle from the initial attitude (as in :func:`base_attitude_figure`) with the
    bound X as a line, the largest sample marked; None when the result has no bound (the key
    unset, or a result written before schema 1.3).
    """
    bound = result.get("peak_attitude_deg")
    if bound is None:
        return None
    t = _traj(result, "t")
    angle, _ = rotation_from_first_deg(_traj(result, "base_quaternion_wxyz"))
    fig, ax = _figure()
    ax.plot(t, angle, color="k", lw=1.5, label=f"angle (final {angle[-1]:.3g}°)")
    k = int(np.argmax(angle))
    kept = angle[k] <= bound
    ax.plot(t[k], angle[k], "o", color="tab:blue" if kept else "tab:red",
            label=f"peak {angle[k]:.4g}° at t = {t[k]:.2f} s")
    ax.axhline(bound, color="tab:red", ls="--", lw=1.2,
               label=f"peak_attitude_deg = {bound:g}°" + ("" if kept else " (exceeded)"))
    ax.set_ylim(bottom=0.0, top=1.15 * max(bound, float(angle.max())))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("attitude change [°]")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(labels.title(result, "Base attitude against its bound"))
    return fig


def joint_angles_figure(result: dict) -> Figure:
    """Joint angles against time (Fig. 6)."""
    return _joint_figure(result, "joints", "joint angle [rad]", "Joint angles", None)


def joint_rates_figure(result: dict) -> Figure:
    """Joint rates against time with the +/- rate bound (Fig. 7)."""
    return _joint_figure(result, "joint_rates", "joint rate [rad/s]", "Joint rates",
                         result.get("rate_limit"))


def joint_accelerations_figure(result: dict) -> Figure:
    """Joint accelerations against time with the +/- acceleration bound (Fig. 8)."""
    return _joint_figure(result, "joint_accelerations", "joint acceleration [rad/s²]",
                         "Joint accelerations", result.get("acceleration_limit"))


def ee_path_figure(result: dict) -> Figure:
    """3-D end-effector path with start, target, end and corrected end points (Fig. 9)."""
    path = _traj(result, "ee_position")
    fig = Figure(figsize=(6.0, 5.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    ax.plot(path[:, 0], path[:, 1], path[:, 2], color="tab:blue", lw=1.8, label="path")
    # (label, point, marker, size, filled, colour): the target is hollow and the largest so
    # that nearly coincident end points stay visible inside it.
    points = [("start", path[0], "*", 140, True, "tab:green"),
              ("target", result.get("ee_target"), "*", 260, False, "tab:red"),
              ("end", result.get("ee_final", path[-1]), "o", 30, True, "tab:blue"),
              ("corrected end", result.get("ee_corrected"), "*", 90, True, "magenta")]
    shown = [path]
    for label, point, marker, size, filled, color in points:
        if point is None:
            continue
        point = np.asarray(point, float)
        shown.append(point[None, :])
        ax.scatter(*point, marker=marker, s=size, label=label, depthshade=False,
                   facecolors=color if filled else "none", edgecolors=color, linewidths=1.4)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    lo, hi = np.vstack(shown).min(axis=0), np.vstack(shown).max(axis=0)
    half = max(0.5 * float(np.max(hi - lo)), 1e-3) * 1.1
    for setter, mid in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), 0.5 * (lo + hi)):
        setter(mid - half, mid + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_title(labels.title(result, "End-effector path"))
    ax.legend(loc="upper left", fontsize=8)
    return fig


def comparison_figure(results: list) -> Figure | None:
    """Best F so far against generations and against evaluations, one line per result (Fig. 10).

    Each legend entry ends with the plan's F as result.json records it (``fitness``, six
    significant digits); a star marks that F after the last generation (left) and after all the
    evaluations (right). On the right the swarm's own evaluations (``evaluations`` less the
    polish's and the refine's, :func:`labels.swarm_evaluations`) are taken as evenly spread over
    its generations, and the polish or refine that followed is a dotted step over its own
    evaluations (the refine's are its rollouts). Results without history are left out; None if
    none has one.
    """
    curves = []
    for result in results:
        history = labels.history(result)
        if history is not None:
            curves.append((result, labels.best_so_far(history)))
    if not curves:
        return None
    fig = Figure(figsize=(_SIZE[0] * 1.6, _SIZE[1]), layout="constrained")
    FigureCanvasAgg(fig)
    by_generation, by_evaluation = fig.subplots(1, 2, sharey=True)
    shown = []
    for result, best in curves:
        stages = labels.stages(result)
        final = labels.fitness(result, stages[-1][1] if stages else best[-1])
        label = labels.label(result) + f", F = {labels.number(final)}"
        generations = labels.generations(result, best.size)
        line, = by_generation.plot(generations, best, lw=1.6, label=label)
        color = line.get_color()
        by_generation.plot([generations[-1]], [final], "*", ms=10, color=color)
        swarm = labels.swarm_evaluations(result)
        if swarm is not None:
            spent = swarm * np.arange(1, best.size + 1) / best.size
            by_evaluation.plot(spent, best, lw=1.6, color=color, label=label)
            steps = np.cumsum([swarm] + [evaluations for _, _, evaluations in stages])
            if stages:  # the polish / refine, drawn as a step after the swarm's budget
                by_evaluation.plot(steps, [best[-1]] + [f for _, f, _ in stages], ":",
                                   lw=1.4, color=color)
            by_evaluation.plot([steps[-1]], [final], "*", ms=10, color=color)
        shown += [best, [final] + [f for _, f, _ in stages]]
    _log_y(by_generation, np.concatenate(shown))
    by_generation.set_xlabel("generation")
    by_generation.xaxis.set_major_locator(MaxNLocator(integer=True))
    by_generation.set_ylabel("best fitness so far F [-]")
    by_evaluation.set_xlabel("objective evaluations (the swarm's spread evenly over its "
                             "generations,\ndotted: the polish's or refine's; stars: the plan's "
                             "F in result.json)")
    by_generation.legend(fontsize=8)
    for ax in (by_generation, by_evaluation):
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("Optimizer comparison")
    return fig


_PER_RESULT = (
    ("fitness-per-swarm", fitness_figure),
    ("base-position", base_position_figure),
    ("base-attitude", base_attitude_figure),
    ("peak-attitude", peak_attitude_figure),
    ("joint-angles", joint_angles_figure),
    ("joint-rates", joint_rates_figure),
    ("joint-accelerations", joint_accelerations_figure),
    ("ee-path", ee_path_figure),
)


def _joint_figure(result, key, ylabel, title, bound):
    t, values = _traj(result, "t"), _traj(result, key)
    names = result.get("joint_names") or [f"joint {j + 1}" for j in range(values.shape[1])]
    fig, ax = _figure()
    for j in range(values.shape[1]):
        ax.plot(t, values[:, j], lw=1.4, label=str(names[j]))
    bounds = None if bound is None else np.broadcast_to(np.asarray(bound, float),
                                                        (values.shape[1],))
    if bounds is not None and np.ptp(bounds) == 0:
        for sign in (1, -1):
            ax.axhline(sign * bounds[0], color="tab:red", ls="--", lw=1.2,
                       label=f"±bound ({bounds[0]:.3g})" if sign > 0 else None)
    elif bounds is not None:  # per-joint limits, each in its joint's colour
        for j, line in enumerate(ax.get_lines()[:values.shape[1]]):
            for sign in (1, -1):
                ax.axhline(sign * bounds[j], color=line.get_color(), ls="--", lw=0.9,
                           label=f"±bound {names[j]} ({bounds[j]:.3g})" if sign > 0 else None)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(labels.title(result, title))
    fig.legend(loc="outside right upper", fontsize=8)
    return fig


def _figure():
    fig = Figure(figsize=_SIZE, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.grid(alpha=0.3)
    return fig, ax


def _save(fig: Figure, path: Path, format: str = "png", dpi: int = DPI) -> Path:
    buffer = io.BytesIO()
    with rc_context({"svg.hashsalt": "ffplanner"}):  # SVG ids from the content, not a random salt
        fig.savefig(buffer, format=format, dpi=dpi, metadata=_NO_DATE[format])
    return atomic_write_bytes(path, buffer.getvalue())


def _traj(result, key) -> np.ndarray:
    return np.asarray(result["trajectory"][key], dtype=float)


def _log_y(ax, values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    if not np.all(values > 0):
        ax.set_yscale("symlog", linthresh=1e-6)
        return
    ax.set_yscale("log")
    if values.max() < 10.0 * values.min():  # less than a decade: plain numbers read better
        plain = FuncFormatter(lambda value, _: f"{value:.4g}")
        ax.yaxis.set_major_formatter(plain)
        ax.yaxis.set_minor_formatter(plain)
