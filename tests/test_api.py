"""The top-level API honours every config section and gives what the command line gives."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import planner
from planner.cli.solve import main
from planner.config.files import PAPER_CONFIG
from planner.results.outcome import finish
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
    assert finish(api).fitness == cli["fitness"]  # the same plan, the same report
    default = planner.load_problem(PAPER_CONFIG)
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


def test_the_default_method_is_layered_only_without_a_config(tmp_path):
    """No config: configs/default.toml over configs/paper.toml (the B-spline family and the
    attitude stage at 0.001 deg), then the arm's own config; a config file: over the paper's
    case alone, so configs/paper.toml is the paper's method (its family, no attitude stage)."""
    names = {"default": planner.load_problem(), "ur5": planner.load_problem(robot="ur5"),
             "panda": planner.load_problem(robot="panda"),
             "paper": planner.load_problem(PAPER_CONFIG)}
    for name, problem in names.items():
        files = [Path(f).name for f in problem.config_files]
        if name == "paper":
            assert files == ["paper.toml", "paper.toml"]
            assert problem.trajectory.describe()["kind"] == "paper"
            assert problem.attitude_tolerance_deg is None
            continue
        assert files[:2] == ["paper.toml", "default.toml"] and len(files) == (
            2 if name == "default" else 3)
        assert problem.trajectory.describe()["kind"] == "bspline"
        assert problem.attitude_tolerance_deg == 0.001 and problem.exact_reach
    # the paper's case itself is the same: arm, base, target, t_f, limits, clearance
    default, paper = names["default"], names["paper"]
    assert default.robot.urdf_path == paper.robot.urdf_path
    for key in ("base_position", "target_position", "joint_initial", "rate_limit",
                "acceleration_limit"):
        np.testing.assert_array_equal(getattr(default.task, key), getattr(paper.task, key))
    assert default.task.duration == paper.task.duration == 8.0
    assert default.task.clearance == paper.task.clearance == 0.02
    # the UR5's own t_f and control points (configs/ur5.toml), the Panda's 8 s and K = 4
    assert names["ur5"].task.duration == 16.0
    assert names["ur5"].trajectory.describe()["control_points"] == 6
    assert names["panda"].trajectory.describe()["control_points"] == 4
    cfg = tmp_path / "c.toml"
    cfg.write_text("[task]\nduration = 6.0\n")
    mine = planner.load_problem(cfg)
    assert mine.trajectory.describe()["kind"] == "paper" and mine.attitude_tolerance_deg is None


def test_coefficients_without_a_config_are_the_paper_familys(tmp_path):
    """``--coefficients`` takes the paper family's a_i6, a_i7: without --config the default
    method (a B-spline family of 24 control points) is not layered, and the plan is the one of
    ``--config configs/paper.toml``."""
    outs = {name: tmp_path / name for name in ("bare", "paper")}
    for name, extra in (("bare", []), ("paper", ["--config", str(PAPER_CONFIG)])):
        assert main([*extra, "--coefficients", *map(str, PAPER_A), "--out", str(outs[name]),
                     "--quiet"]) == 0
    bare, paper = (json.loads((out / "result.json").read_text()) for out in outs.values())
    assert bare["trajectory_family"] == {"kind": "paper"}
    assert [Path(f).name for f in bare["config_files"]] == ["paper.toml"]
    assert bare["attitude_tolerance_deg"] is None
    assert bare["fitness"] == paper["fitness"] and bare["coefficients"] == paper["coefficients"]


def test_load_problem_takes_every_section_as_overrides():
    from planner.core.errors import ConfigError

    problem = planner.load_problem(objective={"K_q": 0.004}, search={"bound": 4.0},
                                   rollout={"steps": 20}, optimizer={"name": "sapso", "seed": 3},
                                   trajectory={"kind": "bspline", "control_points": 4},
                                   reach="paper", target_position=np.array([0.7, 1.1, 0.2]))
    assert problem.weights.attitude == 0.004 and problem.search_bound == 4.0
    assert problem.discretization.steps == 20
    assert (problem.options.optimizer, problem.options.seed) == ("sapso", 3)
    assert problem.trajectory.describe()["kind"] == "bspline"
    assert problem.task.reach == "paper"
    assert list(problem.task.target_position) == [0.7, 1.1, 0.2]
    assert problem.config_files[-1].endswith("default.toml")  # overrides are no file
    arm = planner.load_problem(robot="ur5", objective={"K_p": 0.5})  # over configs/ur5.toml
    assert arm.robot.urdf_text is not None and arm.weights.position == 0.5
    assert arm.config_files[-1].endswith("ur5.toml")
    from planner.core.data import ROBOT_DIR

    section = planner.load_problem(robot={"urdf": str(ROBOT_DIR / "paper_6dof.urdf"),
                                          "ee_frame": "end_effector"})
    assert section.robot.ee_frame == "end_effector"
    minimum = planner.load_problem(duration="min")  # the TOML's value, checked as the TOML's
    assert minimum.minimum_time
    for kwargs, message in [
            ({"K_q": 0.004}, r"'K_q' is a key of \[objective\], not \[task\]"),
            ({"objective": {"K_qq": 1.0}}, r"unknown key 'K_qq' in \[objective\].*'K_q'"),
            ({"rollout": {"steps": "20"}}, r"\[rollout\] steps must be an integer"),
            ({"search": {"bound": -1.0}}, r"\[search\] bound"),
            ({"trajectory": {"height": 1.0}}, r"height"),
            ({"duraton": 5.0}, r"unknown key 'duraton' in \[task\].*'duration'"),
            ({"robot": {"ee": "tool0"}}, r"unknown key 'ee' in \[robot\]")]:
        with pytest.raises(ConfigError, match=message) as err:
            planner.load_problem(**kwargs)
        assert str(err.value).startswith("load_problem(): ")


def test_dir_lists_the_api():
    names = dir(planner)
    assert {"load_problem", "solve_problem", "write_plan", "problem_from_settings",
            "__version__", "results", "config"} <= set(names)
    assert not [n for n in names if n.startswith("_") and not n.startswith("__")]
    assert all(hasattr(planner, n) for n in planner.__all__)
