"""Command line: ``python -m planner.solve`` plans the paper's case (or a configured one).

Exit codes: 0 success, 2 bad input (one line on stderr, nothing written), 130 interrupted
(the best plan so far is written with ``interrupted: true``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from .api import problem_from_settings, write_plan
from .config import load_settings
from .exceptions import OutputError, PlannerError
from .optimizers import OPTIMIZERS
from .parallel import default_workers
from .plan import evaluate_coefficients, optimize
from .report import result_document

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise PlannerError(f"{message} (see --help)")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``python -m planner.solve``."""
    p = _Parser(prog="python -m planner.solve", description=__doc__.splitlines()[0])
    p.add_argument("--config", metavar="FILE", help="TOML config layered over configs/paper.toml")
    p.add_argument("--robot", metavar="URDF|ur5|panda", help="robot URDF or standard arm")
    p.add_argument("--coefficients", nargs="+", metavar="A",
                   help="evaluate these 2n coefficients a_16 a_17 a_26 ... (t in s) "
                   "instead of optimizing")
    p.add_argument("--target", nargs=3, metavar=("X", "Y", "Z"),
                   help="target position [m] (inertial), instead of the config's target")
    p.add_argument("--optimizer", help=f"one of {', '.join(OPTIMIZERS)} (default: mspso)")
    p.add_argument("--seed", help="random seed (default: 0)")
    p.add_argument("--generations", help="generation budget (default: the paper's)")
    p.add_argument("--workers", help="worker processes (default: all cores)")
    p.add_argument("--no-polish", action="store_true",
                   help="skip the final L-BFGS-B polish of the best point (the swarm alone)")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out/)")
    p.add_argument("--plots", action="store_true", help="also write OUT/figures/*.png")
    p.add_argument("--quiet", action="store_true", help="no progress or summary")
    return p


def _int_arg(name, value, minimum):
    try:
        number = int(value)
    except (TypeError, ValueError):
        raise PlannerError(f"--{name} must be an integer, got '{value}'") from None
    if number < minimum:
        raise PlannerError(f"--{name} must be >= {minimum}, got {number}")
    return number


def _float_arg(name, value):
    if not _is_float(value) or not np.isfinite(float(value)):
        raise PlannerError(f"--{name} must be finite numbers, got '{value}'")
    return float(value)


def _check_out(path: Path) -> None:
    """Fail early, without creating anything, if ``path`` cannot become the output folder."""
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"output path {path} is a file, not a folder: choose another --out")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"output folder {path} is not writable")
        return
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot create output folder {path}: {parent} is not a writable "
                          "folder")


class _Progress:
    """A one-line progress bar on stderr (only on a terminal)."""

    def __init__(self, total: int, enabled: bool):
        self.total = max(total, 1)
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()

    def __call__(self, info):
        if self.enabled:
            frac = min(info.generation / self.total, 1.0)
            bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
            sys.stderr.write(f"\r[{bar}] gen {info.generation}/{self.total}  best F "
                             f"{info.best_f:.4g}  evals {info.evaluations}  "
                             f"{time.perf_counter() - self.start:.1f} s")
            sys.stderr.flush()
        return None

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")


def _summary(doc: dict) -> str:
    t = doc["terms"]
    lines = [
        f"F = {doc['fitness']:.4f}  (attitude {t['attitude']:.3e}, position {t['position']:.3e} m,"
        f" rate {t['rate']:.3e} rad/s, acceleration {t['acceleration']:.3e} rad/s^2)",
        f"base attitude error {doc['base_error']['attitude_deg']:.4f} deg, base position error "
        f"{np.linalg.norm(doc['base_error']['position']) * 1e3:.3f} mm",
    ]
    if doc.get("ee_error") is not None:
        lines.append(
            f"end effector: {np.linalg.norm(doc['ee_final_error']) * 1e3:.2f} mm from the target "
            f"before correction, {np.linalg.norm(doc['ee_error']) * 1e3:.2e} mm after")
    if doc.get("polish"):
        p = doc["polish"]
        lines.append(f"polish: F {p['start_fitness']:.6f} -> {p['fitness']:.6f} in "
                     f"{p['evaluations']} evaluations ({p['status']})")
    lines.append(f"{doc['evaluations']} evaluations, {doc['generations']} generations, "
                 f"{doc['wall_time_s']:.2f} s ({doc['status']})")
    return "\n".join(lines)


def _split_coefficients(argv):
    """Take the values after ``--coefficients`` out of argv (argparse mistakes -1e-5 for a flag).

    Values run until the next token that starts with ``--``.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--coefficients" not in argv:
        return argv, None
    i = argv.index("--coefficients")
    j = i + 1
    while j < len(argv) and not argv[j].startswith("--"):
        j += 1
    values = argv[i + 1:j]
    if not values:
        raise PlannerError("--coefficients needs 2n numbers a_16 a_17 a_26 ... (t in s)")
    return argv[:i] + argv[j:], values


def _split_target(argv):
    """Take the 3 values after ``--target`` out of argv (argparse mistakes -5e-17 for a flag)."""
    if "--target" not in argv:
        return argv, None
    i = argv.index("--target")
    values = argv[i + 1:i + 4]
    if len(values) < 3 or any(v.startswith("--") for v in values):
        raise PlannerError("--target needs 3 numbers X Y Z [m] (see --help)")
    return argv[:i] + argv[i + 4:], values


def run(argv=None) -> int:
    """Run the command line; returns the exit code."""
    argv, coefficient_args = _split_coefficients(argv)
    argv, target_args = _split_target(argv)
    args = build_parser().parse_args(argv)
    args.coefficients, args.target = coefficient_args, target_args
    out = Path(args.out)
    _check_out(out)
    settings = load_settings(args.config, args.robot)
    opt = settings.optimizer
    optimizer = args.optimizer or opt.get("name", "mspso")
    if optimizer not in OPTIMIZERS:
        given = "--optimizer" if args.optimizer else "[optimizer] name"
        raise PlannerError(f"unknown optimizer '{optimizer}' ({given}); choose one of "
                           f"{', '.join(OPTIMIZERS)}")
    seed = _int_arg("seed", args.seed, 0) if args.seed is not None else opt.get("seed", 0)
    generations = (_int_arg("generations", args.generations, 0) if args.generations is not None
                   else opt.get("generations"))
    polish = 0 if args.no_polish else opt.get("polish_evaluations")
    workers = (_int_arg("workers", args.workers, 1) if args.workers is not None
               else default_workers())
    coefficients = None
    if args.coefficients is not None:
        try:
            coefficients = np.array([float(c) for c in args.coefficients])
        except ValueError:
            bad = next(c for c in args.coefficients if not _is_float(c))
            raise PlannerError(f"--coefficients must be numbers, got '{bad}'") from None
    write_figures = _figure_writer() if args.plots else None

    target = {} if args.target is None else {
        "target_position": [_float_arg("target", v) for v in args.target]}
    problem = problem_from_settings(settings, **target)
    if coefficients is not None:
        plan = evaluate_coefficients(problem, coefficients)
    else:
        params = OPTIMIZERS[optimizer][1]()
        total = params.generations if generations is None else generations
        progress = _Progress(total, not args.quiet)
        try:
            plan = optimize(problem, optimizer, seed, generations, workers, progress,
                            polish_evaluations=polish)
        finally:
            progress.close()
        if plan.interrupted and plan.optimization.evaluations == 0:
            raise KeyboardInterrupt  # stopped before any plan was evaluated
    doc = result_document(plan)
    doc["workers"] = workers
    write_plan(plan, out, doc)
    if write_figures is not None:
        write_figures([doc], out / "figures")
    for warning in doc["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    if not args.quiet:
        print(_summary(doc))
        print(f"wrote {out / 'result.json'}")
    return EXIT_INTERRUPTED if doc["interrupted"] else 0


def _figure_writer():
    """``planner.plots.write_figures``, imported before the search so a missing one fails early."""
    try:
        from .plots import write_figures
    except ImportError as exc:
        raise PlannerError(f"--plots is not available ({exc}); run without --plots") from None
    return write_figures


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def main(argv=None) -> int:
    """Entry point: bad input becomes one line on stderr and exit code 2."""
    try:
        return run(argv)
    except PlannerError as exc:
        print(f"error: {_one_line(exc) or type(exc).__name__}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted before a plan existed; result.json not written", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
