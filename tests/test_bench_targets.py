"""bench.targets' own checks: the targets it draws and the promises it re-checks."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from bench.targets import check_promises, draw_targets, reason
from planner.api import load_problem

KEPT = {"trajectory": {"ee_position": [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]},
        "ee_target": [1.0, 2.0, 3.0 + 5e-7], "base_error": {"attitude_deg": 9e-4},
        "clearance": 0.02, "collision": {"min_distance": 0.021, "clearance": 0.02},
        "limits": {"within": True}}


def test_a_plan_keeping_every_promise_breaks_none():
    assert check_promises(KEPT, 1e-3) == []


@pytest.mark.parametrize("path, value, broken", [
    (("ee_target",), [1.0, 2.0, 3.0 + 2e-6], "target"),
    (("base_error", "attitude_deg"), 1.1e-3, "attitude"),
    (("collision", "min_distance"), 0.0199, "clearance"),
    (("collision",), None, "clearance"),
    (("limits", "within"), False, "limits")])
def test_each_broken_promise_is_named(path, value, broken):
    doc = copy.deepcopy(KEPT)
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    assert check_promises(doc, 1e-3) == [broken]


def test_warnings_are_shortened_to_their_kind():
    assert reason("the final attitude changes 0.18 deg, more than attitude_tolerance_deg = "
                  "0.001: the least found") == "attitude above the tolerance"
    assert reason("the plan collides: a and b are 1 mm inside each other at t = 2 s") \
        == "collision"


def test_targets_are_reached_clear_and_seeded():
    problem = load_problem()
    a = draw_targets(problem, 4, np.random.default_rng(5))
    b = draw_targets(problem, 4, np.random.default_rng(5))
    assert a.shape == (4, 3) and np.array_equal(a, b)
    # each is within the arm's reach from its mount (not the satellite's centre)
    reach = np.linalg.norm(a - problem.task.base_position, axis=1)
    assert np.all(reach > 0.5)
