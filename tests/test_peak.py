"""``[objective] peak_attitude_deg``: the dense peak, the key's checks, the warning, the plan.

The slow test plans the paper case with the bound (the B-spline config, tolerance 0.001 deg)
and recomputes the peak from the saved trajectory with an independent integrator (scipy's
DOP853 on the attitude quaternion, its dense output maximized), not the Magnus rollout.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

import planner
from planner.config.files import CONFIG_DIR
from planner.core.errors import ConfigError, TaskError
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.dynamics.rollout import (
    Discretization,
    attitude_half_sines,
    dense_attitude_peak,
    rollout,
)
from planner.model.coupling import base_twists
from planner.results.document import plan_warnings
from planner.solve.attitude import _peak_constraint, peak_kept
from planner.solve.plan import Plan

BSPLINE = CONFIG_DIR / "paper_bspline.toml"


@pytest.fixture(scope="module")
def bspline():
    return planner.load_problem(BSPLINE)


def _random_path(problem, seed=3):
    rng = np.random.default_rng(seed)
    return 0.6 * rng.standard_normal(problem.shape_dimension)


def test_half_sines_are_sin_of_half_the_angle():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    reference = quaternion_wxyz_to_rotation(np.array([np.cos(0.3), *(np.sin(0.3) * axis)]))
    for angle in (0.0, 1e-6, 0.2, 2.5):
        turn = quaternion_wxyz_to_rotation(np.array([np.cos(angle / 2), *(np.sin(angle / 2)
                                                                          * axis[::-1])]))
        got = attitude_half_sines((reference @ turn)[None], reference)[0]
        assert got == pytest.approx(np.sin(angle / 2), abs=1e-14)


def test_dense_peak_finds_the_peak_between_coarse_samples(bspline):
    """The local maximization: from 20 steps, closer to a 4000-step grid than its samples."""
    shape = _random_path(bspline)
    rot = bspline.initial_rotation
    fine = rollout(bspline.robot, bspline.trajectory, shape[None], rot,
                   discretization=Discretization(4000, 6), record=True)
    truth = np.degrees(2 * np.arcsin(attitude_half_sines(fine.rotation[0], rot))).max()
    coarse = rollout(bspline.robot, bspline.trajectory, shape[None], rot,
                     discretization=Discretization(20, 6), record=True)
    sampled = np.degrees(2 * np.arcsin(attitude_half_sines(coarse.rotation[0], rot))).max()
    peak, t = dense_attitude_peak(bspline.robot, bspline.trajectory, shape, rot, steps=20)
    assert abs(peak[0] - truth) < 0.2 * abs(sampled - truth)
    assert 0.0 < t[0] < bspline.task.duration
    dense, _ = dense_attitude_peak(bspline.robot, bspline.trajectory, shape, rot)
    assert dense[0] == pytest.approx(truth, rel=1e-6)


@pytest.mark.parametrize("value, message", [(0, "must be > 0"), (-1.0, "must be > 0"),
                                            (181, r"\[1e-06, 180\]"), (1e-7, "1e-06"),
                                            ("2", "number"), (True, "number")])
def test_the_key_is_range_checked(tmp_path, value, message):
    path = tmp_path / "c.toml"
    text = f'"{value}"' if isinstance(value, str) else str(value).lower()
    path.write_text(f"[objective]\nattitude_tolerance_deg = 0.001\npeak_attitude_deg = {text}\n")
    with pytest.raises(ConfigError, match=f"peak_attitude_deg.*{message}"):
        planner.load_problem(path)


def test_the_key_needs_the_attitude_stage(bspline):
    with pytest.raises(TaskError, match="peak_attitude_deg needs attitude_tolerance_deg"):
        dataclasses.replace(bspline, peak_attitude_deg=2.0)
    paper = planner.load_problem(BSPLINE, reach="paper")
    with pytest.raises(TaskError, match="exact reach"):
        dataclasses.replace(paper, attitude_tolerance_deg=0.001, peak_attitude_deg=2.0)
    assert bspline.peak_attitude_deg is None  # no key: not bounded
    # a drifting base turns anyway: a bound from the initial attitude would mean nothing
    moving = planner.load_problem(BSPLINE, base_twist=[0.0, 0.0, 0.0, 0.0, 0.0, 0.01])
    with pytest.raises(TaskError, match="base_twist"):
        dataclasses.replace(moving, attitude_tolerance_deg=0.001, peak_attitude_deg=2.0)


def test_the_constraint_and_the_warning_follow_the_dense_peak(bspline):
    shape = _random_path(bspline)
    theta = bspline.trajectory.theta_final
    peak, _ = dense_attitude_peak(bspline.robot, bspline.trajectory, shape,
                                  bspline.initial_rotation, theta_final=theta[None])
    y = np.concatenate([shape, theta])
    for bound, kept in ((0.5 * peak[0], False), (1.2 * peak[0], True)):
        problem = dataclasses.replace(bspline, attitude_tolerance_deg=180.0,
                                      peak_attitude_deg=float(bound))
        assert (_peak_constraint(problem)(y[None]).min() >= 0) == kept
        assert peak_kept(problem, y) == kept
        plan = Plan(problem, y, None, None, None, 0.0, theta_final=theta)
        flagged = [w for w in plan_warnings(plan) if w.startswith("peak attitude")]
        assert len(flagged) == (0 if kept else 1)


def _reference_peak(problem, shape, theta_final) -> tuple:
    """Peak and final attitude [deg] by DOP853 on the quaternion ODE, densely maximized."""
    family = problem.trajectory

    def rhs(t, q):
        theta, rate = family.evaluate(shape[None], [t], derivatives=1,
                                      theta_final=theta_final[None])
        ox, oy, oz = base_twists(problem.robot, theta[0], rate[0])[0][3:]
        omega = np.array([[0, -ox, -oy, -oz], [ox, 0, oz, -oy], [oy, -oz, 0, ox],
                          [oz, oy, -ox, 0]])
        return 0.5 * omega @ q

    q0 = rotation_to_quaternion_wxyz(problem.initial_rotation)
    sol = solve_ivp(rhs, (0.0, family.duration), q0, method="DOP853", rtol=1e-10, atol=1e-12,
                    dense_output=True)

    def angle(t):
        q = sol.sol(t)
        q = q / np.linalg.norm(q, axis=0)
        w = np.abs(q0 @ q)  # cos(phi / 2) of conj(q0) q
        return np.degrees(2 * np.arccos(np.minimum(1.0, w)))

    t = np.linspace(0.0, family.duration, 4001)
    k = int(np.argmax(angle(t)))
    best = minimize_scalar(lambda s: -angle(np.array([s]))[0],
                           bounds=(t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]),
                           method="bounded", options={"xatol": 1e-9})
    return max(-best.fun, angle(t).max()), float(angle(np.array([family.duration]))[0])


@pytest.mark.slow
def test_the_paper_case_plans_within_half_the_peak(tmp_path):
    """Must show: peak <= 2.65 deg, final attitude <= 0.001 deg, exit 0, recomputed."""
    bound, tolerance = 2.65, 0.001
    config = tmp_path / "peak.toml"
    config.write_text(BSPLINE.read_text() + "\n[objective]\n"
                      f"attitude_tolerance_deg = {tolerance}\npeak_attitude_deg = {bound}\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run([sys.executable, "-m", "planner.solve", "--config", str(config),
                          "--generations", "2", "--workers", "1", "--out",
                          str(tmp_path / "out"), "--quiet", "--plots"],
                         capture_output=True, text=True, timeout=900, env=env, cwd=ROOT)
    assert run.returncode == 0, run.stderr[-2000:]
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    assert doc["peak_attitude_deg"] == bound and doc["warnings"] == []
    assert (tmp_path / "out" / "figures" / "peak-attitude.png").exists()
    problem = planner.load_problem(config)
    shape = problem.trajectory.from_coefficients(np.asarray(doc["coefficients"]))
    peak, final = _reference_peak(problem, shape, np.asarray(doc["joint_final"]))
    assert peak <= bound
    assert final <= tolerance
    assert doc["base_peak"]["attitude_deg"] <= peak + 1e-6  # the samples are on the motion
    assert doc["base_error"]["attitude_deg"] == pytest.approx(final, abs=1e-5)
