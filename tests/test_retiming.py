"""Tests of planner.paths.retiming and planner.solve.mintime.time_optimal (TOPP-RA).

The time-optimal law along a path: no longer than the uniform scale, within the limits on a
grid denser than the one it was checked on, at a limit almost everywhere (bang-bang), and the
base motion along it the path's own (time-scale invariance), to 1e-9.
"""

import numpy as np
import pytest

from planner.config.assemble import build_problem
from planner.core.errors import TaskError
from planner.dynamics.rollout import Discretization, rollout
from planner.paths.retiming import IntervalTime, Retiming, path_states
from planner.paths.segment import Segment
from planner.problem.limits import law_peaks
from planner.solve.mintime import minimum_duration, time_optimal


@pytest.fixture(scope="module", params=["paper", "bspline"])
def case(request, paper_robot, paper_task):
    problem = build_problem(paper_robot, paper_task, trajectory=request.param)
    rng = np.random.default_rng(7)
    m = problem.shape_dimension
    lo, hi = problem.box_lower[:m], problem.box_upper[:m]
    shape = problem.trajectory.neutral_shape() + 0.1 * (hi - lo) * rng.uniform(-0.5, 0.5, m)
    theta = problem.ik.joints
    law = time_optimal(problem.trajectory, shape, problem.task.rate_limit,
                       problem.task.acceleration_limit, theta)
    return problem, shape, theta, law


def ratios(problem, shape, theta, law, per_interval):
    """|rate| / limit and |acceleration| / limit (T, n) on ``per_interval`` times per interval."""
    _, s, sd, sdd = law.dense(per_interval)
    _, rate, acc = path_states(problem.trajectory, shape, theta, s, sd, sdd)
    return np.abs(rate) / problem.task.rate_limit, np.abs(acc) / problem.task.acceleration_limit


def test_the_law_is_shorter_than_the_uniform_scale(case):
    problem, shape, theta, law = case
    uniform = minimum_duration(problem.trajectory, shape, problem.task.rate_limit,
                               problem.task.acceleration_limit, theta)
    assert law.duration < 0.95 * uniform


def test_the_law_is_within_the_limits_densely_and_at_one_almost_everywhere(case):
    problem, shape, theta, law = case
    # far denser than the law's grid (401 times per interval): within, to rounding (a check
    # on 9 samples per interval alone let a sharp peak near the rest end pass 1.2e-5 over)
    rate, acc = ratios(problem, shape, theta, law, 401)
    assert rate.max() <= 1 + 1e-9 and acc.max() <= 1 + 1e-9
    # it touches: its peaks, maximized between samples, are at the limit
    peaks = law_peaks(problem.trajectory, shape, theta, law)
    touch = max((peaks[0] / problem.task.rate_limit).max(),
                (peaks[2] / problem.task.acceleration_limit).max())
    assert 1 - 1e-9 < touch <= 1 + 1e-9
    rate, acc = ratios(problem, shape, theta, law, 41)
    # bang-bang: at most grid points some joint is near its limit (the uniform scale is at a
    # limit at one instant only)
    active = np.maximum(rate, acc).max(axis=1)
    assert np.mean(active > 0.95) > 0.9
    _, ss, sd, sdd = law.dense(2)
    uniform = np.maximum(*(r.max(axis=1) for r in ratios(
        problem, shape, theta, Retiming(law.s, np.full_like(law.s, 1.0)), 2)))
    assert np.mean(uniform / uniform.max() > 0.95) < 0.5


def test_the_law_is_rest_to_rest_and_its_inverse_holds(case):
    problem, shape, theta, law = case
    assert law.sdot[0] == law.sdot[-1] == 0
    seg = Segment(problem.trajectory, shape, theta, 0.0, retiming=law)
    q, qd, _ = seg.evaluate(np.array([0.0, law.duration]))
    np.testing.assert_allclose(q, [problem.trajectory.theta_initial, theta], atol=1e-12)
    np.testing.assert_allclose(qd, 0, atol=1e-12)
    t = np.linspace(0, law.duration, 997)
    np.testing.assert_allclose(law.time_at(law.evaluate(t)[0]), t, atol=1e-9)
    np.testing.assert_allclose(law.evaluate(law.times)[0], law.s, atol=1e-12)
    back = Retiming.from_dict(law.as_dict())
    np.testing.assert_array_equal(back.times, law.times)
    # the rates are the derivative of the angles (finite differences of the evaluated motion)
    h = 1e-6
    tm = np.linspace(0.01, law.duration - 0.01, 50)
    fd = (seg.evaluate(tm + h, 0)[0] - seg.evaluate(tm - h, 0)[0]) / (2 * h)
    np.testing.assert_allclose(fd, seg.evaluate(tm, 1)[1], atol=1e-6)


def test_the_base_motion_along_the_law_is_the_paths(case):
    """Time-scale invariance: the rollout in real time along the law ends where the 8 s plan does.

    The rollout's steps fall on the law's grid times (IntervalTime), where the joint
    accelerations jump, so its order-6 steps integrate smooth pieces. The reference is the 8 s
    path on 20 times the plan's steps (the B-spline's knots are not on the plan's 28 steps: its
    own rollout is 4e-9 m off there).
    """
    problem, shape, theta, law = case
    rot0, pos0 = problem.initial_rotation, np.asarray(problem.task.base_position)
    disc = problem.discretization
    nominal = rollout(problem.robot, problem.trajectory, shape[None], rot0, pos0,
                      Discretization(20 * disc.steps, disc.order), theta_final=theta[None])
    retimed = rollout(problem.robot, IntervalTime(problem.trajectory, law), shape[None], rot0,
                      pos0, Discretization(law.intervals, 6), theta_final=theta[None])
    np.testing.assert_allclose(retimed.final_position, nominal.final_position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(retimed.final_rotation, nominal.final_rotation, rtol=0, atol=1e-9)
    # and a uniform-step rollout in real time, across the jumps, is less accurate: the check
    # above is not trivially met
    coarse = rollout(problem.robot, IntervalTime(problem.trajectory, law), shape[None], rot0,
                     pos0, Discretization(law.intervals // 10, 6), theta_final=theta[None])
    assert np.abs(coarse.final_position - nominal.final_position).max() > 1e-11


@pytest.mark.parametrize("s, sdot", [([0, 1], [0, 0]), ([0, 0.5], [0, 1]),
                                     ([0, 0.6, 0.4, 1], [0, 1, 1, 0]), ([0, 1], [0, -1]),
                                     ([0, 0.5, 1], [0, np.nan, 0])])
def test_a_bad_law_is_refused(s, sdot):
    with pytest.raises(TaskError, match="retiming"):
        Retiming(np.array(s, float), np.array(sdot, float))
