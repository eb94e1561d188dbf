"""Tests of planner.core.numdiff: batched differences agree with an independent 5-point stencil."""

import numpy as np
import pytest

from planner.config.assemble import build_problem
from planner.core.numdiff import (
    FORWARD_STEP,
    LastPoint,
    central_differences,
    difference_steps,
    forward_differences,
)
from planner.problem.gradients import (
    OUTPUTS,
    fitness_gradient,
    path_jacobian,
    path_outputs,
    pose_jacobian,
)


def analytic(rows):
    y0, y1, y2 = rows.T
    return np.stack([np.sin(y0) * y1, np.exp(0.5 * y2) - y0 ** 3], axis=1)


def analytic_jacobian(y):
    y0, y1, y2 = y
    return np.array([[np.cos(y0) * y1, np.sin(y0), 0.0],
                     [-3 * y0 ** 2, 0.0, 0.5 * np.exp(0.5 * y2)]])


def test_differences_match_an_analytic_jacobian():
    y = np.array([0.7, -1.3, 2.1])
    calls = []

    def counted(rows):
        calls.append(rows.shape[0])
        return analytic(rows)

    central = central_differences(counted, y)
    np.testing.assert_allclose(central.value, analytic(y[None])[0], rtol=1e-15)
    np.testing.assert_allclose(central.matrix, analytic_jacobian(y), rtol=1e-8, atol=1e-10)
    forward = forward_differences(counted, y)
    np.testing.assert_allclose(forward.matrix, analytic_jacobian(y), rtol=1e-5, atol=1e-6)
    assert calls == [7, 4] and central.rows == 7 and forward.rows == 4  # one batch each


def test_differences_stay_in_the_box_at_its_bounds():
    """A function undefined outside the box (as Theta_d past a joint limit), at a point on its
    upper bound and one on its lower bound: one-sided steps inwards, the same accuracy."""
    lower, upper = np.array([-1.0, -2.0, -3.0]), np.array([0.7, 2.0, 3.0])
    y = np.array([0.7, -2.0 + 1e-9, 2.1])

    def inside_only(rows):
        out = analytic(rows)
        out[np.any((rows < lower) | (rows > upper), axis=1)] = np.nan
        return out

    assert not np.all(np.isfinite(central_differences(inside_only, y).matrix))
    bounded = central_differences(inside_only, y, lower=lower, upper=upper)
    assert bounded.rows == 7
    np.testing.assert_allclose(bounded.matrix, analytic_jacobian(y), rtol=1e-8, atol=1e-9)
    # away from the bounds the stencil is the central one
    inner = np.array([0.1, 0.2, 0.3])
    np.testing.assert_array_equal(central_differences(analytic, inner).matrix,
                                  central_differences(analytic, inner, lower=lower,
                                                      upper=upper).matrix)


@pytest.fixture(scope="module")
def bspline_problem(paper_robot, paper_task):
    return build_problem(paper_robot, paper_task, trajectory="bspline",
                         trajectory_options={"control_points": 3})


def stencil(problem, y, step=1e-3):
    """The Jacobian of path_outputs by the 5-point stencil, one row per call (independent)."""
    h = step * np.maximum(np.abs(y), 1.0)
    out = np.zeros((len(OUTPUTS), y.size))
    for i in range(y.size):
        e = np.zeros(y.size)
        e[i] = h[i]

        def f(s):
            return path_outputs(problem, (y + s * e)[None])[0]
        out[:, i] = (-f(2) + 8 * f(1) - 8 * f(-1) + f(-2)) / (12 * h[i])
    return out


@pytest.mark.parametrize("name", ["paper_problem", "bspline_problem"])
def test_path_jacobian_matches_the_stencil(name, request, rng):
    problem = request.getfixturevalue(name)
    m = problem.shape_dimension
    y = np.concatenate([problem.trajectory.neutral_shape() + 0.05 * rng.standard_normal(m),
                        problem.ik.joints + 0.02 * rng.standard_normal(problem.robot.n_joints)])
    ev = problem.evaluate_path(y[None, :m], y[None, m:])
    assert ev.terms["rate"][0] == ev.terms["clearance"][0] == 0.0  # a smooth point
    jac = path_jacobian(problem, y)
    assert jac.rows == 2 * y.size + 1
    ref = stencil(problem, y)
    scale = np.abs(ref).max(axis=1, keepdims=True)
    assert (np.abs(jac.matrix - ref) / scale).max() < 1e-6  # relative, output by output
    np.testing.assert_allclose(jac.value, path_outputs(problem, y[None])[0], rtol=1e-14)
    f, grad = fitness_gradient(problem, y)
    assert f == pytest.approx(float(ev.fitness[0]), rel=1e-14)
    np.testing.assert_allclose(grad, jac.matrix[0])
    pose = pose_jacobian(problem, y)
    np.testing.assert_allclose(pose.value[:3], ev.quaternion_error[0, 1:], atol=1e-15)
    np.testing.assert_allclose(pose.value[3:], ev.base_position[0], atol=1e-15)


def test_the_attitude_depends_on_the_path_not_only_its_end(paper_problem):
    # nonholonomy: the shape moves the final attitude with Theta_d held (a zero block would
    # mean the rollout ignores the path between the ends)
    m = paper_problem.shape_dimension
    y = np.concatenate([np.zeros(m), paper_problem.ik.joints])
    block = pose_jacobian(paper_problem, y).matrix[:3, :m]
    assert np.linalg.matrix_rank(block, tol=1e-8) == 3


def test_forward_differences_with_the_value_known_evaluate_the_steps_only():
    y = np.array([0.7, -1.3, 2.1])
    full = forward_differences(analytic, y)
    given = forward_differences(analytic, y, value=analytic(y[None])[0])
    assert given.rows == 3 and full.rows == 4
    np.testing.assert_array_equal(given.matrix, full.matrix)
    # signed steps: backwards along the first axis, the same slope to O(h)
    steps = difference_steps(y, FORWARD_STEP) * np.array([-1.0, 1.0, 1.0])
    back = forward_differences(analytic, y, steps=steps)
    np.testing.assert_allclose(back.matrix, analytic_jacobian(y), rtol=1e-5, atol=1e-6)


def test_difference_steps_turn_inwards_at_the_upper_bound():
    y = np.array([0.0, 1.0, 3.0])
    h = difference_steps(y, 1e-3, floor=2.0, upper=np.array([1.0, 1.0, 10.0]))
    np.testing.assert_array_equal(h, [2e-3, -2e-3, 3e-3])


@pytest.mark.parametrize("method", ["central", "forward"])
def test_last_point_computes_each_value_and_jacobian_once(method):
    calls = []

    def counted(rows):
        calls.append(rows.shape[0])
        return analytic(rows)

    point = LastPoint(counted, method)
    y = np.array([0.7, -1.3, 2.1])
    for _ in range(3):
        np.testing.assert_array_equal(point.value(y), analytic(y[None])[0])
        np.testing.assert_allclose(point.jacobian(y), analytic_jacobian(y), rtol=1e-5,
                                   atol=1e-6)
    # forward: the value, then the D steps beside it; central: the value row, then 2D + 1
    assert calls == ([1, 3] if method == "forward" else [1, 7])
    assert point.rows == sum(calls)
    z = y + 0.1
    point.value(z)
    point.value(y)  # a new point forgets the old one
    assert calls[-2:] == [1, 1]


def test_last_point_keeps_central_rows_inside_the_box():
    lower, upper = np.array([-1.0, -2.0, -3.0]), np.array([0.7, 2.0, 3.0])

    def inside_only(rows):
        assert np.all((rows >= lower) & (rows <= upper))
        return analytic(rows)

    point = LastPoint(inside_only, "central", lower=lower, upper=upper)
    np.testing.assert_allclose(point.jacobian(np.array([0.7, 0.0, -3.0])),
                               analytic_jacobian(np.array([0.7, 0.0, -3.0])), rtol=1e-8,
                               atol=1e-9)


def test_jacobian_rows_are_contiguous_gradients():
    """scipy's SLSQP reads a gradient as a contiguous array: each row handed to it must be one."""
    y = np.array([0.7, -1.3, 2.1])
    for jac in (central_differences(analytic, y), forward_differences(analytic, y)):
        assert jac.matrix.flags.c_contiguous and jac.matrix[0].flags.c_contiguous
