"""The fused rollout (planner.dynamics.rollout_kernel) against its numpy statement, step by step."""

import numpy as np
import pytest
from conftest import PAPER_URDF

from planner.core.lie import exp_se3_components
from planner.dynamics.grouped import trajectory_twists
from planner.dynamics.rollout import Discretization, magnus_components, rollout
from planner.model.robot import load_robot
from planner.paths.paper import PaperFamily


def numpy_rollout(robot, family, x, rotation, position, disc):
    """Twists of all nodes, Magnus exponents of all steps, their exponentials, composed."""
    times = disc.node_times(family.duration)
    theta, theta_dot = family.evaluate_by_joint(x, times, derivatives=1)
    xi = trajectory_twists(robot, theta.transpose(0, 2, 1), theta_dot.transpose(0, 2, 1))
    m = disc.nodes_per_step
    xi = xi.reshape(6, x.shape[0], disc.steps, m)
    nodes = [xi[..., j] for j in range(m)]
    d_rot, d_pos = exp_se3_components(magnus_components(nodes, family.duration / disc.steps,
                                                        disc.order))
    rot = np.broadcast_to(rotation, (x.shape[0], 3, 3)).copy()
    pos = np.broadcast_to(position, (x.shape[0], 3)).copy()
    out_rot, out_pos = [rot.copy()], [pos.copy()]
    for k in range(disc.steps):
        pos = pos + np.einsum("pij,jp->pi", rot, d_pos[:, :, k])
        rot = np.einsum("pij,jkp->pik", rot, d_rot[:, :, :, k])
        out_rot.append(rot)
        out_pos.append(pos)
    return np.stack(out_rot, axis=1), np.stack(out_pos, axis=1)


@pytest.mark.parametrize("disc", [Discretization(28, 6), Discretization(7, 6),
                                  Discretization(9, 4)])
def test_fused_rollout_equals_the_numpy_statement(paper_problem, rng, disc):
    p = paper_problem
    x = rng.uniform(-5, 5, (13, p.shape_dimension))  # 7 steps: 21 nodes padded to 24
    rot0 = p.initial_rotation
    fast = rollout(p.robot, p.trajectory, x, rot0, p.task.base_position, disc, record=True)
    ref_rot, ref_pos = numpy_rollout(p.robot, p.trajectory, x, rot0, p.task.base_position,
                                     disc)
    assert fast.rotation.shape == ref_rot.shape == (13, disc.steps + 1, 3, 3)
    np.testing.assert_allclose(fast.rotation, ref_rot, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.position, ref_pos, rtol=0, atol=1e-12)
    final = rollout(p.robot, p.trajectory, x, rot0, p.task.base_position, disc)
    np.testing.assert_array_equal(final.final_rotation, fast.final_rotation)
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
