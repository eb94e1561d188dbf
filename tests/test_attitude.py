"""Tests of planner.solve.attitude: the final attitude as a constraint, with reach, limits,
clearance."""

import dataclasses
import json

import numpy as np
import pytest

from planner.api import load_problem
from planner.cli.solve import main
from planner.config.assemble import build_problem
from planner.config.files import PAPER_CONFIG, load_settings
from planner.core.errors import ConfigError, TaskError
from planner.problem.objective import attitude_degrees
from planner.results.document import plan_warnings
from planner.solve.attitude import attitude_first
from planner.solve.plan import evaluate_coefficients

TOLERANCE = 0.001


@pytest.fixture(scope="module")
def bspline_problem(paper_robot, paper_task):
    problem = build_problem(paper_robot, paper_task, trajectory="bspline",
                            trajectory_options={"control_points": 3})
    return dataclasses.replace(problem, attitude_tolerance_deg=TOLERANCE)


def dense_check(problem, shape, theta):
    """Peak rate and acceleration over the limits (2001 samples) and the exact clearance."""
    t = np.linspace(0.0, problem.task.duration, 2001)
    _, rate, acc = problem.trajectory.evaluate(shape[None], t, theta_final=theta[None])
    over = max((np.abs(rate[0]) / problem.task.rate_limit).max(),
               (np.abs(acc[0]) / problem.task.acceleration_limit).max())
    return over, problem.clearance_term.check_path(problem.trajectory, shape, theta_final=theta)


@pytest.mark.slow
def test_attitude_first_meets_every_constraint(bspline_problem):
    problem = bspline_problem
    start = problem.trajectory.neutral_shape()
    ev0 = problem.evaluate_path(start[None], problem.ik.joints[None])
    assert attitude_degrees(ev0.terms["attitude"][0]) > 1.0  # the straight line turns the base
    found = attitude_first(problem, start, problem.ik.joints, TOLERANCE)
    ev = problem.evaluate_path(found.shape[None], found.theta_final[None])
    assert attitude_degrees(ev.terms["attitude"][0]) <= TOLERANCE
    assert ev.reach_miss[0] <= 1e-9 and found.miss == pytest.approx(ev.reach_miss[0])
    over, clearance = dense_check(problem, found.shape, found.theta_final)
    assert over <= 1.0
    assert clearance.collision_free and clearance.min_distance > 0.0
    assert found.fitness == pytest.approx(float(ev.fitness[0]), rel=1e-12)


def test_a_plan_above_the_tolerance_is_flagged(bspline_problem):
    plan = evaluate_coefficients(bspline_problem, bspline_problem.trajectory.neutral_shape())
    warnings = plan_warnings(plan)
    assert any("attitude_tolerance_deg" in w for w in warnings)
    plain = dataclasses.replace(bspline_problem, attitude_tolerance_deg=None)
    warnings = plan_warnings(evaluate_coefficients(plain, plain.trajectory.neutral_shape()))
    assert not any("attitude_tolerance_deg" in w for w in warnings)


@pytest.mark.parametrize("value, message", [("0", "> 0"), ("-1.0", "> 0"), ("200", "180"),
                                            ('"small"', "number")])
def test_bad_tolerances_are_named(value, message, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(f"[objective]\nattitude_tolerance_deg = {value}\n")
    with pytest.raises(ConfigError, match=f"attitude_tolerance_deg.*{message}"):
        load_settings(path)


@pytest.mark.parametrize("value", [0.0, -1.0, 181.0, "1"])
def test_the_problem_checks_its_tolerance(value, bspline_problem):
    with pytest.raises(TaskError, match="attitude_tolerance_deg"):
        dataclasses.replace(bspline_problem, attitude_tolerance_deg=value)


@pytest.mark.slow
def test_the_cli_writes_a_plan_that_keeps_the_attitude(tmp_path, paper_robot):
    path = tmp_path / "attitude.toml"
    path.write_text('[trajectory]\nkind = "bspline"\ncontrol_points = 3\n'
                    f'[objective]\nattitude_tolerance_deg = {TOLERANCE}\n'
                    '[optimizer]\nrefine = false\n')
    out = tmp_path / "out"
    assert main(["--config", str(path), "--out", str(out), "--quiet", "--generations", "1",
                 "--workers", "1"]) == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["attitude_tolerance_deg"] == TOLERANCE
    assert doc["base_error"]["attitude_deg"] <= TOLERANCE
    assert np.linalg.norm(doc["ee_error"]) <= 1e-6
    assert doc["collision_free"] is True and doc["warnings"] == []
    assert doc["terms"]["rate"] == doc["terms"]["acceleration"] == 0.0


@pytest.mark.slow
def test_the_paper_family_stage_keeps_reach_limits_and_clearance_on_its_bounds():
    """The paper family from the paper's start: SLSQP drives the last joint's Theta_d onto its
    limit (+pi), where a central difference has no value past it; the result must still be
    on target, within the provable limits and clear at the clearance term's own samples (F's
    rate, acceleration and clearance terms zero) and collision-free on coal's dense check."""
    problem = dataclasses.replace(load_problem(PAPER_CONFIG), attitude_tolerance_deg=1.0)
    lower, upper = problem.final_joint_bounds
    start = problem.trajectory.neutral_shape()
    found = attitude_first(problem, start, problem.ik.joints, 1.0)
    assert found.start == "swarm"  # the given plan is the paper's start: one start
    assert np.any(np.isclose(found.theta_final, upper, atol=1e-9, rtol=0.0)
                  | np.isclose(found.theta_final, lower, atol=1e-9, rtol=0.0))
    ev = problem.evaluate_path(found.shape[None], found.theta_final[None])
    assert ev.reach_miss[0] <= problem.reach_tolerance
    assert ev.terms["rate"][0] == ev.terms["acceleration"][0] == ev.terms["clearance"][0] == 0.0
    start_ev = problem.evaluate_path(start[None], problem.ik.joints[None])
    assert attitude_degrees(ev.terms["attitude"][0]) < attitude_degrees(
        start_ev.terms["attitude"][0])
    over, clearance = dense_check(problem, found.shape, found.theta_final)
    assert over <= 1.0 and clearance.collision_free


@pytest.mark.slow
def test_an_interrupt_in_the_attitude_stage_keeps_the_refines_plan(monkeypatch, tmp_path):
    """The refine had finished: its plan is saved, not the swarm's (whose F is higher)."""
    import planner
    from planner.solve import attitude

    problem = load_problem(PAPER_CONFIG)
    refined = planner.solve_problem(problem, seed=0, generations=1, workers=1)
    assert refined.plan.refinement is not None and not refined.document["interrupted"]

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(attitude, "attitude_first", interrupted)
    kept = planner.solve_problem(dataclasses.replace(problem, attitude_tolerance_deg=TOLERANCE),
                                 seed=0, generations=1, workers=1)
    doc = kept.document
    assert doc["interrupted"] is True
    assert "the plan is the refine's" in kept.plan.optimization.message
    np.testing.assert_array_equal(kept.plan.x, refined.plan.x)
    assert doc["fitness"] == pytest.approx(refined.document["fitness"], rel=1e-12)
    assert doc["fitness"] < kept.plan.optimization.fun  # the swarm's best was worse
    assert kept.write(tmp_path / "out").is_file()
