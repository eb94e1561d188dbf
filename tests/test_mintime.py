"""Tests of planner.solve.mintime: at t_min the plan touches a limit; 2% faster it breaks one."""

import json

import numpy as np
import pytest

from planner.cli.solve import main
from planner.config.assemble import build_problem
from planner.config.files import load_settings
from planner.core.errors import ConfigError
from planner.solve.mintime import at_minimum_time, minimum_duration, retimed


def peak_ratio(problem, shape, theta):
    """Largest peak |rate| / limit and |acceleration| / limit over joints (dense grid)."""
    t = np.linspace(0.0, problem.task.duration, 8001)
    _, rate, acc = problem.trajectory.evaluate(shape[None], t, theta_final=theta[None])
    return ((np.abs(rate[0]) / problem.task.rate_limit).max(),
            (np.abs(acc[0]) / problem.task.acceleration_limit).max())


@pytest.fixture(scope="module", params=["paper", "bspline"])
def problem(request, paper_robot, paper_task):
    return build_problem(paper_robot, paper_task, trajectory=request.param)


def test_the_plan_at_t_min_touches_a_limit_and_faster_breaks_one(problem, rng):
    m = problem.shape_dimension
    lo, hi = problem.box_lower[:m], problem.box_upper[:m]
    shape = problem.trajectory.neutral_shape() + 0.1 * (hi - lo) * rng.uniform(-0.5, 0.5, m)
    theta = problem.ik.joints
    x = np.concatenate([shape, theta])
    fast, t_min = at_minimum_time(problem, x, theta)
    assert fast.task.duration == t_min == fast.trajectory.duration
    assert t_min != pytest.approx(problem.task.duration, rel=0.05)
    rate, acc = peak_ratio(fast, shape, theta)
    assert 0.98 <= max(rate, acc) <= 1.0
    assert (fast.limit_violations(shape[None], theta[None])[0] == 0).all()
    faster = retimed(problem, 0.98 * t_min)
    assert max(peak_ratio(faster, shape, theta)) > 1.0
    assert sum(v[0] for v in faster.limit_violations(shape[None], theta[None])) > 0
    # the disturbance does not depend on t_f: the same final base pose at every duration
    ev, ev_fast = (p.evaluate_path(shape[None], theta[None]) for p in (problem, fast))
    np.testing.assert_allclose(ev_fast.base_rotation, ev.base_rotation, atol=1e-12)
    np.testing.assert_allclose(ev_fast.base_position, ev.base_position, atol=1e-12)


def test_t_min_scales_with_the_limits(problem):
    shape, theta = problem.trajectory.neutral_shape(), problem.ik.joints
    t = minimum_duration(problem.trajectory, shape, problem.task.rate_limit,
                         problem.task.acceleration_limit, theta)
    # four times the acceleration limit with an unbounded rate: half the time (1 / t_f^2)
    t_acc = minimum_duration(problem.trajectory, shape, 1e9, problem.task.acceleration_limit,
                             theta)
    t_acc4 = minimum_duration(problem.trajectory, shape, 1e9,
                              4 * problem.task.acceleration_limit, theta)
    assert t_acc4 == pytest.approx(0.5 * t_acc, rel=1e-12) and t >= t_acc


def test_duration_min_through_the_cli(tmp_path):
    path = tmp_path / "min.toml"
    path.write_text('[task]\nduration = "min"\n[optimizer]\nrefine = false\n')
    out = tmp_path / "out"
    assert main(["--config", str(path), "--out", str(out), "--quiet", "--generations", "1",
                 "--workers", "1"]) == 0
    doc = json.loads((out / "result.json").read_text())
    assert doc["minimum_time"] is True and doc["duration"] < 8.0
    # within the limits on the dense check; F's rate/acceleration terms are the excess of the
    # provable bounds, which sit a few per cent above the true peaks a retimed plan touches
    assert doc["limits"]["within"] and doc["warnings"] == []
    worst = max(doc["terms"]["rate"] / max(doc["rate_limit"]),
                doc["terms"]["acceleration"] / max(doc["acceleration_limit"]))
    assert worst < 0.05
    assert doc["trajectory"]["t"][-1] == pytest.approx(doc["duration"])
    with pytest.raises(ConfigError, match="duration"):
        path.write_text('[task]\nduration = "fast"\n')
        load_settings(path)
