"""The top-level API honours every config section and gives what the command line gives."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
from planner.cli.solve import main
from planner.solve.plan import evaluate_coefficients

#: The paper's own optimum (6.5), in its units (t in s).
PAPER_A = [-0.1754e-5, 0.2040e-5, 0.0322e-5, 0.1530e-5, 0.2502e-5, 0.1389e-5,
           -0.0579e-5, 0.0757e-5, 0.0480e-5, 0.2341e-5, -0.1018e-5, -0.0546e-5]


@pytest.mark.slow
def test_load_problem_honours_objective_search_and_rollout(tmp_path):
    cfg = tmp_path / "my.toml"
    cfg.write_text("[objective]\nK_p = 0.02\n[search]\nbound = 7.0\n[rollout]\nsteps = 20\n"
                   "[optimizer]\nname = \"sapso\"\nseed = 3\n")
    problem = planner.load_problem(cfg)
    assert problem.weights.position == 0.02 and problem.search_bound == 7.0
    assert problem.discretization.steps == 20
    assert (problem.options.optimizer, problem.options.seed) == ("sapso", 3)
    out = tmp_path / "out"
    assert main(["--config", str(cfg), "--coefficients", *map(str, PAPER_A), "--out", str(out),
                 "--quiet"]) == 0
    cli = json.loads((out / "result.json").read_text())
    api = evaluate_coefficients(problem, PAPER_A)
    assert api.problem.evaluate(api.x).fitness[0] == cli["fitness"]
    default = planner.load_problem()
    assert default.evaluate(api.x).fitness[0] != cli["fitness"]  # K_p changed F


def test_load_problem_standard_arm_and_write(tmp_path):
    problem = planner.load_problem(robot="ur5")
    assert problem.robot.n_joints == 6 and problem.robot.urdf_text is not None
    plan = evaluate_coefficients(problem, np.zeros(problem.shape_dimension))
    path = planner.write_plan(plan, tmp_path / "out")
    doc = json.loads(path.read_text())
    assert doc["robot"].endswith("ur5_on_satellite.urdf")
    assert (tmp_path / "out" / "ur5_on_satellite.urdf").read_text() == problem.robot.urdf_text
    assert doc["config_files"][-1].endswith("ur5.toml")
