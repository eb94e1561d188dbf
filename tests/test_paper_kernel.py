"""The compiled evaluation of the paper's family against its numpy statement and calculus."""

import numpy as np
import pytest

from planner.paths.paper import PaperFamily, reference_evaluate_by_joint


@pytest.fixture
def family():
    """Asymmetric limits and a start off their centre: s_0 and D2 are not 0."""
    lower = np.array([-np.pi, -2.0, -1.5, -3.0, -2.5, -1.0])
    upper = np.array([np.pi, 2.5, 2.0, 1.0, 2.5, 3.0])
    return PaperFamily(theta_initial=np.array([0.5, -1.2, 0.4, -2.0, 1.0, 0.0]),
                       theta_final=np.array([0.3, -0.8, 1.1, 0.2, -0.4, 0.9]),
                       lower=lower, upper=upper, duration=8.0)


@pytest.mark.parametrize("derivatives", [0, 1, 2])
@pytest.mark.parametrize("own_final", [False, True])
def test_kernel_equals_the_numpy_statement(family, rng, derivatives, own_final):
    x = rng.uniform(-5, 5, (300, 12))
    t = np.sort(rng.uniform(0, 8.0, 37))
    theta_final = (None if not own_final else
                   family.lower + (family.upper - family.lower) * rng.uniform(0.05, 0.95,
                                                                              (300, 6)))
    fast = family.evaluate_by_joint(x, t, derivatives, theta_final)
    ref = reference_evaluate_by_joint(family, x, t, derivatives, theta_final)
    assert len(fast) == len(ref) == derivatives + 1
    for f, r in zip(fast, ref):
        assert f.shape == (300, 6, 37) and f.flags.c_contiguous
        np.testing.assert_allclose(f, r, rtol=1e-14, atol=1e-14)


def test_derivatives_are_those_of_the_angles(family, rng):
    # central differences of theta and theta_dot (h = 1e-5 s: error ~1e-9): a wrong sign or a
    # missing term of the chain rule is off by O(1)
    x = rng.uniform(-5, 5, (20, 12))
    t = np.linspace(0.5, 7.5, 15)
    h = 1e-5
    theta, theta_dot, theta_ddot = family.evaluate_by_joint(x, t, 2)
    plus, minus = (family.evaluate_by_joint(x, t + s, 1) for s in (h, -h))
    np.testing.assert_allclose(theta_dot, (plus[0] - minus[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(theta_ddot, (plus[1] - minus[1]) / (2 * h), atol=1e-6)


def test_boundary_conditions_and_rows_independent(family, rng):
    x = rng.uniform(-5, 5, (7, 12))
    theta, theta_dot, theta_ddot = family.evaluate_by_joint(x, np.array([0.0, 8.0]), 2)
    np.testing.assert_allclose(theta[:, :, 0], np.broadcast_to(family.theta_initial, (7, 6)),
                               atol=1e-12)
    np.testing.assert_allclose(theta[:, :, 1], np.broadcast_to(family.theta_final, (7, 6)),
                               atol=1e-12)
    np.testing.assert_allclose(theta_dot, 0, atol=1e-12)
    np.testing.assert_allclose(theta_ddot, 0, atol=1e-12)
    alone = family.evaluate_by_joint(x[3:4], np.array([0.0, 8.0]), 2)
    for a, b in zip(alone, (theta, theta_dot, theta_ddot)):
        np.testing.assert_array_equal(a[0], b[3])


def test_non_finite_shapes_give_nan_not_an_error(family):
    x = np.zeros((2, 12))
    x[1, 3] = np.inf
    theta, theta_dot = family.evaluate_by_joint(x, np.linspace(0, 8, 5), 1)
    assert np.isfinite(theta[0]).all() and np.isnan(theta[1, 1, 1:]).all()
