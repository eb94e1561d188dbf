"""Redraw the disturbance map of a sweep: ``python -m viz.map OUT [--out PNG]``.

``python -m planner.sweep`` writes ``OUT/map.png`` itself when it finishes; this command draws
it again from the rows there, e.g. of a sweep still running or interrupted, or into another file.
The figure is :func:`viz.sweep_map.draw_map` (heatmap slices per height, unreachable targets
marked ``x``, the least disturbed a white star). Bad input prints one line on stderr and exits
with code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.core.errors import PlannerError

from .sweep_map import write_map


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
