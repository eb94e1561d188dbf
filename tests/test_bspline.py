"""Tests of planner.paths.bspline: rest to rest, within limits, bounds >= true peaks, config."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.cli.solve import main
from planner.config.files import load_settings
from planner.core.errors import ConfigError, TaskError
from planner.paths.bspline import BSplineFamily
from planner.paths.family import build_family
from planner.problem.problem import PlanningProblem

LOWER, UPPER = -np.pi * np.ones(3), np.pi * np.ones(3)
THETA_0 = np.array([0.1, -0.4, 1.0])
THETA_F = np.array([1.2, 0.3, -0.5])


def family(k=4, duration=6.0, theta_final=THETA_F):
    return build_family("bspline", THETA_0, theta_final, LOWER, UPPER, duration,
                        {"control_points": k})


def random_shape(fam, rng):
    lo, hi = fam.shape_box(5.0)
    return rng.uniform(lo, hi)


@pytest.mark.parametrize("k", [1, 4, 9])
def test_rest_to_rest_at_both_ends(k, rng):
    fam = family(k)
    x = np.stack([random_shape(fam, rng) for _ in range(3)])
    ends = np.array([[-0.2, 0.5, 2.0], [0.0, 0.0, 0.0], THETA_F])
    theta, rate, acc = fam.evaluate(x, [0.0, fam.duration], theta_final=ends)
    np.testing.assert_allclose(theta[:, 0], np.broadcast_to(THETA_0, (3, 3)), atol=1e-14)
    np.testing.assert_allclose(theta[:, 1], ends, atol=1e-14)
    assert np.abs(rate).max() < 1e-12 and np.abs(acc).max() < 1e-12


def test_rates_and_accelerations_are_the_time_derivatives(rng):
    fam = family(5, duration=3.0)
    x = random_shape(fam, rng)
    t = np.linspace(0.2, 2.8, 27)
    h = 1e-5
    theta, rate, acc = fam.evaluate(x, t)
    plus, minus = fam.evaluate(x, t + h, 1), fam.evaluate(x, t - h, 1)
    np.testing.assert_allclose(rate, (plus[0] - minus[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(acc, (plus[1] - minus[1]) / (2 * h), atol=1e-6)


def test_acceleration_is_continuous_across_knots(rng):
    fam = family(3, duration=1.0)
    x = random_shape(fam, rng)
    knots = np.array([0.25, 0.5, 0.75])
    left = fam.evaluate(x, knots - 1e-9)[2]
    right = fam.evaluate(x, knots + 1e-9)[2]
    np.testing.assert_allclose(left, right, atol=1e-5)


def test_neutral_shape_is_the_straight_line():
    fam = family(6)
    theta = fam.evaluate(fam.neutral_shape(), np.linspace(0, fam.duration, 50), 0)[0][0]
    progress = (theta - THETA_0) / (THETA_F - THETA_0)
    np.testing.assert_allclose(progress, progress[:, :1] * np.ones(3), atol=1e-12)
    assert np.all(np.diff(progress[:, 0]) >= -1e-12)


def test_every_shape_in_the_box_stays_within_the_joint_limits(rng):
    fam = family(4)
    lo, hi = fam.shape_box(5.0)
    corners = np.where(rng.random((200, fam.dimension)) < 0.5, lo, hi)
    theta = fam.evaluate(corners, np.linspace(0, fam.duration, 301), 0)[0]
    assert np.all(theta >= LOWER - 1e-12) and np.all(theta <= UPPER + 1e-12)
    assert np.isclose(theta.max(), np.pi, atol=0.05)  # the box is not needlessly small


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 8), st.floats(0.5, 20.0), st.integers(0, 2 ** 32 - 1))
def test_peak_bounds_are_at_least_the_dense_peaks(k, duration, seed):
    rng = np.random.default_rng(seed)
    fam = family(k, duration)
    x = np.stack([random_shape(fam, rng) for _ in range(4)])
    ends = rng.uniform(-3.0, 3.0, (4, 3))
    rate_bound, acc_bound = fam.peak_derivative_bounds(x, ends)
    _, rate, acc = fam.evaluate(x, np.linspace(0, duration, 4001), theta_final=ends)
    assert np.all(rate_bound >= np.abs(rate).max(axis=1))
    assert np.all(acc_bound >= np.abs(acc).max(axis=1))
    # and the refined hull is tight (within 10 %; the plain control polygon is up to 6x off)
    assert np.all(rate_bound <= 1.1 * np.abs(rate).max(axis=1) + 1e-9)
    assert np.all(acc_bound <= 1.1 * np.abs(acc).max(axis=1) + 1e-9)


def test_per_row_final_joints_match_a_family_built_for_them(rng):
    fam = family(4)
    x = np.stack([random_shape(fam, rng) for _ in range(3)])
    ends = rng.uniform(-2.0, 2.0, (3, 3))
    t = np.linspace(0, fam.duration, 33)
    batched = fam.evaluate(x, t, theta_final=ends)
    bounds = fam.peak_derivative_bounds(x, ends)
    for row in range(3):
        own = fam.with_endpoints(THETA_0, ends[row])
        for a, b in zip(batched, own.evaluate(x[row], t)):
            np.testing.assert_allclose(a[row], b[0], atol=1e-14)
        for a, b in zip(bounds, own.peak_derivative_bounds(x[row])):
            np.testing.assert_allclose(a[row], b[0], rtol=1e-14)


def test_bad_options_and_shapes_are_named():
    with pytest.raises(TaskError, match="control_points"):
        family(0)
    with pytest.raises(TaskError, match="control_points"):
        family(True)
    with pytest.raises(TaskError, match="12 control points"):
        family(4).from_coefficients(np.zeros(11))
    with pytest.raises(TaskError, match="finite"):
        family(4).from_coefficients(np.full(12, np.nan))
    with pytest.raises(TaskError, match="no option"):
        build_family("bspline", THETA_0, THETA_F, LOWER, UPPER, 1.0, {"degree": 3})


def write_config(tmp_path, text):
    path = tmp_path / "bspline.toml"
    path.write_text(text)
    return path


def test_config_selects_the_family(tmp_path, paper_robot):
    from planner.config.assemble import problem_from_settings

    path = write_config(tmp_path, '[trajectory]\nkind = "bspline"\ncontrol_points = 5\n')
    problem = problem_from_settings(load_settings(path), robot=paper_robot)
    assert isinstance(problem, PlanningProblem)
    assert isinstance(problem.trajectory, BSplineFamily)
    assert problem.trajectory.control_points == 5
    assert problem.shape_dimension == 30 and problem.dimension == 36
    np.testing.assert_allclose(problem.box_lower[:30], np.repeat(paper_robot.lower, 5))
    with pytest.raises(ConfigError, match="control_points"):
        load_settings(write_config(tmp_path, '[trajectory]\ncontrol_points = 4\n'))
    with pytest.raises(ConfigError, match="control_points"):
        load_settings(write_config(tmp_path, '[trajectory]\nkind = "bspline"\n'
                                             'control_points = 0\n'))


def test_a_plan_with_the_family_through_the_cli(tmp_path, paper_robot):
    path = write_config(tmp_path, '[trajectory]\nkind = "bspline"\ncontrol_points = 2\n'
                                  '[optimizer]\nrefine = false\n')
    out = tmp_path / "out"
    assert main(["--config", str(path), "--out", str(out), "--quiet", "--generations", "2",
                 "--workers", "1"]) in (0, 3)
    doc = json.loads((out / "result.json").read_text())
    assert doc["trajectory_family"] == {"kind": "bspline", "control_points": 2}
    assert len(doc["coefficients"]) == 12
    joints = np.array(doc["trajectory"]["joints"])
    np.testing.assert_allclose(joints[0], doc["joint_initial"], atol=1e-12)
    np.testing.assert_allclose(joints[-1], doc["joint_final"], atol=1e-12)
    assert np.all(joints >= paper_robot.lower - 1e-12) and np.all(joints <= paper_robot.upper)
