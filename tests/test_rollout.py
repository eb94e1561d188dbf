"""The momentum-conserving rollout: conservation laws, an independent ODE solver, its order."""

import numpy as np
import pinocchio as pin
import pytest

from planner.config.assemble import build_problem
from planner.core.lie import (
    exp_se3,
    quaternion_wxyz_to_rotation,
    rotation_to_quaternion_wxyz,
    twist_bracket,
)
from planner.dynamics.reference import reference_final_pose, rollout_stepwise
from planner.dynamics.rollout import Discretization, rollout
from planner.model.coupling import base_twists
from planner.model.mount import mount_arm
from planner.model.robot import load_robot
from planner.paths.paper import PaperFamily
from planner.problem.task import Task


def attitude_error(rot_a, rot_b):
    return np.linalg.norm(pin.log3(rot_a.T @ rot_b))


@pytest.fixture(scope="module")
def samples(paper_problem):
    """Coefficient vectors across the default search box, corners included."""
    rng = np.random.default_rng(7)
    b = paper_problem.search_bound
    return np.vstack([rng.uniform(-b, b, (2, 12)), b * np.sign(rng.normal(size=(1, 12)))])


@pytest.fixture(scope="module")
def references(paper_robot, paper_problem, samples):
    return [reference_final_pose(paper_robot, paper_problem.trajectory, x,
                                 paper_problem.initial_rotation,
                                 paper_problem.task.base_position) for x in samples]


def test_default_discretization_matches_dop853(paper_robot, paper_problem, samples, references):
    motion = rollout(paper_robot, paper_problem.trajectory, samples,
                     paper_problem.initial_rotation, paper_problem.task.base_position)
    for i, (rot, pos) in enumerate(references):
        assert attitude_error(motion.final_rotation[i], rot) <= 1e-8
        assert np.linalg.norm(motion.final_position[i] - pos) <= 1e-8


@pytest.mark.parametrize("order", [4, 6])
def test_observed_convergence_order(paper_robot, paper_problem, samples, references, order):
    x, (rot, _) = samples[0], references[0]
    steps = np.array([24, 48]) if order == 4 else np.array([16, 32])
    errors = [attitude_error(rollout(paper_robot, paper_problem.trajectory, x,
                                     paper_problem.initial_rotation,
                                     discretization=Discretization(int(k), order)
                                     ).final_rotation[0], rot) for k in steps]
    observed = np.log(errors[0] / errors[1]) / np.log(steps[1] / steps[0])
    print(f"Magnus-{order}: errors {errors} at steps {steps}; observed order {observed:.2f}")
    assert abs(observed - order) < 0.6


def test_momentum_stays_zero_and_com_does_not_move(paper_robot, paper_problem, samples):
    robot, traj = paper_robot, paper_problem.trajectory
    data = robot.model.createData()
    for x in samples:  # uniform draws and a corner of the search box
        motion = rollout(robot, traj, x, paper_problem.initial_rotation,
                         paper_problem.task.base_position, record=True)
        theta, theta_dot = (a[0] for a in traj.evaluate(x, motion.times, derivatives=1))
        quat = rotation_to_quaternion_wxyz(motion.rotation[0])
        xi = base_twists(robot, theta, theta_dot)
        com0 = None
        for k in range(motion.times.size):
            q = robot.configuration(motion.position[0, k], quat[k], theta[k])
            v = np.concatenate([xi[k], theta_dot[k]])
            h = pin.computeCentroidalMomentum(robot.model, data, q, v)
            assert np.linalg.norm(h.vector) < 1e-10
            com = pin.centerOfMass(robot.model, data, q)
            com0 = com.copy() if com0 is None else com0
            assert np.linalg.norm(com - com0) <= 1e-9


def test_same_path_in_double_time_ends_in_the_same_pose(paper_robot, paper_problem, samples):
    traj = paper_problem.trajectory
    slow = PaperFamily(traj.theta_initial, traj.theta_final, traj.lower, traj.upper,
                           2 * traj.duration)
    fast_motion = rollout(paper_robot, traj, samples)
    slow_motion = rollout(paper_robot, slow, samples)
    np.testing.assert_allclose(slow_motion.final_rotation, fast_motion.final_rotation,
                               atol=1e-13)
    np.testing.assert_allclose(slow_motion.final_position, fast_motion.final_position,
                               atol=1e-13)


def test_stepwise_loop_with_pin_integrate_agrees(paper_robot, paper_problem, samples, references):
    """The plain per-step loop (exponential midpoint, pin.integrate) converges to the same pose."""
    x, (rot, pos) = samples[0], references[0]
    q0 = paper_robot.configuration(paper_problem.task.base_position, [1, 0, 0, 0],
                                   paper_problem.trajectory.theta_initial)
    errors = []
    for steps in (200, 400):
        q = rollout_stepwise(paper_robot, paper_problem.trajectory, x, q0, steps)[-1]
        errors.append(attitude_error(pin.Quaternion(q[3:7]).toRotationMatrix(), rot))
        np.testing.assert_allclose(q[:3], pos, atol=1e-5)
    assert errors[1] < 1e-6
    assert 1.6 < np.log2(errors[0] / errors[1]) < 2.4     # order 2


def test_batch_rows_are_independent(paper_robot, paper_problem, samples):
    """A row's result does not depend on the batch it is in (worker-count independence)."""
    traj = paper_problem.trajectory
    together = rollout(paper_robot, traj, samples)
    for i, x in enumerate(samples):
        alone = rollout(paper_robot, traj, x)
        assert np.array_equal(alone.final_rotation[0], together.final_rotation[i])
        assert np.array_equal(alone.final_position[0], together.final_position[i])


def test_rotation_stays_orthonormal(paper_robot, paper_problem, samples):
    motion = rollout(paper_robot, paper_problem.trajectory, samples, record=True)
    rot = motion.rotation.reshape(-1, 3, 3)
    np.testing.assert_allclose(rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3),
                               rot.shape), atol=1e-13)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_mounted_arms_roll_out_and_conserve_momentum(tmp_path, name):
    robot = load_robot(mount_arm(name, tmp_path))
    mid = 0.5 * (robot.lower + robot.upper)
    span = 0.25 * (robot.upper - robot.lower)
    task = Task([0, 0, 0], [1, 0, 0, 0], mid, target_joints=mid + 0.5 * span)
    problem = build_problem(robot, task)
    x = np.random.default_rng(3).uniform(-2, 2, (2, problem.dimension))
    motion = rollout(robot, problem.trajectory, x, record=True)
    theta, theta_dot = (a[1] for a in problem.trajectory.evaluate(x, motion.times, 1))
    quat = rotation_to_quaternion_wxyz(motion.rotation[1])
    xi = base_twists(robot, theta, theta_dot)
    data = robot.model.createData()
    coms = []
    for k in range(motion.times.size):
        q = robot.configuration(motion.position[1, k], quat[k], theta[k])
        h = pin.computeCentroidalMomentum(robot.model, data, q,
                                          np.concatenate([xi[k], theta_dot[k]]))
        assert np.linalg.norm(h.vector) < 1e-10
        coms.append(pin.centerOfMass(robot.model, data, q).copy())
    assert np.ptp(np.array(coms), axis=0).max() < 1e-9
    assert attitude_error(motion.final_rotation[1], np.eye(3)) > 1e-4   # the base did move


def test_lie_helpers_match_pinocchio(rng):
    xi = rng.normal(size=(20, 6)) * np.array([1, 1, 1, 2, 2, 2])
    xi[:3, 3:] *= 1e-6            # the small-angle branch
    rot, pos = exp_se3(xi)
    for k in range(len(xi)):
        ref = pin.exp6(pin.Motion(xi[k]))
        np.testing.assert_allclose(rot[k], ref.rotation, atol=1e-14)
        np.testing.assert_allclose(pos[k], ref.translation, atol=1e-14)
        quat = rotation_to_quaternion_wxyz(rot[k])
        q_pin = pin.Quaternion(ref.rotation)
        np.testing.assert_allclose(abs(quat @ [q_pin.w, q_pin.x, q_pin.y, q_pin.z]), 1.0,
                                   atol=1e-14)
        np.testing.assert_allclose(quaternion_wxyz_to_rotation(quat), rot[k], atol=1e-14)
    a, b = xi[5], xi[6]
    ref = pin.Motion(a).cross(pin.Motion(b)).vector
    np.testing.assert_allclose(twist_bracket(a, b), ref, atol=1e-14)
