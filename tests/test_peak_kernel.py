"""The compiled peak bounds of the paper's family against their numpy statement."""

import numpy as np
import pytest

from planner.paths.paper import (
    PEAK_SUBINTERVALS,
    PaperFamily,
    peak_bounds,
    reference_peak_derivative_bounds,
    reference_peak_excess,
)


@pytest.fixture(params=[8.0, 2.5])
def family(request):
    """A family at 8 s and, to break the limits often, at 2.5 s; asymmetric limits and a start
    off their centre, so that s_0 and D2 are not 0."""
    lower = np.array([-np.pi, -2.0, -1.5, -3.0, -2.5, -1.0])
    upper = np.array([np.pi, 2.5, 2.0, 1.0, 2.5, 3.0])
    return PaperFamily(theta_initial=np.array([0.5, -1.2, 0.4, -2.0, 1.0, 0.0]),
                       theta_final=np.array([0.3, -0.8, 1.1, 0.2, -0.4, 0.9]),
                       lower=lower, upper=upper, duration=request.param)


def test_kernel_bounds_equal_the_numpy_statement(family, rng):
    x = rng.uniform(-5, 5, (500, 12)) * rng.uniform(0, 1, (500, 1))
    ref = reference_peak_derivative_bounds(family, x)
    for fast, ref in zip(family.peak_derivative_bounds(x), ref):
        np.testing.assert_allclose(fast, ref, rtol=1e-13, atol=0)


@pytest.mark.parametrize("per_joint", [False, True])
def test_excess_equals_the_excess_of_the_bounds(family, rng, per_joint):
    # rows from within every limit to far over them (limits at quantiles of the bounds): the kernel
    # skips the trigonometry of joints its cruder bound already puts within; the sum must not
    # change
    x = rng.uniform(-5, 5, (500, 12)) * rng.uniform(0, 1, (500, 1))
    rate, acc = reference_peak_derivative_bounds(family, x)
    if per_joint:
        rate_limit, acc_limit = np.quantile(rate, 0.9, axis=0), np.quantile(acc, 0.9, axis=0)
    else:
        rate_limit, acc_limit = np.median(rate.max(axis=1)), np.median(acc.max(axis=1))
    ref = reference_peak_excess(family, x, rate_limit, acc_limit)
    fast = family.peak_excess(x, rate_limit, acc_limit)
    for f, r in zip(fast, ref):
        np.testing.assert_allclose(f, r, rtol=1e-12, atol=1e-14)
        assert (r == 0).any() and (r > 0).any()  # both cases occur


def test_per_row_final_joints(family, rng):
    x = rng.uniform(-2, 2, (50, 12))
    theta = rng.uniform(-1, 1, (50, 6))
    span = family.span(theta)
    ref = peak_bounds(span, x[:, 0::2], x[:, 1::2], family.amplitude, family.duration,
                      PEAK_SUBINTERVALS, family.s_initial)
    for fast, r in zip(family.peak_derivative_bounds(x, theta_final=theta), ref):
        np.testing.assert_allclose(fast, r, rtol=1e-13)
    limits = np.quantile(ref[0], 0.8, axis=0), np.quantile(ref[1], 0.8, axis=0)
    excess = family.peak_excess(x, *limits, theta_final=theta)
    for f, r, limit in zip(excess, ref, limits):
        np.testing.assert_allclose(f, np.maximum(r - limit, 0).sum(-1), rtol=1e-12, atol=1e-14)


def test_bounds_hold_the_dense_peaks(family, rng):
    # the numpy statement is itself checked against dense grids in test_limits.py; here the
    # kernel directly: its bounds are >= the peaks on 4001 samples
    x = rng.uniform(-5, 5, (20, 12))
    t = np.linspace(0.0, family.duration, 4001)
    _, rate, acc = family.evaluate(x, t, derivatives=2)
    bound_rate, bound_acc = family.peak_derivative_bounds(x)
    assert np.all(bound_rate >= np.abs(rate).max(axis=1))
    assert np.all(bound_acc >= np.abs(acc).max(axis=1))
    assert np.all(bound_rate <= 1.1 * np.abs(rate).max(axis=1) + 1e-9)  # and stay tight


def test_the_precheck_pieces_nest_the_fine_ones_and_never_hide_an_excess(family, rng):
    # each fine piece must lie in one coarse piece (else the coarse hull bounds nothing); and
    # with limits just above the tight bounds of some joints (the coarse crude bound is then
    # over them), the excess must still be the fine one's
    from planner.paths.paper import PRECHECK_SUBINTERVALS

    assert PEAK_SUBINTERVALS % PRECHECK_SUBINTERVALS == 0
    x = rng.uniform(-5, 5, (300, 12)) * rng.uniform(0, 1, (300, 1))
    rate, acc = reference_peak_derivative_bounds(family, x)
    rate_limit, acc_limit = rate.max(axis=0) * 1.0001, np.quantile(acc, 0.5, axis=0)
    ref = reference_peak_excess(family, x, rate_limit, acc_limit)
    for f, r in zip(family.peak_excess(x, rate_limit, acc_limit), ref):
        np.testing.assert_allclose(f, r, rtol=1e-12, atol=1e-14)
