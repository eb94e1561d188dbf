"""The branch-wise starts of exact reach (planner.solve.branches)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner.api import load_problem
from planner.solve.branches import (
    BranchSearch,
    branch_classes,
    branch_key,
    branch_stage,
    class_starts,
)
from planner.solve.refine import Refinement


@pytest.fixture(scope="module")
def problem():
    return load_problem()


def test_branch_key_counts_quarter_turns_and_the_shoulder_sign():
    theta = np.array([0.1, -0.2, 1.6, -3.1, 2.0, 0.5])
    assert branch_key(theta) == (0, -1, 1, -2)
    assert branch_key(np.array([-1.7, 0.3, -0.7, 0.7, 0.0, 0.0])) == (-1, 1, 0, 0)
    assert branch_key(np.array([0.9, 0.2])) == (1, 1)


def test_branch_classes_are_on_the_target_by_pinocchio_and_share_their_class(problem):
    classes = branch_classes(problem, 24, np.random.default_rng(3))
    assert len(classes) >= 2  # a 6-DoF arm reaches a point in several configurations
    robot, task = problem.robot, problem.task
    model, data = robot.model, robot.model.createData()
    frame = model.getFrameId(robot.ee_frame)
    lower, upper = problem.final_joint_bounds
    for key, members in classes.items():
        for theta in members:
            assert branch_key(theta) == key
            assert np.all(theta >= lower - 1e-12) and np.all(theta <= upper + 1e-12)
            q = robot.configuration(task.base_position, task.base_quaternion_wxyz, theta)
            pin.framesForwardKinematics(model, data, q)
            assert np.linalg.norm(data.oMf[frame].translation - task.target_position) < 1e-7


def test_class_starts_are_ranked_and_are_the_plans_they_claim(problem):
    classes = branch_classes(problem, 24, np.random.default_rng(3))
    shape = problem.trajectory.neutral_shape()
    starts = class_starts(problem, classes, shape)
    assert starts and len({key for _, key, _ in starts}) == len(starts)
    fs = [f for f, _, _ in starts]
    assert fs == sorted(fs)
    f, _, theta = starts[0]
    ev = problem.evaluate_path(shape[None], theta[None])  # Theta_d itself, no reach iteration
    assert float(ev.fitness[0]) == pytest.approx(f, rel=1e-6)
    assert float(ev.reach_miss[0]) <= 1e-6


def test_branch_stage_keeps_a_plan_no_branch_beats_and_counts_the_classes(problem):
    classes = branch_classes(problem)
    shape = problem.trajectory.neutral_shape()
    best_f, _, theta = class_starts(problem, classes, shape)[0]
    given = Refinement(shape, theta, best_f, 0.0, 5, "swarm", best_f)
    kept, record = branch_stage(problem, given, starts=2)
    assert isinstance(record, BranchSearch)
    assert record.classes == len(class_starts(problem, classes, shape)) >= 2
    assert record.started == 0 and not record.improved  # the best class: no start beats it
    assert kept is given or (kept.fitness == given.fitness and kept.evaluations == 5)
    assert record.as_dict()["kept"] == list(branch_key(theta))


def test_branch_stage_moves_a_plan_to_a_better_branch(problem):
    classes = branch_classes(problem)
    shape = problem.trajectory.neutral_shape()
    starts = class_starts(problem, classes, shape)
    worst_f, _, theta = starts[-1]
    given = Refinement(shape, theta, worst_f, 0.0, 5, "swarm", worst_f)
    kept, record = branch_stage(problem, given, starts=1)
    assert record.started == 1 and record.improved and kept.start == "branch"
    assert kept.fitness < starts[0][0] <= worst_f  # SLSQP went below its start's F
    ev = problem.evaluate_path(kept.shape[None], kept.theta_final[None])
    assert float(ev.fitness[0]) == pytest.approx(kept.fitness, rel=1e-9)
    assert float(ev.reach_miss[0]) <= problem.reach_tolerance
    assert kept.evaluations > given.evaluations
