"""The trade-off of the peak base attitude (``python -m bench.peak``'s rows) as one figure.

Left: the least ``[objective] peak_attitude_deg`` that plans at exit 0 against the motion's
duration: at each fixed t_f, and the same paths retimed to their least duration within the
limits (``duration = "min"``). Right: the final attitude change against the peak of the saved
motion, for every bound tried (kept: filled; flagged: open), with the tolerance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plots import DPI, _figure, _save


def tradeoff_figure(rows: list, tolerance_deg: float = 1e-3):
    """The figure of ``rows`` (dicts with :data:`bench.peak.COLUMNS`' keys)."""
    fig, left = _figure()
    fig.set_size_inches(11.0, 4.3)
    left.remove()
    left, right = fig.subplots(1, 2)
    for ax in (left, right):
        ax.grid(alpha=0.3)
    nominal = sorted({r["duration_nominal"] for r in rows})
    least = []
    for t in nominal:
        kept = [r for r in rows if r["duration_nominal"] == t and r["mode"] == "fixed"
                and r["exit"] == 0]
        if kept:
            least.append((t, min(r["peak_bound_deg"] for r in kept)))
    if least:
        left.plot(*np.array(least).T, "o-", color="k", label="least X at fixed t_f")
    fast = []
    for t in nominal:
        kept = [r for r in rows if r["duration_nominal"] == t and r["mode"] == "min"
                and r["exit"] == 0]
        if kept:
            best = min(kept, key=lambda r: r["peak_bound_deg"])
            fast.append((best["duration"], best["peak_bound_deg"]))
    if fast:
        left.plot(*np.array(sorted(fast)).T, "s--", color="tab:blue", mfc="none",
                  label="the same plans retimed to minimum time")
    left.set_xlabel("motion duration t_f [s]")
    left.set_ylabel("peak attitude bound X [°]")
    left.set_title("Least peak attitude against duration")
    left.legend(fontsize=8)
    for t in nominal:
        part = [r for r in rows if r["duration_nominal"] == t and r["mode"] == "fixed"]
        line = None
        for kept in (True, False):
            sel = [r for r in part if (r["exit"] == 0) == kept]
            if not sel:
                continue
            line = right.plot([r["peak_deg"] for r in sel],
                              [max(r["final_attitude_deg"], 1e-12) for r in sel], "o",
                              color=None if line is None else line[0].get_color(),
                              mfc=None if kept else "none",
                              label=f"t_f = {t:g} s" + ("" if kept else " (flagged)"))
    right.axhline(tolerance_deg, color="grey", ls="--", lw=1, label="tolerance")
    right.set_yscale("log")
    right.set_xlabel("peak attitude of the saved motion [°]")
    right.set_ylabel("final attitude change [°]")
    right.set_title("Final attitude against peak")
    right.legend(fontsize=8)
    return fig


def write_tradeoff(rows: list, path, dpi: int = DPI) -> Path:
    """Draw :func:`tradeoff_figure` to ``path`` (its extension is the format)."""
    path = Path(path)
    return _save(tradeoff_figure(rows), path, path.suffix.lstrip(".") or "png", dpi)
