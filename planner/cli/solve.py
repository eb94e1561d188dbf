"""Command line: ``python -m planner.solve`` plans the paper's case (or a configured one).

Exit codes: 0 success, 2 bad input (one line on stderr, nothing written), 3 plan written but
flagged (one ``warning:`` line per flag), 130 / 143 interrupted by SIGINT / SIGTERM (the best plan
so far is written with ``interrupted: true``; a second signal while it is saved is recorded, not
obeyed).
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import warnings
from pathlib import Path

import numpy as np

from planner.api import problem_from_settings
from planner.cli.hooks import FIGURE_DPI, FIGURE_FORMATS, check_figure_options, figure_writer
from planner.cli.interrupts import STARTUP_SIGNALS, Interrupts
from planner.cli.progress import Progress
from planner.config.assemble import config_files, run_options
from planner.config.files import (
    STANDARD_ROBOTS,
    companion_config,
    load_settings,
)
from planner.config.run import check_optimizer
from planner.core.errors import OutputError, PlannerError
from planner.core.io import check_output_dir
from planner.export.formats import (
    DEFAULT_RATE,
    EXPORT_NAMES,
    check_rate,
    check_sample_count,
    export_outputs,
    write_exports,
)
from planner.export.rosbag import check_bag_folder
from planner.model.mount import composed_urdf_name
from planner.optimizers import OPTIMIZERS
from planner.results.pipeline import run_plan
from planner.results.summary import summary
from planner.solve.kernels import compile_stage, precompile_in_background
from planner.solve.observer import DOCUMENT_STAGES, Observer
from planner.solve.parallel import max_workers, resolved_workers

EXIT_BAD_INPUT = 2
EXIT_FLAGGED = 3
EXIT_INTERRUPTED = 130


class _Once(argparse.Action):
    """Store an option's value, refusing a second one (argparse keeps the last in silence)."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given", set())
        if self.dest in given:
            parser.error(f"{'/'.join(self.option_strings)} given twice; give it once")
        given.add(self.dest)
        setattr(namespace, self.dest, values)


class _Parser(argparse.ArgumentParser):
    """One error line and exit 2; every single-value option given at most once."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.register("action", None, _Once)
        self.register("action", "store", _Once)

    def error(self, message):  # one line, exit 2
        raise PlannerError(f"{message} (see --help)")


#: The options whose values run-time code takes out of argv itself (negative numbers).
_SPLIT_OPTIONS = ("--coefficients", "--target")


def _check_given_once(argv) -> None:
    """Refuse a second ``--coefficients`` or ``--target`` (taken out of argv before argparse)."""
    for option in _SPLIT_OPTIONS:
        if argv.count(option) > 1:
            raise PlannerError(f"{option} given twice; give it once (see --help)")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``python -m planner.solve``."""
    p = _Parser(prog="python -m planner.solve", description=__doc__.splitlines()[0])
    p.add_argument("--config", metavar="FILE", help="TOML config layered over configs/paper.toml "
                   "(default: configs/default.toml over it)")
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
                   help="the swarm alone: skip the L-BFGS-B polish (paper reach) and the "
                        "SLSQP refine (exact reach) of its best point")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out/)")
    p.add_argument("--plots", action="store_true",
                   help="also write the figures OUT/figures/*.png (*.pdf, *.svg: --format)")
    p.add_argument("--format", metavar="png|pdf|svg",
                   help=f"file format of --plots's figures, one of {', '.join(FIGURE_FORMATS)} "
                        "(default: png)")
    p.add_argument("--dpi", metavar="N",
                   help=f"resolution of --plots's PNG figures [dots per inch], {FIGURE_DPI[0]} "
                        f"to {FIGURE_DPI[1]} (default: 120)")
    p.add_argument("--export", nargs="?", const=str(DEFAULT_RATE), metavar="HZ",
                   help=f"also write OUT/{EXPORT_NAMES['csv']}, OUT/{EXPORT_NAMES['jtraj']} "
                   f"and the ROS 2 bag OUT/{EXPORT_NAMES['rosbag2']}/ sampled at HZ (default "
                   f"{DEFAULT_RATE:g}); see python -m planner.export")
    p.add_argument("--quiet", action="store_true", help="no progress or summary")
    return p


def int_arg(name, value, minimum):
    """``--name value`` as an integer >= ``minimum``; a :class:`PlannerError` otherwise."""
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


def _output_names(settings, plots: bool, export: bool = False) -> list[str]:
    """Files of the output folder a run replaces (checked before the search)."""
    names = ["result.json"]
    if settings.robot in STANDARD_ROBOTS:
        urdf = composed_urdf_name(settings.robot)
        names += [urdf, companion_config(urdf).name]
    names += export_outputs() if export else []
    return names + (["figures/"] if plots else [])


def _split_target(argv):
    """Take the 3 values after ``--target`` out of argv (argparse mistakes -5e-17 for a flag)."""
    if "--target" not in argv:
        return argv, None
    i = argv.index("--target")
    values = argv[i + 1:i + 4]
    if len(values) < 3 or any(v.startswith("--") for v in values):
        raise PlannerError("--target needs 3 numbers X Y Z [m] (see --help)")
    return argv[:i] + argv[i + 4:], values


def run(argv=None, interrupts: Interrupts | None = None) -> int:
    """Run the command line; returns the exit code."""
    interrupts = Interrupts() if interrupts is None else interrupts
    argv = list(sys.argv[1:] if argv is None else argv)
    _check_given_once(argv)
    argv, coefficient_args = _split_coefficients(argv)
    argv, target_args = _split_target(argv)
    args = build_parser().parse_args(argv)
    vars(args).pop("_given", None)
    args.coefficients, args.target = coefficient_args, target_args
    figure_options = _figure_options(args)
    out = Path(args.out)
    check_output_dir(args.out)
    # the paper family's coefficients: without --config, the paper's method (no configs/default)
    settings = load_settings(args.config, args.robot, default_method=args.coefficients is None)
    check_output_dir(out, _output_names(settings, args.plots, args.export is not None))
    if args.export is not None:  # a file or a folder of other files there is not a bag: refused
        check_bag_folder(out / EXPORT_NAMES["rosbag2"])
    options = _run_options(args, settings)
    coefficients = _coefficients(args.coefficients)
    write_figures = _figure_writer(figure_options) if args.plots else None
    export_rate = _export_rate(args.export, settings)
    progress = Progress(enabled=not args.quiet)
    target = {} if args.target is None else {
        "target_position": [_float_arg("target", v) for v in args.target]}
    precompile_in_background()  # first run: kernels compiled meanwhile (planner.solve.kernels)
    with compile_stage(progress):  # the clearance model's and the IK's kernels, first run
        problem = problem_from_settings(settings, **target)
    result = run_plan(problem, options, config_files=config_files(settings),
                      coefficients=coefficients, observer=_Watch(progress, interrupts))
    doc = result.document
    try:  # a plan whose F is not finite is refused there, nothing written
        result.write(out, _stage_writer(write_figures, problem, export_rate))
    except (ValueError, OverflowError, RuntimeError) as exc:  # matplotlib's own errors
        raise OutputError(f"cannot draw the figures: {_one_line(exc)}") from None
    return _report(doc, out, args.quiet, interrupts)


def _run_options(args, settings):
    """The config's run options with the command line's over them, each flag checked."""
    options = run_options(settings)
    given = args.optimizer is not None  # an empty --optimizer '' is refused, not the default
    optimizer = check_optimizer(args.optimizer if given else options.optimizer,
                                "--optimizer" if given else "[optimizer] name")
    seed = None if args.seed is None else int_arg("seed", args.seed, 0)
    generations = (None if args.generations is None
                   else int_arg("generations", args.generations, 0))
    workers = resolved_workers(None if args.workers is None
                               else int_arg("workers", args.workers, 1))
    if workers > max_workers():
        raise PlannerError(f"--workers {workers} is more than this machine can run: at most "
                           f"{max_workers()} (4 per core, within the open-file limit)")
    options = options.overridden(optimizer=optimizer, seed=seed, generations=generations,
                                 workers=workers)
    if args.no_polish:  # the swarm alone: neither the polish nor the refine stage
        options = dataclasses.replace(options, polish_evaluations=0, refine=False)
    return options


class _Watch(Observer):
    """The run's progress bars, and the signals: one stops the search, none loses the plan."""

    def __init__(self, progress: Progress, interrupts: Interrupts):
        self.progress, self.interrupts = progress, interrupts

    def on_stage(self, name: str, total: int | None = None) -> None:
        if name in DOCUMENT_STAGES:  # from here on a signal is recorded: the plan is being saved
            self.interrupts.armed = False
        self.progress.on_stage(name, total)

    def on_generation(self, info) -> bool:
        self.progress.on_generation(info)
        # a signal whose KeyboardInterrupt was absorbed elsewhere still stops the run
        return self.interrupts.signum is not None

    def on_polish(self, evaluations: int, budget: int) -> None:
        self.progress.on_polish(evaluations, budget)

    def on_end(self) -> None:
        self.progress.on_end()


def _report(doc: dict, out: Path, quiet: bool, interrupts: Interrupts) -> int:
    """Print the warnings, the summary and what was saved; return the exit code."""
    for warning in doc["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    if not quiet:
        print(summary(doc))
        print(f"wrote {out / 'result.json'}")
    if interrupts.signum is not None:
        what = ("the best plan so far" if doc["interrupted"]
                else "the plan was complete and was saved whole")
        print(f"interrupted ({interrupts.name}): {what} in {out / 'result.json'}",
              file=sys.stderr)
        return 128 + interrupts.signum
    if doc["interrupted"]:
        return EXIT_INTERRUPTED
    return EXIT_FLAGGED if doc["warnings"] else 0


def _coefficients(values):
    """The ``--coefficients`` values as floats (None if not given)."""
    if values is None:
        return None
    try:
        return np.array([float(c) for c in values])
    except ValueError:
        bad = next(c for c in values if not _is_float(c))
        raise PlannerError(f"--coefficients must be numbers, got '{bad}'") from None


def _stage_writer(write_figures, problem, export_rate):
    """The write's hook into the staged output, so that every file is all or nothing.

    The figures if asked, then the ``--export`` files, written into the staging folder beside
    the figures' folder (the composed URDF and its companion config are the write's own).
    """
    if write_figures is None and export_rate is None:
        return None

    def write(docs, figures):
        if write_figures is not None:
            write_figures(docs, figures)
        stage, doc = Path(figures).parent, docs[0]
        if export_rate is not None:
            write_exports(doc, stage, export_rate, robot=problem.robot)
    return write


def _export_rate(value, settings):
    """The ``--export`` rate [Hz], checked before the search (None without ``--export``).

    The rate must lie in :data:`planner.export.formats.RATE_RANGE`; the samples of the task's
    duration are counted against :data:`~planner.export.formats.MAX_SAMPLES` (a minimum-time
    plan's duration, or a correction's, is known only once planned: checked when written).
    """
    if value is None:
        return None
    rate = check_rate(value, "--export")
    if settings.minimum_time is None:
        check_sample_count(settings.task.duration, rate, "--export")
    return rate


def _figure_options(args) -> dict:
    """``--format`` and ``--dpi`` checked, as the writer's keywords (only those given).

    Without ``--plots`` they would draw nothing, so they are refused.
    """
    given = [flag for flag, value in (("--format", args.format), ("--dpi", args.dpi))
             if value is not None]
    if given and not args.plots:
        raise PlannerError(f"{' and '.join(given)}: only for the figures of --plots; add --plots")
    return check_figure_options(args.format, args.dpi)


def _figure_writer(options: dict):
    """The plan's figure writer (:func:`planner.cli.hooks.figure_writer`), loaded up front.

    Loaded before the search, so that a missing one fails early (exit 2, nothing written);
    ``options`` (``--format``, ``--dpi``) are bound to it.
    """
    try:
        return figure_writer("plan", **options)
    except PlannerError as exc:
        raise PlannerError(f"--plots is not available ({exc}); run without --plots") from None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def main(argv=None) -> int:
    """Entry point: bad input becomes one line on stderr and exit code 2.

    SIGINT and SIGTERM are handled by :class:`Interrupts` during the whole run; numpy's
    floating-point warnings are silenced (non-finite values are checked where they matter: a
    non-finite plan is an error, not a result).
    """
    interrupts = Interrupts()
    try:
        with interrupts.installed(), warnings.catch_warnings(), \
                np.errstate(all="ignore"):
            if STARTUP_SIGNALS:  # Ctrl-C or SIGTERM while the libraries loaded
                interrupts.signum = STARTUP_SIGNALS[0]
                raise KeyboardInterrupt
            warnings.simplefilter("ignore", RuntimeWarning)
            return run(argv, interrupts)
    except PlannerError as exc:
        print(f"error: {_one_line(exc) or type(exc).__name__}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted before a plan existed; result.json not written", file=sys.stderr)
        return 128 + (interrupts.signum or signal.SIGINT)


if __name__ == "__main__":
    sys.exit(main())
