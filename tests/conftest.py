"""Shared fixtures: the paper's robot, the paper's task, seeded generators."""

from pathlib import Path

import numpy as np
import plugins  # noqa: F401 (registers the toy trajectory family and optimizer)
import pytest

from planner.config.assemble import build_problem
from planner.model.robot import load_robot
from planner.problem.task import Task

ROOT = Path(__file__).resolve().parent.parent
PAPER_URDF = ROOT / "robots" / "paper_6dof.urdf"
#: (6.3)-(6.4) of the paper.
PAPER_BASE_POSITION = [0.0, -0.3333, -3.0966]
PAPER_TARGET = [0.6981, 1.1462, 0.1714]


@pytest.fixture(scope="session")
def paper_robot():
    return load_robot(PAPER_URDF)


@pytest.fixture(scope="session")
def paper_task():
    return Task(PAPER_BASE_POSITION, [1.0, 0.0, 0.0, 0.0], np.zeros(6),
                target_position=PAPER_TARGET)


@pytest.fixture(scope="session")
def paper_problem(paper_robot, paper_task):
    """The paper's case with exact reach (the default): Theta_d is planned with the path."""
    return build_problem(paper_robot, paper_task)


@pytest.fixture(scope="session")
def paper_reach_problem(paper_robot):
    """The paper's case as section 6 plans it: Theta_d fixed by IK at the initial base."""
    task = Task(PAPER_BASE_POSITION, [1.0, 0.0, 0.0, 0.0], np.zeros(6),
                target_position=PAPER_TARGET, reach="paper")
    return build_problem(paper_robot, task)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
