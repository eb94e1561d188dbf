"""Command line: ``python -m planner.solve`` plans the paper's case (or a configured one).

Exit codes: 0 success, 2 bad input (one line on stderr, nothing written), 3 plan written but
flagged (the end effector does not reach the target: one ``warning:`` line), 130 interrupted
(the best plan so far is written with ``interrupted: true``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from .api import problem_from_settings, write_plan
from .config import companion_config, companion_config_text, load_settings
from .exceptions import OutputError, PlannerError
from .export import DEFAULT_RATE, EXPORT_NAMES, sample_times, write_exports
from .io import atomic_write_text
from .optimizers import OPTIMIZERS
from .parallel import default_workers
from .plan import evaluate_coefficients, optimize
from .progress import Progress
from .report import result_document

EXIT_BAD_INPUT = 2
EXIT_FLAGGED = 3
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
    p.add_argument("--optimizer", help=f"one of {', '.join(OPTIMIZERS)} (default: mspso)")
    p.add_argument("--seed", help="random seed (default: 0)")
    p.add_argument("--generations", help="generation budget (default: the paper's)")
    p.add_argument("--workers", help="worker processes (default: all cores)")
    p.add_argument("--no-polish", action="store_true",
                   help="skip the final L-BFGS-B polish of the best point (the swarm alone)")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out/)")
    p.add_argument("--plots", action="store_true", help="also write OUT/figures/*.png")
    p.add_argument("--export", nargs="?", const=str(DEFAULT_RATE), metavar="HZ",
                   help=f"also write OUT/{EXPORT_NAMES['csv']} and OUT/{EXPORT_NAMES['jtraj']} "
                   f"sampled at HZ (default {DEFAULT_RATE:g}); see python -m planner.export")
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


def _term_line(doc: dict) -> str:
    """``F = sum of term / scale``, each term's share named."""
    shares = [f"{doc['terms'][k] / doc['weights'][k]:.4g} {k}" for k in doc["terms"]]
    return f"F = {doc['fitness']:.4f} = " + " + ".join(shares)


def _summary(doc: dict) -> str:
    t, peak, err = doc["terms"], doc["base_peak"], doc["base_error"]
    miss_mm = doc["ee_miss"] * 1e3
    reach = {"exact": "exact reach", "paper": "paper reach: plan, then the (6.8)-(6.9) "
             "correction", "joints": "joint target"}[doc["reach"]]
    lines = [
        _term_line(doc),
        f"  attitude = ||dq|| = sin(phi/2) = {t['attitude']:.3e}; position = ||dp|| "
        f"[m]; rate, acceleration = amount over the joint limits (0 = within); reach = "
        f"end-effector miss over the tolerance [m]",
        f"base attitude change {err['attitude_deg']:.4f} deg at the end "
        f"(peak {peak['attitude_deg']:.3f} deg at t = {peak['attitude_t']:.2f} s)",
        f"base position error {np.linalg.norm(err['position']) * 1e3:.3f} mm at the end "
        f"(peak {peak['position'] * 1e3:.2f} mm at t = {peak['position_t']:.2f} s)",
        f"end effector {miss_mm:.3g} mm from the target at the end: "
        f"{'reached' if doc['reached'] else 'NOT reached'} ({reach})",
    ]
    if doc["reach"] == "paper" and doc.get("first_motion"):
        first = doc["first_motion"]
        lines.append(f"  before the correction: {first['ee_miss'] * 1e3:.2f} mm from the target, "
                     f"base {first['attitude_deg']:.4f} deg, "
                     f"{first['position_error'] * 1e3:.3f} mm, F = {first['fitness']:.4f}")
    if doc.get("refine"):
        r = doc["refine"]
        lines.append(f"refine (SLSQP on path and Theta_d): F {r['start_fitness']:.6f} -> "
                     f"{r['fitness']:.6f} in {r['evaluations']} rollouts (from the {r['start']} "
                     "start)")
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


def run(argv=None) -> int:
    """Run the command line; returns the exit code."""
    argv, coefficient_args = _split_coefficients(argv)
    args = build_parser().parse_args(argv)
    args.coefficients = coefficient_args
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
    export_rate = _export_rate(args.export)
    progress = Progress(enabled=not args.quiet)

    problem = problem_from_settings(settings)
    if coefficients is not None:
        plan = evaluate_coefficients(problem, coefficients)
    else:
        params = OPTIMIZERS[optimizer][1]()
        total = params.generations if generations is None else generations
        progress.stage("search", total, "gen")
        try:
            plan = optimize(problem, optimizer, seed, generations, workers, progress.generation,
                            polish_evaluations=polish,
                            refine=problem.solver.refine and not args.no_polish,
                            polish_callback=progress.polish, stage_callback=progress.begin)
        finally:
            progress.close()
        if plan.interrupted and plan.optimization.evaluations == 0:
            raise KeyboardInterrupt  # stopped before any plan was evaluated
    progress.begin("correction" if problem.task.reach == "paper" else "result")
    try:
        doc = result_document(plan)  # the executed plan: the correction, if any, and samples
    finally:
        progress.close()
    doc["workers"] = workers
    doc["ee_frame"] = settings.ee_frame
    write_plan(plan, out, doc)
    if problem.robot.urdf_text is not None:  # a composed arm: its config beside its URDF
        urdf = Path(doc["robot"])
        atomic_write_text(companion_config(urdf), companion_config_text(settings.robot, urdf.name))
    if export_rate is not None:
        write_exports(doc, out, export_rate)
    if write_figures is not None:
        write_figures([doc], out / "figures")
    for warning in doc["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    if not args.quiet:
        print(_summary(doc))
        print(f"wrote {out / 'result.json'}")
    if doc["interrupted"]:
        return EXIT_INTERRUPTED
    return 0 if doc["reached"] else EXIT_FLAGGED


def _figure_writer():
    """``planner.plots.write_figures``, imported before the search so a missing one fails early."""
    try:
        from .plots import write_figures
    except ImportError as exc:
        raise PlannerError(f"--plots is not available ({exc}); run without --plots") from None
    return write_figures


def _export_rate(value):
    """The ``--export`` rate [Hz], checked before the search (None without ``--export``)."""
    if value is None:
        return None
    try:
        rate = float(value)
    except ValueError:
        raise PlannerError(f"--export must be a rate in Hz, got '{value}'") from None
    sample_times(1.0, rate)  # raises on a rate <= 0 or not finite
    return rate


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
