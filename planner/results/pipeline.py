"""One pipeline: problem and run options in, the plan and its one result document out.

:func:`run_plan` is the call the command line (:mod:`planner.cli.solve`), the API
(:func:`planner.solve_problem`, then :meth:`PlanResult.write`) and the sweep
(:mod:`planner.cli.sweep`) all make, so for the same problem, options and config files they get
the same document and write the same ``result.json``. The search and the local stages are
:mod:`planner.solve.plan`'s; what the plan does when executed is :mod:`planner.results.outcome`'s;
the document is :func:`planner.results.document.result_document`'s. Progress goes to one
:class:`planner.solve.observer.Observer`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.config.files import composed_companion
from planner.config.run import RunOptions
from planner.core.errors import PlannerError
from planner.core.io import atomic_write_json, atomic_write_text, check_output_dir, staged_output
from planner.results.document import result_document
from planner.results.outcome import Outcome, finish
from planner.results.schema import ordered
from planner.solve.observer import Observer
from planner.solve.parallel import resolved_workers
from planner.solve.plan import Plan, evaluate_coefficients, optimize


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A plan with what it does when executed and its ``result.json`` document.

    It reads as the plan it holds (``x``, ``problem``, ``optimization``, ``coefficients``, ...)
    and :meth:`write` saves it as the command line does.

    Attributes
    ----------
    plan : Plan
        The search's (or the given coefficients') plan (:class:`planner.solve.plan.Plan`).
    outcome : Outcome
        What it does when executed (:func:`planner.results.outcome.finish`).
    document : dict
        The ``result.json`` document; ``robot`` names the robot's URDF, which :meth:`write`
        replaces by the copy it saves beside the result for a composed robot.
    options : RunOptions or None
        The options the run used (``workers`` resolved); None for a plan made without
        :func:`run_plan`.
    """

    plan: Plan
    outcome: Outcome
    document: dict
    options: RunOptions | None = None

    @property
    def problem(self):
        """The plan's problem (retimed, with ``duration = "min"``)."""
        return self.plan.problem

    @property
    def x(self) -> np.ndarray:
        """The decision vector (:attr:`planner.solve.plan.Plan.x`)."""
        return self.plan.x

    @property
    def fitness(self) -> float:
        """F of the executed plan (``result.json``'s ``fitness``)."""
        return self.outcome.fitness

    def __getattr__(self, name):
        # every other attribute of the plan: optimizer, seed, optimization, wall_time_s,
        # theta_final, refinement, coefficients, interrupted, evaluation()
        if name.startswith("__") or name == "plan":
            raise AttributeError(name)
        return getattr(self.plan, name)

    def write(self, out_dir, write_figures=None) -> Path:
        """Write ``OUT_DIR/result.json`` (and a composed robot's URDF, the figures) all or nothing.

        The files are built in a staging folder beside ``OUT_DIR`` and moved into place together
        (:func:`planner.core.io.staged_output`): a failure leaves the old output as it was.

        Parameters
        ----------
        out_dir : path
            Output folder, created if needed.
        write_figures : callable, optional
            ``write_figures([document], folder)``, e.g. :func:`viz.plots.write_figures`.

        Returns
        -------
        Path
            ``OUT_DIR/result.json``.
        """
        return write_document(self.document, self.problem.robot, out_dir, write_figures)


def write_document(document: dict, robot, out_dir, write_figures=None) -> Path:
    """Write a result ``document`` of a plan of ``robot`` as :meth:`PlanResult.write` does.

    A plan whose F is not finite is refused (:class:`~planner.core.errors.PlannerError`),
    nothing written: its rollout diverged, and no number of it can be trusted.
    """
    if not np.isfinite(document["fitness"]):
        raise PlannerError("the plan's F is not finite (the rollout diverged): check the robot's "
                           "masses and the task; nothing written")
    doc = dict(document)
    out = Path(out_dir)
    urdf_name = Path(robot.urdf_path).name
    # a composed arm's URDF, and its companion config: that URDF planned by its path is this task
    beside = [] if robot.urdf_text is None else [(urdf_name, robot.urdf_text)]
    companion = None if robot.urdf_text is None else composed_companion(urdf_name)
    beside += [] if companion is None else [companion]
    names = ["result.json"] + [name for name, _ in beside] + (
        ["figures/"] if write_figures is not None else [])
    check_output_dir(out, names)
    with staged_output(out) as stage:
        for name, text in beside:
            atomic_write_text(stage / name, text)
        if beside:
            doc["robot"] = str((out / urdf_name).resolve())
        atomic_write_json(stage / "result.json", ordered(doc))
        if write_figures is not None:
            write_figures([doc], stage / "figures")
    return out / "result.json"


def run_plan(problem, options: RunOptions = RunOptions(), *, config_files=(),
             coefficients=None, observer: Observer | None = None) -> PlanResult:
    """Solve ``problem`` as ``options`` say (or evaluate ``coefficients``): plan and document.

    Parameters
    ----------
    problem : PlanningProblem
    options : RunOptions
        The optimizer, seed, budgets, local stages and workers (None: every core).
    config_files : sequence of str
        The config files the run was built from (the document's ``config_files``).
    coefficients : array_like, optional
        The family's coefficients (t in s) to evaluate instead of searching
        (:func:`planner.solve.plan.evaluate_coefficients`).
    observer : Observer, optional
        Told of each stage, generation and polish step, and of the end of the run.

    Returns
    -------
    PlanResult

    Raises
    ------
    KeyboardInterrupt
        If the search was stopped before it evaluated any plan (there is none to keep).
    """
    observer = Observer() if observer is None else observer
    options = dataclasses.replace(options, workers=resolved_workers(options.workers))
    try:
        if coefficients is not None:
            plan = evaluate_coefficients(problem, coefficients)
        else:
            plan = optimize(problem, options.optimizer, options.seed, options.generations,
                            options.workers, polish_evaluations=options.polish_evaluations,
                            refine=options.refine, observer=observer)
            if plan.interrupted and plan.optimization.evaluations == 0:
                raise KeyboardInterrupt  # stopped before any plan was evaluated
        # the executed plan: the paper's end-effector correction, if any, and the samples
        observer.on_stage("correction" if problem.task.reach == "paper" else "result")
        outcome = finish(plan)
        document = result_document(plan, outcome, workers=options.workers,
                                   config_files=config_files, searched=problem)
    finally:
        observer.on_end()
    return PlanResult(plan=plan, outcome=outcome, document=document, options=options)


def plan_result(plan: Plan, config_files=()) -> PlanResult:
    """The :class:`PlanResult` of a plan made without :func:`run_plan` (e.g. ``optimize``'s)."""
    outcome = finish(plan)
    return PlanResult(plan=plan, outcome=outcome,
                      document=result_document(plan, outcome, config_files=config_files))


__all__ = ["PlanResult", "plan_result", "run_plan", "write_document"]
