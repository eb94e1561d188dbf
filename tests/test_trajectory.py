"""The sinusoidal 7th-order polynomial joint trajectories (eqs. (3.1)-(3.11))."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.core.errors import TaskError
from planner.paths.paper import (
    PaperFamily,
    free_coefficient_basis,
    from_paper_coefficients,
    to_paper_coefficients,
)

LOWER = np.array([-np.pi, -2.0, -1.0, -3.0, -0.5, -2.9])
UPPER = np.array([np.pi, 2.5, 1.5, -0.1, 2.0, 3.7])
THETA0 = np.array([0.0, 0.3, 0.2, -1.0, 1.0, 0.5])
THETAD = np.array([-1.2, 2.1, -0.8, -2.5, 0.1, 3.2])
TRAJ = PaperFamily(THETA0, THETAD, LOWER, UPPER, 6.0)

coefficients = arrays(np.float64, (12,), elements=st.floats(-50, 50))


@settings(max_examples=60, deadline=None)
@given(coefficients)
def test_boundary_conditions_hold(x):
    theta, rate, acc = TRAJ.evaluate(x, [0.0, TRAJ.duration])
    np.testing.assert_allclose(theta[0, 0], THETA0, atol=1e-12)
    np.testing.assert_allclose(theta[0, 1], THETAD, atol=1e-12)
    np.testing.assert_allclose(rate[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(acc[0], 0.0, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (12,), elements=st.floats(-1e6, 1e6)))
def test_joint_limits_are_never_exceeded(x):
    theta, = TRAJ.evaluate(x, np.linspace(0, TRAJ.duration, 301), derivatives=0)
    assert np.all(theta >= LOWER - 1e-12) and np.all(theta <= UPPER + 1e-12)


def test_coefficients_solve_the_boundary_equations():
    """b_3..b_5 from an independent linear solve of s(1) = S, s'(1) = s''(1) = 0."""
    powers = np.array([[1, 1, 1], [3, 4, 5], [6, 12, 20]], dtype=float)
    rng = np.random.default_rng(0)
    for _ in range(5):
        span, b6, b7 = rng.normal(size=3)
        rhs = np.array([span - b6 - b7, -6 * b6 - 7 * b7, -30 * b6 - 42 * b7])
        expected = np.linalg.solve(powers, rhs)
        got = np.array([span, b6, b7]) @ free_coefficient_basis()
        np.testing.assert_allclose(got[3:6], expected, atol=1e-12)
        np.testing.assert_allclose(got[6:], [b6, b7])
        # the printed (3.8) and (3.10) agree; the printed (3.9) has the opposite sign
        assert got[3] == pytest.approx(-(3 * b7 + b6 - 10 * span))
        assert got[5] == pytest.approx(-(6 * b7 + 3 * b6 - 6 * span))
        assert got[4] == pytest.approx(+(8 * b7 + 3 * b6 - 15 * span))


def test_derivatives_match_finite_differences():
    x = np.random.default_rng(1).uniform(-5, 5, (3, 12))
    t = np.linspace(0.3, 5.7, 9)
    h = 1e-5
    theta, rate, acc = TRAJ.evaluate(x, t)
    plus, minus = TRAJ.evaluate(x, t + h, 0)[0], TRAJ.evaluate(x, t - h, 0)[0]
    np.testing.assert_allclose((plus - minus) / (2 * h), rate, atol=1e-7)
    np.testing.assert_allclose((plus - 2 * theta + minus) / h ** 2, acc, atol=2e-3)


def test_zero_vector_is_the_plain_quintic_in_s():
    tau = np.linspace(0, 1, 11)
    theta, = TRAJ.evaluate(np.zeros(12), tau * TRAJ.duration, 0)
    s = TRAJ.s_initial + (TRAJ.s_final - TRAJ.s_initial) * (
        10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5)[:, None]
    np.testing.assert_allclose(theta[0], TRAJ.amplitude * np.sin(s) + TRAJ.offset, atol=1e-14)


def test_paper_units_round_trip():
    a = np.random.default_rng(2).normal(size=12) * 1e-5
    x = from_paper_coefficients(a, 8.0)
    assert x[1] == pytest.approx(a[1] * 8.0 ** 7)
    assert x[0] == pytest.approx(a[0] * 8.0 ** 6)
    np.testing.assert_allclose(to_paper_coefficients(x, 8.0), a)


@pytest.mark.parametrize("kwargs, match", [
    (dict(duration=0.0), "duration"),
    (dict(duration=-1.0), "duration"),
    (dict(theta_initial=np.full(6, 5.0)), "outside"),
    (dict(theta_final=UPPER), "outside"),
])
def test_invalid_trajectories(kwargs, match):
    args = dict(theta_initial=THETA0, theta_final=THETAD, lower=LOWER, upper=UPPER, duration=6.0)
    args.update(kwargs)
    with pytest.raises(TaskError, match=match):
        PaperFamily(**args)


def test_wrong_number_of_coefficients():
    with pytest.raises(TaskError, match="expected 12 shape coefficients"):
        TRAJ.evaluate(np.zeros(11), [0.0])
