"""Saved plans are collision-free and within the limits along the whole motion, checked here
independently: the trajectory family re-evaluated at 2001 times (planner.export.resample, not the
saved samples) and coal distances through Pinocchio (planner.collision), not the swarm's proxy."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
from planner.collision import build_collision_model
from planner.export import resample
from planner.solve import main

#: 2001 samples over the paper's 8 s.
RATE = 250.0


def _plan(tmp_path, *args):
    out = tmp_path / "out"
    assert main([*args, "--workers", "2", "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "result.json").read_text())


@pytest.mark.parametrize("arm, generations", [(None, None), ("ur5", "2"), ("panda", "2")])
def test_saved_plan_is_collision_free_and_within_limits(tmp_path, arm, generations):
    args = ([] if arm is None else ["--robot", arm]) + (
        [] if generations is None else ["--generations", generations])
    doc = _plan(tmp_path, *args)
    robot = planner.load_problem(robot=arm).robot
    dense = resample(doc, RATE, robot)
    assert dense.t.size >= 2001
    check = build_collision_model(robot).check(dense.positions)
    worst = int(np.argmin(check.min_distance))
    assert check.min_distance[worst] > 0.0, (check.pair_names[worst], dense.t[worst])
    assert doc["collision_free"] is True
    assert doc["collision"]["min_distance"] == pytest.approx(check.min_distance[worst],
                                                             abs=2e-3)
    # per-joint limits (the panda's own URDF rates) hold at every dense sample
    assert np.all(np.abs(dense.velocities) <= np.asarray(doc["rate_limit"]) + 1e-9)
    assert np.all(np.abs(dense.accelerations) <= np.asarray(doc["acceleration_limit"]) + 1e-9)
    if arm == "panda":
        np.testing.assert_allclose(doc["rate_limit"], robot.velocity_limit)
