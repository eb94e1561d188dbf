"""The fused rollout (planner.dynamics.rollout_kernel) against its numpy twin, step by step."""

import numpy as np
import pytest
from conftest import PAPER_URDF

from planner.dynamics.rollout import Discretization, reference_rollout, rollout
from planner.model.robot import load_robot
from planner.paths.paper import PaperFamily


@pytest.mark.parametrize("disc", [Discretization(28, 6), Discretization(7, 6),
                                  Discretization(9, 4)])
def test_fused_rollout_equals_the_numpy_statement(paper_problem, rng, disc):
    p = paper_problem
    x = rng.uniform(-5, 5, (13, p.shape_dimension))  # 7 steps: 21 nodes padded to 24
    rot0 = p.initial_rotation
    fast = rollout(p.robot, p.trajectory, x, rot0, p.task.base_position, disc, record=True)
    ref = reference_rollout(p.robot, p.trajectory, x, rot0, p.task.base_position, disc,
                            record=True)
    ref_rot, ref_pos = ref.rotation, ref.position
    assert fast.rotation.shape == ref_rot.shape == (13, disc.steps + 1, 3, 3)
    np.testing.assert_allclose(fast.rotation, ref_rot, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.position, ref_pos, rtol=0, atol=1e-12)
    final = rollout(p.robot, p.trajectory, x, rot0, p.task.base_position, disc)
    np.testing.assert_array_equal(final.final_rotation, fast.final_rotation)
    ref_final = reference_rollout(p.robot, p.trajectory, x, rot0, p.task.base_position, disc)
    assert ref_final.rotation.shape == final.rotation.shape == (13, 1, 3, 3)
    np.testing.assert_allclose(final.final_position, ref_final.final_position, rtol=0,
                               atol=1e-12)
    assert np.abs(ref_rot[:, -1] - ref_rot[:, 0]).max() > 1e-3  # the base does turn


def test_a_model_changed_in_place_is_regrouped(rng):
    # the engine caches a model of several robot copies; changing the robot's own model in
    # place (a heavier link 3) must change the rollout exactly as a freshly loaded one would
    robot = load_robot(PAPER_URDF)
    family = PaperFamily(theta_initial=np.zeros(6), theta_final=np.full(6, 0.5),
                         lower=robot.lower, upper=robot.upper, duration=8.0)
    x = rng.uniform(-2, 2, (3, 12))
    before = rollout(robot, family, x).final_rotation
    robot.model.inertias[4].mass *= 3.0
    after = rollout(robot, family, x).final_rotation
    heavier = load_robot(PAPER_URDF)
    heavier.model.inertias[4].mass *= 3.0
    np.testing.assert_array_equal(after, rollout(heavier, family, x).final_rotation)
    assert np.abs(after - before).max() > 1e-4
