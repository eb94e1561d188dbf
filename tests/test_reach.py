"""Exact reach: every plan ends with the end effector on the target in the inertial frame.

The end point is always recomputed here independently: a rollout (or the saved base pose) and
Pinocchio's forward kinematics of the full configuration, never the planner's own residual.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import planner
import planner.dynamics.reach
import planner.model.ik
from planner.cli.solve import main
from planner.config.files import CONFIG_DIR
from planner.dynamics.rollout import rollout
from planner.optimizers import OPTIMIZERS
from planner.optimizers.functions import sphere

EDGE_TARGET = [0.0, -0.3333, 1.8534]


def _ee_from_pose(robot, rotation, position, theta):
    quat = pin.Quaternion(np.asarray(rotation)).coeffs()  # x, y, z, w
    q = robot.configuration(position, [quat[3], quat[0], quat[1], quat[2]], theta)
    return robot.ee_position(q)


def test_resolved_plans_end_on_the_target(paper_problem):
    problem = paper_problem
    rng = np.random.default_rng(3)
    x = rng.uniform(problem.box_lower, problem.box_upper, (24, problem.dimension))
    x[:8, problem.shape_dimension:] = problem.ik.joints  # seeds on the paper's branch
    plans = problem.resolve(x)
    reached = plans.miss <= problem.reach_tolerance
    assert reached[:8].all() and reached.sum() >= 12
    m = problem.shape_dimension
    motion = rollout(problem.robot, problem.trajectory, x[:, :m], problem.initial_rotation,
                     problem.task.base_position, problem.discretization,
                     theta_final=plans.joints)
    for i in np.flatnonzero(reached):
        ee = _ee_from_pose(problem.robot, motion.final_rotation[i], motion.final_position[i],
                           plans.joints[i])
        assert np.linalg.norm(ee - problem.task.target_position) <= 1e-8
    # a seed that reaches nowhere is scored by its miss, so the swarm moves away from it
    ev = problem.evaluate(x)
    assert np.all(ev.terms["reach"][reached] == 0.0)
    assert np.all(ev.terms["reach"][~reached] > 0.0)


def test_seeds_choose_the_ik_branch(paper_problem):
    """Different seeds end on different solutions of the same target: the search covers the
    solution set, not only the branch nearest Theta_0."""
    problem = paper_problem
    m = problem.shape_dimension
    far = problem.ik.joints + np.array([0.0, 0.0, np.pi, 0.0, 0.0, 0.0])
    far[2] -= 2 * np.pi * (far[2] > np.pi)
    x = np.zeros((2, problem.dimension))
    x[0, m:], x[1, m:] = problem.ik.joints, np.clip(far, *problem.final_joint_bounds)
    plans = problem.resolve(x)
    assert np.all(plans.miss <= problem.reach_tolerance)
    assert np.linalg.norm(plans.joints[0] - plans.joints[1]) > 1.0


def test_settle_reach_stays_where_it_starts(paper_problem):
    """The refine stage's last step: from Theta_d a small step off the target (as the refine's
    cheaper rollout leaves it), the iteration lands on the target and moves Theta_d by about
    what the miss asks, not back to a kinematic IK solution (about 0.1 rad away)."""
    problem = paper_problem
    m = problem.shape_dimension
    rng = np.random.default_rng(5)
    x = np.zeros((3, problem.dimension))
    x[:, :m] = rng.uniform(-1.0, 1.0, (3, m))
    x[:, m:] = problem.ik.joints
    exact = problem.resolve(x).joints
    start = exact + rng.normal(0.0, 1e-4, exact.shape)
    lower, upper = problem.final_joint_bounds
    settled = planner.dynamics.reach.settle_reach(
        problem.robot, lambda rows, theta: problem.final_pose(x[rows, :m], theta),
        problem.task.target_position, start, lower, upper, tol=problem.reach_tolerance)
    assert np.all(settled.rollouts <= planner.dynamics.reach.MAX_ROLLOUTS)
    assert np.all(np.abs(settled.joints - start).max(axis=1) < 2e-3)
    assert np.all(np.abs(settled.joints - exact).max(axis=1) < 2e-3)
    motion = rollout(problem.robot, problem.trajectory, x[:, :m], problem.initial_rotation,
                     problem.task.base_position, problem.discretization,
                     theta_final=settled.joints)
    for i in range(3):
        ee = _ee_from_pose(problem.robot, motion.final_rotation[i], motion.final_position[i],
                           settled.joints[i])
        assert np.linalg.norm(ee - problem.task.target_position) <= 1e-8
        kinematic = planner.model.ik.fixed_base_ik(
            problem.robot, problem.task.target_position, problem.initial_rotation,
            problem.task.base_position, start[i:i + 1], lower, upper)[0]
        assert np.abs(kinematic - start[i]).max() > 1e-2  # what a kinematic start would do


def test_start_point_is_the_first_particle_and_changes_nothing_else():
    lower, upper = -np.ones(4), np.ones(4)
    x0 = np.array([0.1, -0.2, 0.3, 0.0])
    for name, spec in OPTIMIZERS.items():
        seen = []

        def f(x):
            seen.append(np.array(x))
            return sphere(x)

        params = spec.params(generations=0, polish_evaluations=0)
        spec.minimize(f, lower, upper, np.random.default_rng(0), params, x0=x0)
        with_start = seen[0]
        seen.clear()
        spec.minimize(f, lower, upper, np.random.default_rng(0), params)
        assert np.array_equal(with_start[0], x0), name
        assert np.array_equal(with_start[1:], seen[0][1:]), name
        with pytest.raises(ValueError):
            spec.minimize(f, lower, upper, np.random.default_rng(0), params, x0=2 * np.ones(4))


@pytest.fixture(scope="module")
def paper_plan(tmp_path_factory):
    """The paper's case as issue 11 states it: paper weights and limits, no clearance term
    (with the clearance the best plan found keeps 1.2 deg: the 0.79 deg plan passes through
    the satellite; tests/test_collision_plans.py checks the default plans)."""
    folder = tmp_path_factory.mktemp("exact")
    cfg = folder / "no_clearance.toml"
    cfg.write_text("[task]\nclearance = 0.0\n")
    assert main(["--config", str(cfg), "--workers", "2", "--out", str(folder / "out"),
                 "--quiet"]) == 0
    return json.loads((folder / "out" / "result.json").read_text())


def _saved_end_miss(doc, robot):
    traj = doc["trajectory"]
    q = robot.configuration(traj["base_position"][-1], traj["base_quaternion_wxyz"][-1],
                            traj["joints"][-1])
    return float(np.linalg.norm(robot.ee_position(q) - np.array(doc["ee_target"])))


@pytest.mark.slow
def test_paper_case_exact_reach(paper_plan):
    """The default plan of the paper's case: on the target, and the base attitude restored to
    within 1 degree with the base position within 25 mm (paper weights and limits)."""
    doc = paper_plan
    robot = planner.load_problem().robot
    assert doc["reach"] == "exact" and doc["reached"] is True and doc["clearance"] == 0.0
    assert _saved_end_miss(doc, robot) <= 1e-6
    np.testing.assert_allclose(doc["ee_target"], planner.load_problem().task.target_position)
    assert doc["base_error"]["attitude_deg"] <= 1.0
    assert np.linalg.norm(doc["base_error"]["position"]) <= 0.025
    assert doc["terms"]["rate"] == doc["terms"]["acceleration"] == 0.0
    # the peak is along the path, at least the final value, and bounds every sample
    peak = doc["base_peak"]
    assert peak["attitude_deg"] >= doc["base_error"]["attitude_deg"]
    assert 0.0 < peak["attitude_t"] < doc["duration"]
    # F is the sum of its terms over their scales, and the refine kept the best
    assert doc["fitness"] == pytest.approx(sum(doc["terms"][k] / doc["weights"][k]
                                               for k in doc["terms"]), rel=1e-12)
    assert doc["refine"]["fitness"] <= doc["refine"]["start_fitness"]
    # the refine's F is on the search's rollout, the reported one on the converged rollout:
    # within what the search's validated 1e-8 rad and 1e-9 m move F (1e-8 / K_q + 1e-9 / K_p)
    assert doc["fitness"] == pytest.approx(doc["refine"]["fitness"], rel=0, abs=2e-6)


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["ur5", "panda"])
def test_standard_arms_end_on_the_target(arm, tmp_path):
    out = tmp_path / "out"
    # the arm's config named: its task without the default method's attitude stage, whose
    # tolerance one generation need not meet (the full plans: tests/test_collision_plans.py)
    assert main(["--robot", arm, "--config", str(CONFIG_DIR / f"{arm}.toml"), "--generations",
                 "1", "--workers", "1", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "result.json").read_text())
    robot = planner.load_problem(robot=arm).robot
    assert doc["reached"] is True and _saved_end_miss(doc, robot) <= 1e-6


def test_paper_reach_saves_the_correction_and_reports_its_end(tmp_path):
    cfg = tmp_path / "paper.toml"
    cfg.write_text('[task]\nreach = "paper"\n')
    out = tmp_path / "out"
    assert main(["--config", str(cfg), "--generations", "2", "--workers", "1", "--out",
                 str(out), "--quiet"]) == 0
    doc = json.loads((out / "result.json").read_text())
    robot = planner.load_problem().robot
    assert doc["reach"] == "paper" and doc["reached"] is True
    assert [s["kind"] for s in doc["segments"]] == ["plan", "correction"]
    assert _saved_end_miss(doc, robot) <= 1e-6
    # F and the base errors are those at the end of everything: the correction's end
    traj = doc["trajectory"]
    np.testing.assert_allclose(doc["base_final"]["position"], traj["base_position"][-1])
    np.testing.assert_allclose(np.linalg.norm(doc["base_error"]["position"]),
                               np.linalg.norm(np.subtract(traj["base_position"][-1],
                                                          doc["base_initial"]["position"])))
    first = doc["first_motion"]
    assert first["ee_miss"] > 0.05  # the first motion alone misses by its base's drift
    assert doc["base_error"]["attitude_deg"] > first["attitude_deg"]
    assert doc["fitness"] > first["fitness"]


def test_edge_target_reaches_or_exits_3_with_one_line(tmp_path, capfd):
    cfg = tmp_path / "edge.toml"
    cfg.write_text(f"[task]\ntarget_position = {EDGE_TARGET}\n")
    out = tmp_path / "out"
    code = main(["--config", str(cfg), "--generations", "3", "--workers", "1", "--out",
                 str(out), "--quiet"])
    err = capfd.readouterr().err
    doc = json.loads((out / "result.json").read_text())
    if code == 0:
        assert doc["reached"] is True and err == ""
        assert _saved_end_miss(doc, planner.load_problem().robot) <= 1e-6
    else:
        assert code == 3 and doc["reached"] is False
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("warning: ") and "mm" in lines[0]
