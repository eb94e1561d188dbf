"""The arm's own limits: per-joint rates from the URDF, config values, and the peak bounds."""

import dataclasses
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import scipy.optimize
from conftest import PAPER_BASE_POSITION, PAPER_TARGET, PAPER_URDF
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner.config.files import validate
from planner.core.errors import ConfigError, TaskError
from planner.model.mount import mount_arm
from planner.model.robot import load_robot
from planner.paths.paper import PaperFamily, peak_bounds
from planner.problem.task import Task


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    return load_robot(mount_arm("panda", tmp_path_factory.mktemp("panda")))


def task(**kwargs):
    return Task(PAPER_BASE_POSITION, [1.0, 0, 0, 0], np.zeros(kwargs.pop("n", 6)),
                target_position=PAPER_TARGET, **kwargs)


def test_panda_rate_limits_come_from_its_urdf(panda):
    np.testing.assert_array_equal(panda.velocity_limit, [2.175] * 4 + [2.61] * 3)
    root = ET.parse(panda.urdf_path).getroot()
    urdf = {j.get("name"): float(j.find("limit").get("velocity")) for j in root.iter("joint")
            if j.get("type") == "revolute"}
    assert [urdf[name] for name in panda.joint_names] == panda.velocity_limit.tolist()
    rate, acc = task(n=7, rate_limit="urdf").joint_limits(panda)
    np.testing.assert_array_equal(rate, panda.velocity_limit)
    np.testing.assert_allclose(acc, np.deg2rad(60.0), rtol=1e-4)


def test_a_scalar_overrides_the_urdf_and_a_list_is_per_joint(panda):
    rate, _ = task(n=7, rate_limit=1.5).joint_limits(panda)
    np.testing.assert_array_equal(rate, np.full(7, 1.5))
    per_joint = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1]
    limited = task(n=7, rate_limit=per_joint, acceleration_limit=per_joint[::-1])
    rate, acc = limited.joint_limits(panda)
    np.testing.assert_array_equal(rate, per_joint)
    np.testing.assert_array_equal(acc, per_joint[::-1])
    resolved = limited.with_robot_limits(panda)
    np.testing.assert_array_equal(resolved.acceleration_limit, per_joint[::-1])


@pytest.mark.parametrize("kwargs, match", [
    (dict(rate_limit=[1.0, 2.0]), "2 values but the robot has 7 joints"),
    (dict(acceleration_limit=[1.0] * 6), "6 values but the robot has 7"),
])
def test_per_joint_lists_must_fit_the_robot(panda, kwargs, match):
    with pytest.raises(TaskError, match=match):
        task(n=7, **kwargs).check_robot(panda)


@pytest.mark.parametrize("value", ["urdf", [0.5, 1.0, 1.0, 1.0, 1.0, 2.0]])
def test_the_cli_plans_with_per_joint_limits_and_writes_them(tmp_path, value):
    from planner.cli.solve import main

    config = tmp_path / "c.toml"
    config.write_text(f"[task]\nrate_limit = {json.dumps(value)}\n")
    out = tmp_path / "out"
    assert main(["--config", str(config), "--generations", "1", "--workers", "1", "--out",
                 str(out), "--quiet"]) in (0, 3)
    doc = json.loads((out / "result.json").read_text())
    robot = load_robot(PAPER_URDF)
    expected = robot.velocity_limit if value == "urdf" else value
    np.testing.assert_allclose(doc["rate_limit"], expected)
    # the saved rates stay within each joint's own limit (or the excess is in F)
    peak = np.abs(np.array(doc["trajectory"]["joint_rates"])).max(axis=0)
    excess = np.maximum(peak - np.asarray(expected), 0.0).sum()
    assert doc["terms"]["rate"] >= excess - 1e-9


@pytest.mark.parametrize("kwargs, match", [
    (dict(rate_limit="URDF"), "rate_limit must be a number, a list"),
    (dict(acceleration_limit="urdf"), "acceleration_limit must be a number"),
    (dict(rate_limit=[1.0, -1.0]), "numbers > 0"),
    (dict(rate_limit=[]), "numbers > 0"),
    (dict(acceleration_limit=0.0), "> 0"),
    (dict(clearance=-0.01), "clearance"),
    (dict(clearance=float("nan")), "clearance"),
])
def test_bad_limits_are_refused(kwargs, match):
    with pytest.raises(TaskError, match=match):
        task(**kwargs)


@pytest.mark.parametrize("value, ok", [
    (1.0, True), ([1.0, 2.0], True), ("urdf", True), ("fast", False), ([1.0, 0.0], False),
    ([], False), (True, False), (-1.0, False),
])
def test_config_accepts_a_number_a_list_or_urdf(value, ok):
    raw = {"task": {"rate_limit": value}}
    if ok:
        assert validate(raw, "c.toml")["task"]["rate_limit"] == value
    else:
        with pytest.raises(ConfigError, match="rate_limit"):
            validate(raw, "c.toml")
    with pytest.raises(ConfigError, match="acceleration_limit"):
        validate({"task": {"acceleration_limit": "urdf"}}, "c.toml")
    with pytest.raises(ConfigError, match="clearance"):
        validate({"task": {"clearance": -0.1}}, "c.toml")


def true_peaks(traj, x, grid=4001):
    """Peak |theta_dot|, |theta_ddot| per joint: dense grid, then a bounded local maximum."""
    t = np.linspace(0.0, traj.duration, grid)
    _, rate, acc = traj.evaluate(x, t)
    peaks = []
    for k, values in ((1, rate[0]), (2, acc[0])):
        out = []
        for i in range(traj.n_joints):
            j = int(np.argmax(np.abs(values[:, i])))
            lo, hi = t[max(j - 1, 0)], t[min(j + 1, grid - 1)]
            found = scipy.optimize.minimize_scalar(
                lambda s: -abs(traj.evaluate(x, [s])[k][0, 0, i]), bounds=(lo, hi),
                method="bounded", options={"xatol": 1e-12})
            out.append(max(abs(values[j, i]), -found.fun))
        peaks.append(np.array(out))
    return peaks


@st.composite
def trajectories(draw):
    n = draw(st.integers(1, 4))
    lower = np.array([draw(st.floats(-3.2, -0.2)) for _ in range(n)])
    upper = np.array([draw(st.floats(0.2, 3.2)) for _ in range(n)])
    inside = st.floats(0.01, 0.99)
    theta0 = lower + (upper - lower) * np.array([draw(inside) for _ in range(n)])
    thetad = lower + (upper - lower) * np.array([draw(inside) for _ in range(n)])
    duration = draw(st.floats(0.5, 10.0))
    x = np.array([draw(st.floats(-40.0, 40.0)) for _ in range(2 * n)])
    return PaperFamily(theta0, thetad, lower, upper, duration), x


@settings(max_examples=150, deadline=None)
@given(trajectories())
def test_peak_bounds_are_never_below_the_true_peaks(case):
    traj, x = case
    rate_bound, acc_bound = traj.peak_derivative_bounds(x)
    rate_peak, acc_peak = true_peaks(traj, x)
    assert np.all(rate_bound[0] >= rate_peak * (1 - 1e-10) - 1e-12)
    assert np.all(acc_bound[0] >= acc_peak * (1 - 1e-10) - 1e-12)


def test_peak_bounds_of_the_paper_case_at_4_s_hold_between_samples(paper_robot):
    """The issue's case: at t_f = 4 s, peaks between the 101 samples exceed the sampled ones."""
    traj = PaperFamily(np.zeros(6), np.array([0.9, -0.4, 0.8, 0.3, -1.1, 0.6]),
                           paper_robot.lower, paper_robot.upper, 4.0)
    x = np.random.default_rng(7).uniform(-5, 5, (20, 12))
    rate_bound, acc_bound = traj.peak_derivative_bounds(x)
    dense = traj.evaluate(x, np.linspace(0, 4.0, 20001))
    sampled = traj.evaluate(x, np.linspace(0, 4.0, 101))
    assert np.all(rate_bound >= np.abs(dense[1]).max(axis=1))
    assert np.all(acc_bound >= np.abs(dense[2]).max(axis=1))
    assert np.any(np.abs(dense[2]).max(axis=1) > np.abs(sampled[2]).max(axis=1) * (1 + 1e-6))
    # and tight: within a few percent of the dense peaks
    assert np.median(acc_bound / np.abs(dense[2]).max(axis=1)) < 1.1


def test_peak_bounds_take_a_span_per_row(paper_robot):
    lower, upper = paper_robot.lower, paper_robot.upper
    rng = np.random.default_rng(3)
    finals = rng.uniform(-1.5, 1.5, (5, 6))
    x = rng.uniform(-5, 5, (5, 12))
    rows = [PaperFamily(np.zeros(6), f, lower, upper, 6.0) for f in finals]
    span = np.stack([r.s_final - r.s_initial for r in rows])
    rate, acc = peak_bounds(span, x[:, 0::2], x[:, 1::2], rows[0].amplitude, 6.0,
                            s_initial=rows[0].s_initial)
    for k, row in enumerate(rows):
        expected = row.peak_derivative_bounds(x[k])
        np.testing.assert_allclose(rate[k], expected[0][0], rtol=1e-13)
        np.testing.assert_allclose(acc[k], expected[1][0], rtol=1e-13)


def test_per_joint_limits_reach_the_objective(paper_robot):
    from planner.config.assemble import build_problem

    loose = [100.0] * 6
    tight = loose[:2] + [1e-3] + loose[3:]
    base = dict(rate_limit=loose, acceleration_limit=loose)
    problem = build_problem(paper_robot, task(reach="paper"))  # Theta_d fixed: 12 coefficients

    def with_limits(**kwargs):  # what build_problem will do once it calls with_robot_limits
        return dataclasses.replace(problem, task=task(reach="paper", **kwargs)
                                   .with_robot_limits(paper_robot))

    free = with_limits(**base)
    assert free.evaluate(np.zeros(12)).terms["rate"][0] == 0.0
    limited = with_limits(**{**base, "rate_limit": tight})
    t = np.linspace(0.0, limited.task.duration, 4001)
    peak = np.abs(limited.trajectory.evaluate(np.zeros(12), t)[1][0, :, 2]).max()
    bound = limited.trajectory.peak_derivative_bounds(np.zeros(12))[0]
    term = limited.evaluate(np.zeros(12)).terms["rate"][0]
    assert term == pytest.approx(bound[0, 2] - 1e-3)
    assert peak - 1e-3 <= term <= (peak - 1e-3) * 1.01  # the bound is within 1 % here


def test_a_plan_the_101_sample_grid_passes_is_caught_between_samples(paper_robot):
    """The issue's case at t_f = 4 s: an acceleration peak between the samples of a 101-point
    grid exceeds the limit; L_acc (the bound's excess) and the saved plan's check both see it."""
    from planner.config.assemble import build_problem
    from planner.problem.limits import check_limits
    from planner.results.outcome import Segment

    problem = build_problem(paper_robot, task(reach="paper", duration=4.0))
    traj = problem.trajectory
    x = np.random.default_rng(7).uniform(-5, 5, (40, 12))
    grid = np.abs(traj.evaluate(x, np.linspace(0, 4.0, 101))[2]).max(axis=1)
    dense = np.abs(traj.evaluate(x, np.linspace(0, 4.0, 40001))[2]).max(axis=1)
    row, joint = np.unravel_index(np.argmax(dense / grid), grid.shape)
    assert dense[row, joint] > grid[row, joint] * (1 + 1e-4)
    limit = np.full(6, 100.0)
    limit[joint] = 0.5 * (grid[row, joint] + dense[row, joint])  # the grid says within
    limited = dataclasses.replace(problem, task=task(
        reach="paper", duration=4.0, rate_limit=100.0,
        acceleration_limit=limit.tolist()).with_robot_limits(paper_robot))
    assert limited.evaluate(x[row]).terms["acceleration"][0] >= dense[row, joint] - limit[joint]
    seg = Segment(traj, x[row], traj.theta_final, 0.0, "plan")
    check = check_limits([seg], np.full(6, 100.0), limit)
    assert not check.within and not check.proved
    assert check.acceleration_peak[joint] >= dense[row, joint] * (1 - 1e-12)
    assert check.warning(paper_robot.joint_names).startswith(
        f"limits exceeded: joint {paper_robot.joint_names[joint]} peaks at acceleration")
    relaxed = check_limits([seg], np.full(6, 100.0), np.full(6, 100.0))
    assert relaxed.within and relaxed.proved and relaxed.warning(paper_robot.joint_names) is None


@settings(max_examples=25, deadline=None)
@given(trajectories())
def test_the_saved_plan_check_finds_the_true_peaks(case):
    """check_limits' refined peaks equal the peaks found by a bounded maximizer, and lie below
    the provable bounds it reports."""
    from planner.problem.limits import check_limits
    from planner.results.outcome import Segment

    traj, x = case
    check = check_limits([Segment(traj, x, traj.theta_final, 0.0, "plan")],
                         np.full(traj.n_joints, 1e3), np.full(traj.n_joints, 1e3))
    rate_peak, acc_peak = true_peaks(traj, x[None])
    np.testing.assert_allclose(check.rate_peak, rate_peak, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(check.acceleration_peak, acc_peak, rtol=1e-7, atol=1e-12)
    assert np.all(check.rate_bound >= check.rate_peak * (1 - 1e-12))
    assert np.all(check.acceleration_bound >= check.acceleration_peak * (1 - 1e-12))
    _, rate, acc = traj.evaluate(x, check.rate_peak_t)
    np.testing.assert_allclose(np.abs(rate[0]).diagonal(), check.rate_peak, rtol=1e-12)


@pytest.mark.slow
def test_the_cli_flags_a_plan_over_its_limits(tmp_path, capsys):
    from planner.cli.solve import main

    config = tmp_path / "c.toml"
    config.write_text("[task]\nacceleration_limit = 0.02\n")
    out = tmp_path / "out"
    code = main(["--config", str(config), "--generations", "1", "--workers", "1", "--out",
                 str(out), "--quiet"])
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("warning:")]
    doc = json.loads((out / "result.json").read_text())
    assert code == 3 and len(lines) == 1 and lines[0].startswith("warning: limits exceeded")
    assert doc["limits"]["within"] is False and doc["warnings"] == [lines[0][9:]]
    peak = np.array(doc["limits"]["acceleration_peak"])
    sampled = np.abs(np.array(doc["trajectory"]["joint_accelerations"])).max(axis=0)
    assert np.all(peak >= sampled * (1 - 1e-12)) and peak.max() > 0.02
    assert doc["terms"]["acceleration"] >= np.maximum(peak - 0.02, 0).sum() - 1e-12


@settings(max_examples=25, deadline=None)
@given(trajectories())
def test_the_slsqp_constraint_keeps_the_bounds_a_margin_inside_the_limits(case):
    """peak_slack >= 0 exactly when every provable bound is within limit (1 - margin); the
    dense check of a plan that keeps it finds it within its limits."""
    from planner.problem.limits import SLSQP_LIMIT_MARGIN, check_limits, peak_slack
    from planner.results.outcome import Segment

    traj, x = case
    n = traj.n_joints
    rate, acc = (b[0] for b in traj.peak_derivative_bounds(x[None], traj.theta_final[None]))
    assume(rate[0] > 1e-6)  # a joint that moves (a limit is > 0)
    # limits that make one joint's rate bound active, the rest loose
    rate_limit = np.full(n, 2.0 * rate.max() + 1.0)
    rate_limit[0] = rate[0] / (1.0 - SLSQP_LIMIT_MARGIN)
    acc_limit = 2.0 * acc + 1.0
    slack = peak_slack(traj, x[None], traj.theta_final[None], rate_limit, acc_limit)[0]
    np.testing.assert_allclose(slack[:n], rate_limit * (1 - SLSQP_LIMIT_MARGIN) - rate,
                               atol=1e-12)
    np.testing.assert_allclose(slack[n:], acc_limit * (1 - SLSQP_LIMIT_MARGIN) - acc,
                               atol=1e-12)
    assert abs(slack[0]) <= 1e-12 * rate_limit[0] and slack[1:].min() > 0.0
    check = check_limits([Segment(traj, x, traj.theta_final, 0.0, "plan")], rate_limit,
                         acc_limit)
    assert check.within and check.proved
    # a limit a little below the bound: the constraint is violated, by the bound's excess
    tight = rate_limit.copy()
    tight[0] = rate[0] * (1.0 - 1e-4)
    over = peak_slack(traj, x[None], traj.theta_final[None], tight, acc_limit, margin=0.0)
    assert over[0, 0] == pytest.approx(tight[0] - rate[0], rel=1e-12) and over[0, 0] < 0.0


@pytest.mark.parametrize("over, proved", [(0.0, True), (5e-10, True), (2e-9, False),
                                          (1e-3, False)])
def test_the_reported_limit_terms_are_zero_exactly_when_proved(over, proved):
    """LimitCheck.excess (F's reported rate and acceleration terms) is 0 if and only if the
    bounds are within the limits to LIMIT_TOLERANCE (proved), and else the summed excess."""
    from planner.problem.limits import LimitCheck

    limit = np.array([1.0, 2.0])
    peak = 0.9 * limit
    bound = limit * np.array([1.0 + over, 0.95])
    check = LimitCheck(peak, np.zeros(2), peak, np.zeros(2), bound, bound, limit, limit, 2001)
    rate, acc = check.excess()
    assert check.within and check.proved is proved
    assert (rate == 0.0) is proved and (acc == 0.0) is proved
    if not proved:
        assert rate == acc == pytest.approx(over * limit[0], rel=1e-9)


def test_the_summary_says_what_the_limit_check_says():
    from planner.results.summary import limit_line

    def doc(within, proved):
        return {"rate_limit": [1.0, 2.0], "acceleration_limit": [1.0, 1.0],
                "limits": {"rate_peak": [0.5, 1.0], "acceleration_peak": [0.25, 1.5 if not
                                                                         within else 0.999],
                           "within": within, "proved": proved}}

    assert limit_line(doc(True, True)).endswith(
        "peak rate 50.00 %, peak acceleration 99.90 % of the limit: within, proved")
    assert "within on the dense check, not proved" in limit_line(doc(True, False))
    assert limit_line(doc(False, False)).endswith("150.00 % of the limit: EXCEEDED")
