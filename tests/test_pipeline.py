"""One pipeline: the command line, the API and the sweep make one call and get one document.

The formulation holds no solver settings or file names: they travel beside it (RunOptions,
``config_files``). For the same config and seed, ``solve_problem(...).write(out)`` writes the
``result.json`` that ``python -m planner.solve`` writes (the subprocess cases are slow).
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import planner
from planner.cli.solve import main
from planner.config.assemble import run_from_settings
from planner.config.files import CONFIG_DIR, PAPER_CONFIG, load_settings
from planner.config.run import ConfiguredProblem, RunOptions
from planner.core.errors import PlannerError, TaskError
from planner.problem.problem import PlanningProblem
from planner.results.pipeline import PlanResult, run_plan
from planner.solve.observer import DOCUMENT_STAGES, Callbacks, Observer
from planner.solve.parallel import resolved_workers

ROOT = Path(__file__).resolve().parent.parent
#: The search budget of the equality cases: two generations keep them quick.
GENERATIONS = 2


class Recorder(Observer):
    """Every event, in order."""

    def __init__(self):
        self.events = []

    def on_stage(self, name, total=None):
        self.events.append(("stage", name, total))

    def on_generation(self, info):
        self.events.append(("generation", info.generation))
        return False

    def on_polish(self, evaluations, budget):
        self.events.append(("polish", evaluations, budget))

    def on_end(self):
        self.events.append(("end",))


def _documents_equal(cli: dict, api: dict, cli_out: Path, api_out: Path) -> None:
    """Equal field by field but the search's wall time; a saved URDF is named in each folder."""
    assert list(cli) == list(api)
    if cli["robot"].startswith(str(cli_out.resolve())):
        assert api["robot"] == cli["robot"].replace(str(cli_out.resolve()), str(api_out.resolve()))
        assert (cli_out / Path(cli["robot"]).name).read_text() == (
            api_out / Path(api["robot"]).name).read_text()
    else:
        assert api["robot"] == cli["robot"]
    for key in cli:
        if key not in ("wall_time_s", "robot"):
            assert api[key] == cli[key], key


def test_the_problem_holds_no_solver_settings_or_file_names(tmp_path):
    names = {f.name for f in dataclasses.fields(PlanningProblem)}
    assert not names & {"solver", "options", "config_files", "workers", "seed", "optimizer"}
    cfg = tmp_path / "c.toml"
    cfg.write_text('[optimizer]\nname = "sapso"\nseed = 3\ngenerations = 7\nrefine = false\n')
    problem, options, files = run_from_settings(load_settings(cfg))
    assert type(problem) is PlanningProblem
    assert options == RunOptions(optimizer="sapso", seed=3, generations=7, refine=False)
    assert files[-1] == str(cfg.resolve()) and all(Path(f).is_absolute() for f in files)
    # what load_problem gives is that problem with the run beside it, and stays so on replace
    loaded = planner.load_problem(cfg)
    assert isinstance(loaded, ConfiguredProblem) and isinstance(loaded, PlanningProblem)
    assert (loaded.options, loaded.config_files) == (options, files)
    changed = dataclasses.replace(loaded, search_bound=3.0)
    assert changed.options == options and changed.search_bound == 3.0


def test_run_options_override_only_what_is_given():
    base = RunOptions(optimizer="sapso", seed=3, generations=7, polish_evaluations=5)
    assert base.overridden(seed=None, generations=None) == base
    assert base.overridden(seed=4, refine=False) == dataclasses.replace(base, seed=4,
                                                                        refine=False)


def test_the_observer_hears_the_document_stage_then_the_end(paper_reach_problem):
    # given coefficients: no search, the paper's correction builds the document
    seen = Recorder()
    shape = paper_reach_problem.trajectory.neutral_shape()
    result = run_plan(paper_reach_problem, RunOptions(workers=1), observer=seen,
                      coefficients=paper_reach_problem.trajectory.coefficients(shape))
    assert seen.events == [("stage", "correction", None), ("end",)]
    assert "correction" in DOCUMENT_STAGES
    assert isinstance(result, PlanResult) and result.document["workers"] == 1
    assert result.fitness == result.outcome.fitness == result.document["fitness"]
    np.testing.assert_array_equal(result.x, result.plan.x)
    assert result.optimization is None and result.coefficients.shape == shape.shape


def test_a_search_tells_its_stages_generations_and_end(paper_reach_problem):
    seen = Recorder()
    run_plan(paper_reach_problem, RunOptions(optimizer="pso", generations=1, workers=1,
                                             polish_evaluations=3), observer=seen)
    kinds = [e[0] for e in seen.events]
    assert seen.events[0] == ("stage", "search", 1)
    assert ("generation", 0) in seen.events and ("generation", 1) in seen.events
    assert "polish" in kinds and seen.events[-2:] == [("stage", "correction", None), ("end",)]
    assert kinds.index("polish") > kinds.index("generation")


def test_an_error_still_ends_the_run(paper_reach_problem):
    seen = Recorder()
    with pytest.raises(TaskError, match="unknown optimizer"):
        run_plan(paper_reach_problem, RunOptions(optimizer="nope", workers=1), observer=seen)
    assert seen.events == [("end",)]


def test_callbacks_are_an_observer():
    calls = []
    obs = Callbacks(generation=lambda info: calls.append(info) or True,
                    stage=calls.append, polish=lambda e, b: calls.append((e, b)))
    obs.on_stage("search", 40)  # the search's start was never a stage callback
    obs.on_stage("refine")
    obs.on_polish(3, 10)
    assert obs.on_generation("info") is True
    assert calls == ["refine", (3, 10), "info"]
    assert Callbacks().on_generation("info") is False


def test_api_writes_the_command_lines_document_for_given_coefficients(tmp_path):
    # the UR5's config named (the CLI's --coefficients has no default method; the API has none
    # with a config): its family, the B-spline, from the straight line
    ur5 = CONFIG_DIR / "ur5.toml"
    problem = planner.load_problem(ur5, robot="ur5")
    a = [float(c) for c in problem.trajectory.coefficients(problem.trajectory.neutral_shape())]
    assert main(["--robot", "ur5", "--config", str(ur5), "--coefficients", *map(repr, a),
                 "--out", str(tmp_path / "cli"), "--quiet"]) in (0, 3)  # 3: the clearance
    result = run_plan(problem, problem.options, config_files=problem.config_files,
                      coefficients=a)
    result.write(tmp_path / "api")
    cli = json.loads((tmp_path / "cli" / "result.json").read_text())
    api = json.loads((tmp_path / "api" / "result.json").read_text())
    _documents_equal(cli, api, tmp_path / "cli", tmp_path / "api")
    assert api["workers"] == resolved_workers(None)
    assert api["ee_frame"] == problem.robot.ee_frame == load_settings(None, "ur5").ee_frame
    # the same files: the composed URDF and its companion config, which plans it by its path
    assert sorted(p.name for p in (tmp_path / "cli").iterdir()) == sorted(
        p.name for p in (tmp_path / "api").iterdir()) == [
        "result.json", "ur5_on_satellite.toml", "ur5_on_satellite.urdf"]
    for name in ("ur5_on_satellite.toml", "ur5_on_satellite.urdf"):
        assert (tmp_path / "cli" / name).read_text() == (tmp_path / "api" / name).read_text()
    again = planner.load_problem(robot=str(tmp_path / "api" / "ur5_on_satellite.urdf"))
    np.testing.assert_equal(dataclasses.asdict(again.task), dataclasses.asdict(problem.task))


@pytest.mark.slow
@pytest.mark.parametrize("robot", [None, "ur5"], ids=["paper", "ur5"])
def test_plan_write_equals_the_command_line(robot, tmp_path):
    arm = [] if robot is None else ["--robot", robot]
    cli_out, api_out = tmp_path / "cli", tmp_path / "api"
    done = subprocess.run([sys.executable, "-m", "planner.solve", *arm, "--seed", "0",
                           "--generations", str(GENERATIONS), "--out", str(cli_out), "--quiet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode in (0, 3), done.stderr
    plan = planner.solve_problem(planner.load_problem(robot=robot), seed=0,
                                 generations=GENERATIONS)
    plan.write(api_out)
    cli = json.loads((cli_out / "result.json").read_text())
    api = json.loads((api_out / "result.json").read_text())
    _documents_equal(cli, api, cli_out, api_out)
    # the fields the API's document used to miss, and the run's own record of its workers
    assert api["ee_frame"] == cli["ee_frame"] and api["workers"] == cli["workers"]
    assert api["config_files"] == cli["config_files"] != []
    # the same files, the composed arm's companion config included
    assert sorted(p.name for p in api_out.iterdir()) == sorted(p.name for p in cli_out.iterdir())


def test_a_plan_whose_f_is_not_finite_is_not_written(tmp_path):
    # the API refuses what the command line refuses: the write is the one both make
    problem = planner.load_problem(PAPER_CONFIG)
    a = problem.trajectory.coefficients(np.full(problem.shape_dimension, 0.5))
    result = run_plan(problem, coefficients=a)
    diverged = dataclasses.replace(result, document=dict(result.document, fitness=float("nan")))
    with pytest.raises(PlannerError, match="F is not finite"):
        diverged.write(tmp_path / "out")
    assert not (tmp_path / "out").exists()
    with pytest.raises(PlannerError, match="F is not finite"):
        planner.write_plan(diverged, tmp_path / "out")
    assert result.write(tmp_path / "out").is_file()  # the finite one is
