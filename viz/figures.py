"""Write the paper's figures: ``python -m viz.figures RESULT.json [...] --out DIR [--format F]``.

One result gives Figs. 3-9 (fitness per swarm, base position, base attitude, joint angles,
rates, accelerations, end-effector path); several results give each result's figures
(prefixed ``r1-<optimizer>-``, ...) and the optimizer comparison (Fig. 10).
``--format png|pdf|svg`` (default png) and ``--dpi N`` (default 120, the PNG's resolution) choose
the files. See :mod:`viz.plots` for the file names.

Bad input (a missing file, invalid JSON, a missing field, a format or dpi not accepted) prints one
line on stderr and exits with code 2 before any figure is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.core.errors import OutputError, PlannerError
from planner.core.io import check_output_dir, staged_output
from planner.results.schema import FIGURE_FIELDS

from .plots import DPI, DPI_RANGE, FORMATS, write_figures
from .result import load_result


class _Parser(argparse.ArgumentParser):
    """Argument parser whose usage errors are one line and exit code 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Return the command-line parser."""
    parser = _Parser(prog="python -m viz.figures", description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="+", metavar="RESULT.json",
                        help="result files written by python -m planner.solve")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="folder for the figure files (created if missing)")
    parser.add_argument("--format", choices=FORMATS, default="png",
                        help="file format of the figures (default: png)")
    parser.add_argument("--dpi", type=_dpi, default=DPI, metavar="N",
                        help=f"resolution of the PNG files [dots per inch], {DPI_RANGE[0]} to "
                             f"{DPI_RANGE[1]} (default: {DPI}); PDF and SVG are vector files")
    return parser


def _dpi(text: str) -> int:
    """``--dpi``: an integer within :data:`viz.plots.DPI_RANGE` (argparse reports the error)."""
    low, high = DPI_RANGE
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got '{text}'") from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"must be from {low} to {high}, got {value}")
    return value


def main(argv=None) -> int:
    """Run the command line; return the exit code."""
    args = build_parser().parse_args(argv)
    try:
        check_output_dir(args.out)
        results = [load_result(path, FIGURE_FIELDS) for path in args.results]
        with staged_output(args.out) as stage:  # every figure appears, or none
            try:
                staged = write_figures(results, stage, format=args.format, dpi=args.dpi)
            except (ValueError, OverflowError, RuntimeError) as exc:  # matplotlib's own
                raise OutputError(f"cannot draw the figures: {exc}") from None
        written = [args.out / path.relative_to(stage) for path in staged]
    except PlannerError as exc:
        print(f"viz.figures: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
