"""Tests of planner.solve.mintime: the uniform t_min touches a limit (2% faster breaks one);
the TOPP-RA law (duration = "min") is shorter and keeps the base motion of the 8 s plan."""

import json

import numpy as np
import pytest

from planner.cli.solve import main
from planner.config.assemble import build_problem
from planner.config.files import load_settings
from planner.core.errors import ConfigError
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.problem.objective import quaternion_error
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
    # within the limits on the dense check, and F's rate and acceleration terms, the summary
    # and limits.proved say the same: the motion's own peaks, not a looser bound's
    _limits_as_they_are(doc)
    assert doc["trajectory"]["t"][-1] == pytest.approx(doc["duration"])
    with pytest.raises(ConfigError, match="duration"):
        path.write_text('[task]\nduration = "fast"\n')
        load_settings(path)


def _limits_as_they_are(doc):
    """F's limit terms 0, the summary prints them 0, within and proved, a limit touched (2 %)."""
    from planner.results.summary import term_line

    limits = doc["limits"]
    assert limits["within"] and limits["proved"] and doc["warnings"] == []
    assert doc["terms"]["rate"] == doc["terms"]["acceleration"] == 0.0
    assert " + 0 rate + 0 acceleration" in term_line(doc)
    ratio = [np.asarray(limits[f"{k}_peak"]) / np.asarray(doc[f"{k}_limit"])
             for k in ("rate", "acceleration")]
    bound = [np.asarray(limits[f"{k}_bound"]) / np.asarray(doc[f"{k}_limit"])
             for k in ("rate", "acceleration")]
    touch = max(r.max() for r in ratio)
    assert 0.98 <= touch <= 1 + 1e-9 and max(b.max() for b in bound) <= 1 + 1e-9


def _plan(tmp_path, name, duration=None, robot=None):
    """result.json of a quick plan (2 generations, seed 1) at ``duration`` (None: nominal)."""
    from planner.config.files import CONFIG_DIR

    base = (CONFIG_DIR / f"{robot or 'paper'}.toml").read_text() if robot else "[task]\n"
    if duration is not None:
        base = base.replace("[task]\n", f'[task]\nduration = "{duration}"\n', 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(base)
    out = tmp_path / name
    args = ["--config", str(path), "--out", str(out), "--quiet", "--generations", "2",
            "--workers", "1", "--seed", "1"] + (["--robot", robot] if robot else [])
    assert main(args) == 0
    return json.loads((out / "result.json").read_text())


def _checked_against_nominal(doc, nominal):
    """The TOPP-RA plan: faster than the uniform scale, within its limits, the base unchanged."""
    from planner.dynamics.rollout import Discretization, rollout
    from planner.export.formats import resample, trajectory_from_result
    from planner.model.robot import load_robot
    from planner.paths.retiming import IntervalTime

    law = doc["retiming"]
    assert doc["minimum_time"] is True and law["method"] == "toppra"
    assert doc["duration"] == law["duration"] < law["uniform_duration"] < 8.0
    _limits_as_they_are(doc)
    assert doc["decision"] == nominal["decision"]  # the same search, the same path
    # touched where TOPP-RA says: at a limit (to its margin) on most of the path
    t = np.asarray(doc["trajectory"]["t"])
    assert t[-1] == pytest.approx(doc["duration"], abs=1e-12) and np.all(np.diff(t) > 0)
    ratio = np.maximum(np.abs(doc["trajectory"]["joint_rates"]) / np.asarray(doc["rate_limit"]),
                       np.abs(doc["trajectory"]["joint_accelerations"])
                       / np.asarray(doc["acceleration_limit"])).max(axis=1)
    assert ratio.max() <= 1 + 1e-9 and np.mean(ratio > 0.95) > 0.8
    # the base: the motion read back from result.json, rolled out in real time along its law
    # (steps on the law's grid times), ends where the nominal 8 s plan ends, to 1e-9
    robot = load_robot(doc["robot"], doc["ee_frame"])
    (seg,) = trajectory_from_result(doc)
    assert seg.duration == pytest.approx(doc["duration"], rel=1e-12)
    rot0 = quaternion_wxyz_to_rotation(np.asarray(doc["base_initial"]["quaternion_wxyz"]))
    motion = rollout(robot, IntervalTime(seg.trajectory, seg.retiming), seg.shape[None], rot0,
                     np.asarray(doc["base_initial"]["position"]),
                     Discretization(seg.retiming.intervals, doc["rollout"]["order"]))
    np.testing.assert_allclose(motion.final_position[0], nominal["base_final"]["position"],
                               rtol=0, atol=1e-9)
    q = rotation_to_quaternion_wxyz(motion.final_rotation[0])
    q_nominal = np.asarray(nominal["base_final"]["quaternion_wxyz"])
    assert 2 * np.arcsin(min(1.0, np.linalg.norm(quaternion_error(q_nominal[None],
                                                                  q[None])[0, 1:]))) < 1e-9
    # the export resamples the same retimed motion, within the limits, to the same end
    samples = resample(doc, 100.0, robot)
    assert samples.t[-1] == pytest.approx(doc["duration"], abs=1e-9)
    assert (np.abs(samples.velocities) <= np.asarray(doc["rate_limit"]) * (1 + 1e-9)).all()
    assert (np.abs(samples.accelerations)
            <= np.asarray(doc["acceleration_limit"]) * (1 + 1e-9)).all()
    np.testing.assert_allclose(samples.positions[-1], doc["joint_end"], atol=1e-12)
    np.testing.assert_allclose(samples.base_position[-1], nominal["base_final"]["position"],
                               rtol=0, atol=1e-9)


@pytest.mark.slow
def test_toppra_on_the_paper_case_beats_the_uniform_scale_and_keeps_the_base(tmp_path):
    nominal = _plan(tmp_path, "nominal")
    doc = _plan(tmp_path, "min", "min")
    uniform = _plan(tmp_path, "uniform", "min-uniform")
    assert uniform["retiming"] is None and uniform["minimum_time"] is True
    assert uniform["duration"] == pytest.approx(doc["retiming"]["uniform_duration"], rel=1e-12)
    _checked_against_nominal(doc, nominal)
    assert doc["base_final"] == nominal["base_final"]  # the same rollout of the same path
    for key in ("position", "quaternion_wxyz"):  # the same path at another t_f
        np.testing.assert_allclose(uniform["base_final"][key], nominal["base_final"][key],
                                   rtol=0, atol=1e-12)


@pytest.mark.slow
def test_toppra_on_the_panda_beats_the_uniform_scale_and_keeps_the_base(tmp_path):
    nominal = _plan(tmp_path, "nominal", robot="panda")
    doc = _plan(tmp_path, "min", "min", robot="panda")
    _checked_against_nominal(doc, nominal)
