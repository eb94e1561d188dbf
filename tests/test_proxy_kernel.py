"""The compiled proxy (planner.collision.proxy_kernel) against its numpy twin (collision.proxy)."""

import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_URDF

from planner.collision.geometry import build_collision_model
from planner.collision.proxy import build_proxy, reference_distances, reference_shortfall
from planner.model.mount import mount_arm
from planner.model.robot import load_robot


def odd_joints_urdf(folder):
    """The paper arm with an unaligned axis (joint 2), a negative one (3), a prismatic (4)."""
    text = PAPER_URDF.read_text()
    axes = iter(['<axis xyz="0 0 1"/>', '<axis xyz="0.6 0 0.8"/>', '<axis xyz="0 -1 0"/>'])
    text = re.sub(r'<axis xyz="0 0 1"/>', lambda m: next(axes, m.group(0)), text)
    text = text.replace('<joint name="joint4" type="revolute">',
                        '<joint name="joint4" type="prismatic">')
    path = folder / "odd_joints.urdf"
    path.write_text(text)
    return path


@pytest.fixture(scope="module", params=["paper", "ur5", "panda", "odd joints"])
def proxy(request, tmp_path_factory):
    """The paper arm (satellite cylinder), the mounted UR5 and Panda (boxes on the satellite),
    and the paper arm with unaligned, negative and prismatic joints (every kinematics branch)."""
    folder = tmp_path_factory.mktemp(request.param.replace(" ", "_"))
    urdf = {"paper": lambda: PAPER_URDF, "odd joints": lambda: odd_joints_urdf(folder)}.get(
        request.param, lambda: mount_arm(request.param, folder))()
    return build_proxy(build_collision_model(load_robot(urdf)))


def states(proxy, count, seed):
    robot_model = proxy.model
    n = robot_model.nq - 7
    lower = robot_model.lowerPositionLimit[7:]
    upper = robot_model.upperPositionLimit[7:]
    lower = np.where(np.isfinite(lower) & (lower > -10), lower, -np.pi)
    upper = np.where(np.isfinite(upper) & (upper < 10), upper, np.pi)
    return np.random.default_rng(seed).uniform(lower, upper, (count, n))


def test_kernel_distances_equal_the_numpy_statement(proxy):
    theta = states(proxy, 3000, 1)
    fast, ref = proxy.distances(theta), reference_distances(proxy, theta)
    assert fast.shape == ref.shape == (3000, proxy.n_pairs)
    assert (ref < 0).any() and (ref > 0.05).any()  # touching and far pairs both covered
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("threshold", [0.0, 0.02, 0.3, 2.0])
def test_shortfall_skips_only_pairs_that_keep_the_threshold(proxy, threshold):
    # at 2 m nearly every check is active, at 0 almost none: a skip that is not a true lower
    # bound of the proxy distance would change the shortfall of some pair here
    theta = states(proxy, 40 * 32, 2).reshape(40, 32, -1)
    thresholds = np.full(proxy.n_pairs, threshold)
    thresholds[::3] *= 0.5  # per-pair thresholds (a pair that starts closer keeps less)
    ref = reference_shortfall(proxy, theta, thresholds)
    fast = proxy.shortfall(theta, thresholds)
    assert fast.shape == (40, proxy.n_pairs)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)
    if threshold >= 0.3:
        assert (ref > 0).any()


def test_empty_batches_and_non_finite_states(proxy):
    n = proxy.model.nq - 7
    assert proxy.distances(np.zeros((0, n))).shape == (0, proxy.n_pairs)
    assert proxy.shortfall(np.zeros((0, 32, n)), np.zeros(proxy.n_pairs)).shape == \
        (0, proxy.n_pairs)
    np.testing.assert_array_equal(proxy.shortfall(np.zeros((2, 0, n)), np.zeros(proxy.n_pairs)),
                                  0.0)
    np.testing.assert_array_equal(
        reference_shortfall(proxy, np.zeros((2, 0, n)), np.zeros(proxy.n_pairs)), 0.0)
    theta = states(proxy, 3, 4)
    theta[1, 0], theta[2, -1] = np.nan, np.inf
    d = proxy.distances(theta)
    assert np.all(np.isfinite(d[0])) and np.all(np.isnan(d[1:]))  # never "clear"


def test_capsule_ends_are_placed_as_pinocchio_places_their_joints(proxy):
    # the numpy statement and the kernel share one forward kinematics; Pinocchio checks it here
    theta = states(proxy, 40, 3)
    ends = proxy.capsule_ends(theta)  # (3, C, 2, B)
    data = proxy.model.createData()
    for b in range(len(theta)):
        pin.forwardKinematics(proxy.model, data, np.r_[0, 0, 0, 0, 0, 0, 1, theta[b]])
        for c, j in enumerate(proxy.joint):
            for e in range(2):
                placed = data.oMi[int(j)].act(proxy.ends[c, e])
                np.testing.assert_allclose(ends[:, c, e, b], placed, rtol=0, atol=1e-12)
    assert np.ptp(ends, axis=-1).max() > 0.1  # the states move the capsules
