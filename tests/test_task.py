"""Task validation and the inverse kinematics for theta_d."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_BASE_POSITION, PAPER_TARGET

from planner.config.assemble import build_problem
from planner.core.errors import TaskError, UnreachableTargetError
from planner.model.ik import solve_ik
from planner.model.momentum import base_offset
from planner.problem.task import Task


def test_ik_reaches_the_paper_target(paper_robot, paper_problem):
    theta_d = paper_problem.trajectory.theta_final
    q = paper_robot.configuration(PAPER_BASE_POSITION, [1, 0, 0, 0], theta_d)
    assert np.linalg.norm(paper_robot.ee_position(q) - PAPER_TARGET) <= 1e-9
    assert paper_problem.ik.residual <= 1e-9


def test_ik_reaches_random_reachable_targets(paper_robot):
    rng = np.random.default_rng(4)
    for _ in range(5):
        theta = rng.uniform(-1.5, 1.5, 6)
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        pos = rng.normal(size=3)
        target = paper_robot.ee_position(paper_robot.configuration(pos, quat, theta))
        sol = solve_ik(paper_robot, target, pos, quat, np.zeros(6))
        reached = paper_robot.ee_position(paper_robot.configuration(pos, quat, sol.joints))
        assert np.linalg.norm(reached - target) <= 1e-9


def test_unreachable_target_says_how_far(paper_robot):
    task = Task(PAPER_BASE_POSITION, [1, 0, 0, 0], np.zeros(6), target_position=[6, 0, 0])
    with pytest.raises(UnreachableTargetError, match=r"out of reach.* m away") as err:
        build_problem(paper_robot, task)
    assert err.value.distance > 1.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(base_quaternion_wxyz=[1, 1, 0, 0]), "unit quaternion"),
    (dict(base_quaternion_wxyz=[0, 0, 0, 0]), "unit quaternion"),
    (dict(duration=0), "duration"),
    (dict(duration=-2.0), "duration"),
    (dict(base_position=[0, 0]), "3 values"),
    (dict(base_position=[0, np.nan, 0]), "finite"),
    (dict(target_joints=np.zeros(6)), "exactly one"),
])
def test_invalid_tasks(kwargs, match):
    args = dict(base_position=PAPER_BASE_POSITION, base_quaternion_wxyz=[1, 0, 0, 0],
                joint_initial=np.zeros(6), target_position=PAPER_TARGET)
    args.update(kwargs)
    with pytest.raises(TaskError, match=match):
        Task(**args)


def test_joint_initial_checked_against_robot(paper_robot):
    for joints, match in ((np.zeros(5), "5 values but the robot has 6"),
                          (np.full(6, 4.0), "outside the URDF limits")):
        task = Task(PAPER_BASE_POSITION, [1, 0, 0, 0], joints, target_position=PAPER_TARGET)
        with pytest.raises(TaskError, match=match):
            task.check_robot(paper_robot)


# --- theta_d with the smallest base offset (target_ik = "min_base_offset") ------------------


@pytest.fixture(scope="module")
def offset_problem(paper_robot, paper_task):
    task = dataclasses.replace(paper_task, target_ik="min_base_offset", reach="paper")
    return build_problem(paper_robot, task)


def test_min_base_offset_reaches_the_target_with_a_smaller_offset(
        paper_robot, paper_problem, offset_problem):
    theta_d = offset_problem.trajectory.theta_final
    q = paper_robot.configuration(PAPER_BASE_POSITION, [1, 0, 0, 0], theta_d)
    assert np.linalg.norm(paper_robot.ee_position(q) - PAPER_TARGET) <= 1e-9
    nearest = base_offset(paper_robot, paper_problem.task, paper_problem.trajectory.theta_final)
    smallest = base_offset(paper_robot, offset_problem.task, theta_d)
    # docs/paper-notes.md: 38.8 mm for the paper's nearest solution, 21.6 mm at best
    assert nearest == pytest.approx(0.03885, abs=1e-5)
    assert smallest == pytest.approx(0.02158, abs=1e-5)


def test_min_base_offset_is_a_constrained_minimum(paper_robot, offset_problem):
    """KKT: the gradient of |c - c_0|^2 has no component along the IK's null space (checked
    with finite differences of the CoM, independently of the solver's analytic Jacobians)."""
    task, theta = offset_problem.task, offset_problem.trajectory.theta_final
    inside = (theta > paper_robot.lower + 1e-3) & (theta < paper_robot.upper - 1e-3)
    assert inside.all()

    def offset2(t):
        return base_offset(paper_robot, task, t) ** 2

    def ee(t):
        q = paper_robot.configuration(PAPER_BASE_POSITION, [1, 0, 0, 0], t)
        return paper_robot.ee_position(q)

    h = 1e-6
    eye = np.eye(6)
    grad = np.array([(offset2(theta + h * e) - offset2(theta - h * e)) / (2 * h) for e in eye])
    jac = np.array([(ee(theta + h * e) - ee(theta - h * e)) / (2 * h) for e in eye]).T
    null = np.eye(6) - np.linalg.pinv(jac) @ jac
    assert np.linalg.norm(null @ grad) < 1e-6 * np.linalg.norm(grad)
    # and it is a minimum along the null space, not a saddle: moving along the self-motion
    # manifold (projected steps, pulled back onto the target) never lowers the offset
    rng = np.random.default_rng(2)
    for _ in range(5):
        step = null @ rng.normal(size=6)
        moved = solve_ik(paper_robot, PAPER_TARGET, PAPER_BASE_POSITION, [1, 0, 0, 0],
                         theta + 0.05 * step / np.linalg.norm(step), restarts=0).joints
        assert offset2(moved) >= offset2(theta) - 1e-12


@pytest.mark.parametrize("desired", ["initial", "moved"])
def test_base_offset_is_the_base_error_left_at_the_exact_attitude(paper_robot, offset_problem,
                                                                   desired):
    """Momentum conservation: the system CoM stays put, so after any path ending at theta_d the
    base is off its desired position by dp = (R_d - R_f) c_b(theta_d) - e, where |e| is the
    offset and c_b the system CoM in the base frame. Checked on rollouts of random paths, with
    the desired base pose equal to the initial one and moved (2 cm, 5 deg about z)."""
    problem = offset_problem
    if desired == "moved":
        angle = np.deg2rad(5.0)
        task = dataclasses.replace(
            problem.task, desired_base_position=problem.task.base_position + [0.02, 0, 0],
            desired_base_quaternion_wxyz=[np.cos(angle / 2), 0, 0, np.sin(angle / 2)])
        problem = build_problem(paper_robot, task)
    task = problem.task
    x = np.random.default_rng(5).uniform(problem.box_lower, problem.box_upper,
                                         (6, problem.dimension))
    ev = problem.evaluate(x)
    offset = base_offset(paper_robot, task, problem.trajectory.theta_final)
    q = paper_robot.configuration(np.zeros(3), [1, 0, 0, 0], problem.trajectory.theta_final)
    c_b = pin.centerOfMass(paper_robot.model, paper_robot.model.createData(), q)
    desired = pin.Quaternion(*task.desired_base_quaternion_wxyz).toRotationMatrix()
    # the end effector is on the target with the base at the desired pose
    q_d = paper_robot.configuration(task.desired_base_position,
                                    task.desired_base_quaternion_wxyz,
                                    problem.trajectory.theta_final)
    assert np.linalg.norm(paper_robot.ee_position(q_d) - PAPER_TARGET) < 1e-9
    errors = []
    for rot, dp in zip(ev.base_rotation, ev.position_error):
        e = dp - (desired - rot) @ c_b
        assert np.linalg.norm(e) == pytest.approx(offset, abs=1e-9)
        errors.append(np.linalg.norm(dp))
    assert np.ptp(errors) > 1e-3  # the paths differ; the offset does not


def test_min_base_offset_is_deterministic(paper_robot, offset_problem):
    again = build_problem(paper_robot, offset_problem.task)
    np.testing.assert_array_equal(again.trajectory.theta_final,
                                  offset_problem.trajectory.theta_final)


@pytest.mark.parametrize("kwargs, match", [
    (dict(target_ik="closest"), "target_ik must be one of nearest, min_base_offset"),
    (dict(target_ik="min_base_offset", target_position=None, target_joints=np.zeros(6)),
     "with target_joints theta_d is given"),
])
def test_invalid_target_ik(kwargs, match):
    args = dict(base_position=PAPER_BASE_POSITION, base_quaternion_wxyz=[1, 0, 0, 0],
                joint_initial=np.zeros(6), target_position=PAPER_TARGET)
    args.update(kwargs)
    with pytest.raises(TaskError, match=match):
        Task(**args)


@pytest.mark.parametrize("clearance", [10.0, 1.0 + 1e-9, 20, -1e-3, float("nan"), True])
def test_an_implausible_clearance_is_refused(paper_task, clearance):
    with pytest.raises(TaskError, match="clearance must"):
        dataclasses.replace(paper_task, clearance=clearance)


def test_the_clearance_range_is_inclusive(paper_task):
    assert dataclasses.replace(paper_task, clearance=1).clearance == 1.0
    assert dataclasses.replace(paper_task, clearance=0).clearance == 0.0
