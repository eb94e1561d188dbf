"""The default plans, at their full budget, are collision-free and within the limits along the
whole saved motion, checked here independently: the trajectory family re-evaluated at 2001
times (planner.export.formats.resample, not the saved samples) and coal distances through Pinocchio
(planner.collision.geometry), not the swarm's proxy nor the planner's own check.

One plan per case, shared by the tests of that case (module-scoped): the default plan (the
paper's case, configs/default.toml), the paper's method at t_f = 4 s (where the acceleration limit
is active), ``--robot ur5`` and ``--robot panda`` with their default configs, and the paper's case
with the B-spline family (configs/paper_bspline.toml); the default 40 generations, the refine and,
for the default plans, the attitude stage (measured: about 11-60 s per plan on the 2-core machine,
depending on its load; docs/collision.md).

The default plans (no flags, ``--robot ur5``, ``--robot panda``) restore the base: the final
attitude is recomputed from the saved joint path by an independent integrator (scipy's DOP853 on
Pinocchio's centroidal map, :func:`planner.dynamics.reference.reference_final_pose`), the end
effector at that final state, and the limits by finite differences of the saved joints.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from planner.cli.solve import main
from planner.collision.clearance import KEPT_TOLERANCE
from planner.collision.geometry import build_collision_model
from planner.config.files import PAPER_CONFIG, load_settings
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.dynamics.reference import reference_final_pose
from planner.export.formats import resample, trajectory_from_result
from planner.model.robot import load_robot

pytestmark = pytest.mark.slow  # full-budget plans of every shipped case

#: Dense samples over each plan's motion.
SAMPLES = 2001
#: Relative tolerance of the limit checks (planner.problem.limits.LIMIT_TOLERANCE).
TOLERANCE = 1e-9
#: configs/paper_bspline.toml: the paper's case with the B-spline family.
PAPER_BSPLINE = Path(__file__).resolve().parents[1] / "configs" / "paper_bspline.toml"
CASES = {"default": [], "paper-4s": ["duration = 4.0"], "ur5": ["--robot", "ur5"],
         "panda": ["--robot", "panda"], "paper-bspline": ["--config", str(PAPER_BSPLINE)]}
#: The exit code of each case (3: written, flagged).
EXIT = {"default": 0, "paper-4s": 0, "ur5": 0, "panda": 0, "paper-bspline": 0}


@pytest.fixture(scope="module", params=list(CASES))
def plan(request, tmp_path_factory):
    """(case, result.json, robot, dense samples, collision model) of one default plan."""
    folder = tmp_path_factory.mktemp(request.param)
    args = list(CASES[request.param])
    if args and "=" in args[0]:
        config = folder / "c.toml"
        config.write_text("[task]\n" + "\n".join(args) + "\n")
        args = ["--config", str(config)]
    out = folder / "out"
    code = main([*args, "--workers", "2", "--out", str(out), "--quiet"])
    doc = json.loads((out / "result.json").read_text())
    # exit 0 (a flagged case would be flagged by the clearance alone; the UR5 keeps it from
    # its configs/ur5.toml start, docs/collision.md)
    assert code == EXIT[request.param], doc["warnings"]
    assert doc["clearance_kept"] is (code == 0)
    assert all(w.startswith("clearance ") for w in doc["warnings"])
    robot = load_robot(doc["robot"], srdf=load_settings(robot=doc["robot"]).srdf)
    dense = resample(doc, (SAMPLES - 1) / doc["duration"], robot)
    assert dense.t.size >= SAMPLES
    return request.param, doc, robot, dense, build_collision_model(robot)


def satellite_pairs(collision) -> np.ndarray:
    """Which checked pairs involve the satellite body (objects on the free-flyer joint)."""
    objects = collision.geometry.geometryObjects
    root = collision.robot.model.getJointId("root_joint")
    return np.array([root in (objects[i].parentJoint, objects[j].parentJoint)
                     for i, j in collision.pairs])


def test_the_full_budget_was_planned(plan):
    case, doc, *_ = plan
    assert doc["generations"] == 40 and doc["refine"] is not None
    # the UR5's own t_f (configs/ur5.toml: at 8 s its limits leave the attitude at 0.18 deg)
    assert doc["duration"] == {"paper-4s": 4.0, "ur5": 16.0}.get(case, 8.0)
    flags = [] if EXIT[case] == 0 else [w for w in doc["warnings"] if w.startswith("clearance ")]
    assert doc["warnings"] == flags and doc["reached"] is True


def test_no_arm_point_inside_the_satellite_and_no_self_collision(plan):
    case, doc, robot, dense, collision = plan
    distances = collision.distances(dense.positions)  # (T, K), coal, signed
    on_satellite = satellite_pairs(collision)
    assert on_satellite.any() and (~on_satellite).any()
    for name, pairs in (("satellite", on_satellite), ("self", ~on_satellite)):
        d = distances[:, pairs]
        t, k = np.unravel_index(np.argmin(d), d.shape)
        where = np.asarray(collision.pair_names, dtype=object)[pairs][k]
        assert d[t, k] > 0.0, (name, where, dense.t[t])
    assert doc["collision_free"] is True
    # the plan's own check (2001 samples) finds the closest approach this one does
    assert doc["collision"]["min_distance"] == pytest.approx(distances.min(), abs=2e-3)


def test_every_pair_keeps_the_clearance_or_its_start_distance(plan):
    # issue 29: exit 0 promises every checked pair >= min(clearance, start distance) at every
    # instant, recomputed with coal on the re-evaluated path (the UR5's two pairs that are
    # under 20 mm in every state keep their start distance: docs/collision.md)
    case, doc, robot, dense, collision = plan
    distances = collision.distances(dense.positions)
    start = collision.distances(np.asarray(doc["joint_initial"]))[0]
    thresholds = np.minimum(doc["clearance"], start)
    shortfall = (thresholds - distances).max(axis=0)
    worst = int(np.argmax(shortfall))
    assert shortfall[worst] <= KEPT_TOLERANCE, (collision.pair_names[worst], shortfall[worst])


def test_peak_rates_and_accelerations_are_within_the_per_joint_limits(plan):
    case, doc, robot, dense, _ = plan
    rate_limit, acc_limit = np.asarray(doc["rate_limit"]), np.asarray(doc["acceleration_limit"])
    rate = np.abs(dense.velocities).max(axis=0)
    acc = np.abs(dense.accelerations).max(axis=0)
    assert np.all(rate <= rate_limit * (1 + TOLERANCE)), rate / rate_limit
    assert np.all(acc <= acc_limit * (1 + TOLERANCE)), acc / acc_limit
    limits = doc["limits"]
    assert limits["within"] is True and limits["proved"] is True
    # the reported peaks are the dense maxima (refined between samples: never below them),
    # and the provable bounds are above both
    for peak, sampled, bound in ((limits["rate_peak"], rate, limits["rate_bound"]),
                                 (limits["acceleration_peak"], acc, limits["acceleration_bound"])):
        assert np.all(np.asarray(peak) >= sampled * (1 - 1e-12))
        np.testing.assert_allclose(peak, sampled, rtol=1e-5)
        assert np.all(np.asarray(bound) >= np.asarray(peak) * (1 - 1e-12))
    if case == "panda":  # its own URDF rates, not the paper's one limit
        np.testing.assert_allclose(rate_limit, robot.velocity_limit)
        assert len(set(rate_limit.tolist())) == 2


@pytest.mark.parametrize("plan", ["paper-bspline"], indirect=True)
def test_the_paper_bspline_plan_restores_the_base(plan):
    """Issue 11's paper-case figures, exact reach, paper weights, limits and clearance, from the
    saved trajectory's last sample recomputed with Pinocchio: the end effector on the target,
    the base attitude within 1 deg and its position within 25 mm of where they started (the
    paper's own family keeps about 1.2 deg: docs/paper-notes.md)."""
    case, doc, robot, _, _ = plan
    assert doc["reach"] == "exact" and doc["trajectory_family"]["kind"] == "bspline"
    traj = doc["trajectory"]
    q = robot.configuration(traj["base_position"][-1], traj["base_quaternion_wxyz"][-1],
                            traj["joints"][-1])
    assert np.linalg.norm(robot.ee_position(q) - np.asarray(doc["ee_target"])) <= 1e-6
    w0 = np.asarray(doc["base_initial"]["quaternion_wxyz"])
    w1 = np.asarray(traj["base_quaternion_wxyz"][-1])
    turned = np.degrees(2.0 * np.arccos(min(1.0, abs(float(w0 @ w1)))))
    assert turned <= 1.0
    moved = np.subtract(traj["base_position"][-1], doc["base_initial"]["position"])
    assert np.linalg.norm(moved) <= 0.025
    assert doc["terms"]["rate"] == doc["terms"]["acceleration"] == doc["terms"]["clearance"] == 0


#: The default method's promises (configs/default.toml): final attitude [deg], end effector [m].
ATTITUDE_TOLERANCE_DEG, EE_TOLERANCE = 0.001, 1e-6
#: Relative tolerance of the finite-difference limit check (central differences of the dense
#: samples: their error is O(h^2) of the next derivative, far below this at 2001 samples).
DIFFERENCE_TOLERANCE = 1e-3


@pytest.mark.parametrize("plan", ["default", "ur5", "panda"], indirect=True)
def test_the_default_plans_restore_the_attitude_on_target_within_the_limits(plan):
    """Issue 30: with no flags, ``--robot ur5`` and ``--robot panda`` the plan ends with the base
    attitude within 0.001 deg and the end effector within 1e-6 m of the target, within the
    limits, recomputed here from the saved joint path, not from result.json's own figures: the
    base by scipy's DOP853 on Pinocchio's centroidal map (an independent integrator, not the
    planner's Magnus rollout), the end effector by Pinocchio at that final base pose and the
    saved last joints, the rates and accelerations by central differences of the joints."""
    case, doc, robot, dense, _ = plan
    assert doc["attitude_tolerance_deg"] == ATTITUDE_TOLERANCE_DEG
    assert doc["trajectory_family"]["kind"] == "bspline" and doc["warnings"] == []
    (segment,) = trajectory_from_result(doc)
    traj = doc["trajectory"]
    # the saved samples are this path
    theta = segment.trajectory.evaluate(segment.shape[None], np.asarray(traj["t"]))[0][0]
    np.testing.assert_allclose(theta, traj["joints"], rtol=0.0, atol=1e-12)
    start = quaternion_wxyz_to_rotation(np.asarray(doc["base_initial"]["quaternion_wxyz"]))
    rotation, position = reference_final_pose(robot, segment.trajectory, segment.shape[None],
                                              start, doc["base_initial"]["position"])
    turned = np.degrees(np.arccos(np.clip((np.trace(start.T @ rotation) - 1.0) / 2.0, -1, 1)))
    assert turned <= ATTITUDE_TOLERANCE_DEG, turned
    q = robot.configuration(position, rotation_to_quaternion_wxyz(rotation), traj["joints"][-1])
    assert np.linalg.norm(robot.ee_position(q) - np.asarray(doc["ee_target"])) <= EE_TOLERANCE
    h = dense.t[1] - dense.t[0]
    rate = np.gradient(dense.positions, h, axis=0)[1:-1]
    acc = (dense.positions[2:] - 2.0 * dense.positions[1:-1] + dense.positions[:-2]) / h ** 2
    for found, limit in ((rate, doc["rate_limit"]), (acc, doc["acceleration_limit"])):
        ratio = np.abs(found).max(axis=0) / np.asarray(limit)
        assert np.all(ratio <= 1.0 + DIFFERENCE_TOLERANCE), ratio
    assert doc["collision_free"] is True


#: Beside the satellite, 0.15 m below its top face and 0.17 m outside its side: the paper arm
#: (on the top face) reaches it only over the edge (docs/collision.md, "A target behind the
#: satellite": picked from 20000 random collision-free states, the reachable points below the top
#: face lie within 0.25 m of it; without the clearance term link6 passes 1.38 m into the base).
BEHIND = [2.169, -0.592, -1.246]


def test_a_target_behind_the_satellite_is_planned_around_it_or_flagged(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["--config", str(PAPER_CONFIG), "--target", *map(str, BEHIND), "--generations",
                 "10", "--workers", "2", "--out", str(out), "--quiet"])
    doc = json.loads((out / "result.json").read_text())
    robot = load_robot(doc["robot"])
    collision = build_collision_model(robot)
    # behind: below the top face of the satellite's cylinder and outside its side
    base = np.asarray(doc["base_initial"]["position"])
    assert BEHIND[2] < base[2] + 2.0 and np.hypot(*(np.asarray(BEHIND[:2]) - base[:2])) > 2.0
    dense = resample(doc, (SAMPLES - 1) / doc["duration"], robot)
    check = collision.check(dense.positions)
    k = int(np.argmin(check.min_distance))
    warnings = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("warning:")]
    assert doc["reached"] is True
    if code == 0:
        assert doc["collision_free"] is True and check.min_distance[k] > 0.0 and not warnings
    else:
        assert code == 3 and doc["collision_free"] is False
        assert len(warnings) == 1 and check.min_distance[k] < 0.0
        pair = doc["collision"]["pair"]
        assert sorted(pair) == sorted(check.pair_names[k])
        assert all(link in warnings[0] for link in pair)
        assert doc["collision"]["min_distance"] == pytest.approx(check.min_distance[k],
                                                                 abs=2e-3)
