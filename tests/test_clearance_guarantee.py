"""The clearance as a guarantee: what exit 0 promises about the distances, checked independently.

- the dense check's local refinement finds a minimum between samples that the samples miss;
- the analytic gradient of a pair's coal distance and of the solve's mesh constraints agree with
  finite differences;
- UR5 plans (slow): the saved trajectory, resampled at 2001+ instants, re-checked with coal
  through a Pinocchio geometry model built here (the URDF's collision meshes as convex hulls,
  the SRDF's pairs removed: not the planner's check): exit 0 keeps every pair's threshold, exit 3
  has one ``warning: clearance`` line whose pair and distance this check finds too.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_URDF

from planner.cli.solve import main
from planner.collision.clearance import (
    KEPT_TOLERANCE,
    build_clearance_term,
    refined_minima,
)
from planner.config.assemble import run_from_settings
from planner.config.files import CONFIG_DIR, load_settings
from planner.export.formats import resample
from planner.model.robot import load_robot, package_dirs
from planner.results.summary import summary
from planner.solve.clearance import MeshConstraints, keep_clearance, mesh_check


def dip(t, centre=0.0123, width=0.002):
    """1 - 0.5 exp(-((t - centre) / width)^2): a dip of 0.5 narrower than a 0.01 spacing."""
    return 1.0 - 0.5 * np.exp(-((np.asarray(t) - centre) / width) ** 2)


def test_the_refinement_finds_a_dip_the_samples_miss():
    t = np.linspace(0.0, 1.0, 101)
    values = dip(t)
    assert values.min() > 0.85  # the samples see less than a third of the dip
    (value, at), *_ = refined_minima(lambda s: float(dip(s)), t, values)
    assert value == pytest.approx(0.5, abs=1e-9)
    assert at == pytest.approx(0.0123, abs=1e-5)


def test_the_refinement_returns_every_local_minimum_lowest_first_and_the_ends():
    def f(s):
        return float(np.cos(2 * np.pi * 2.5 * s) + 0.1 * s)  # minima near 0.2, 0.6, 1 (the end)
    t = np.linspace(0.0, 1.0, 41)
    found = refined_minima(f, t, np.array([f(s) for s in t]))
    assert [round(at, 2) for _, at in found] == [0.2, 0.6, 1.0]
    assert [v for v, _ in found] == sorted(v for v, _ in found)
    for value, at in found[:2]:  # interior: a stationary point
        assert abs(f(at + 1e-4) - f(at - 1e-4)) < 1e-6
        assert value <= min(f(s) for s in t if abs(s - at) < 0.03) + 1e-12


def test_the_refinement_keeps_its_sample_when_the_function_is_constant():
    found = refined_minima(lambda s: 1.0, np.linspace(0, 1, 11), np.ones(11))
    assert found == [(1.0, 0.0)]


@pytest.fixture(scope="module")
def paper_problem():
    problem, _, _ = run_from_settings(load_settings())
    return problem


def test_the_pair_gradient_is_the_derivative_of_the_coal_distance(paper_problem):
    collision = paper_problem.clearance_term.collision
    rng = np.random.default_rng(3)
    lower = np.asarray(paper_problem.task.joint_initial) - 1.0
    h = 1e-3  # coal's GJK on the cylinders rounds the distance at ~1e-7 m
    for k in range(len(collision.pairs)):
        theta = lower + 2.0 * rng.random(lower.size)
        d, slope = collision.pair_gradient(theta, k)
        assert d == pytest.approx(collision.distances(theta[None])[0, k], abs=1e-12)
        fd = [(collision.pair_distances(theta + h * e, k) - collision.pair_distances(
            theta - h * e, k))[0] / (2 * h) for e in np.eye(theta.size)]
        np.testing.assert_allclose(slope, fd, atol=1e-3)


def test_mesh_constraints_value_and_jacobian(paper_problem):
    problem = paper_problem
    m = problem.shape_dimension
    y = np.r_[0.3 * np.ones(m), problem.ik.joints]
    assert len(MeshConstraints.none(problem)) == 0
    last = len(problem.clearance_term.collision.pairs) - 1
    times, pairs = np.array([1.0, 4.0]), np.array([0, last])
    mesh = MeshConstraints(problem, times, pairs, np.array([0.01, 0.02]))
    theta, = problem.trajectory.evaluate(y[None, :m], times, derivatives=0,
                                         theta_final=y[None, m:])
    collision = problem.clearance_term.collision
    expected = [collision.distances(theta[0, i][None])[0, pairs[i]] - b
                for i, b in enumerate([0.01, 0.02])]
    np.testing.assert_allclose(mesh.values(y) * mesh.scale, expected, atol=1e-6)  # GJK's
    h = 1e-3
    fd = np.array([(mesh.values(y + h * e) - mesh.values(y - h * e)) / (2 * h)
                   for e in np.eye(y.size)]).T
    jacobian = mesh.jacobian(y)
    assert np.abs(jacobian).max() > 0.1
    np.testing.assert_allclose(jacobian, fd, atol=2e-3 / mesh.scale)
    assert mesh_check(problem, y).samples == 2001


def test_a_plan_below_a_threshold_is_not_kept_and_rounds_stop_without_a_better_one(
        paper_problem):
    problem = paper_problem
    term = problem.clearance_term
    m = problem.shape_dimension
    y = np.r_[np.zeros(m), problem.ik.joints]
    check = term.check_path(problem.trajectory, y[:m], theta_final=y[m:],
                            thresholds=problem.mesh_thresholds)
    assert check.kept
    high = np.full(len(term.collision.pairs), 10.0)
    below = term.check_path(problem.trajectory, y[:m], theta_final=y[m:], thresholds=high)
    assert not below.kept and below.below[0].shortfall == max(b.shortfall for b in below.below)
    assert below.min_distance == pytest.approx(min(b.distance for b in below.below))
    calls = []
    kept_y, result, again = keep_clearance(problem, y, lambda y, mesh: calls.append(mesh))
    assert calls == [] and result is None and again.kept  # kept: no round


def test_the_summary_says_collision_free_only_without_contact():
    doc = {"terms": {"attitude": 0.0}, "weights": {"attitude": 1.0}, "fitness": 0.0,
           "base_peak": {"attitude_deg": 0, "attitude_t": 0, "position": 0, "position_t": 0},
           "base_error": {"attitude_deg": 0, "position": [0, 0, 0]}, "ee_miss": 0.0,
           "reach": "exact", "reached": True, "clearance": 0.02, "evaluations": 1,
           "generations": 0, "wall_time_s": 0.0, "status": "done",
           "collision": {"min_distance": 0.013, "pair": ["a", "b"], "t": 1.0,
                         "clearance": 0.02, "samples": 2001},
           "collision_free": True, "clearance_kept": False}
    line = next(s for s in summary(doc).splitlines() if s.startswith("closest approach"))
    assert "13.00 mm" in line and "20 mm clearance" in line and "NOT kept" in line
    assert line.endswith("collision-free")
    doc["collision"]["min_distance"], doc["collision_free"] = -0.001, False
    line = next(s for s in summary(doc).splitlines() if s.startswith("closest approach"))
    assert "collision-free" not in line and "COLLIDES" in line


def independent_distances(robot, joints) -> tuple:
    """Coal distances (N, K) of the checked pairs at joint states, and the pairs' link names.

    Built here from the URDF: collision meshes as their convex hulls, every pair of objects on
    two different, non-adjacent joints, less the SRDF's (Pinocchio's reader).
    """
    model = robot.model
    geometry = pin.buildGeomFromUrdfString(model, robot.urdf_text or open(robot.urdf_path).read(),
                                           pin.GeometryType.COLLISION,
                                           package_dirs=package_dirs())
    for obj in geometry.geometryObjects:
        if hasattr(obj.geometry, "buildConvexHull"):
            obj.geometry.buildConvexHull(True, "Qt")
            obj.geometry = obj.geometry.convex
    objects = geometry.geometryObjects
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            a, b = objects[i].parentJoint, objects[j].parentJoint
            if a != b and model.parents[a] != b and model.parents[b] != a:
                geometry.addCollisionPair(pin.CollisionPair(i, j))
    if robot.srdf_path is not None:
        pin.removeCollisionPairs(model, geometry, str(robot.srdf_path))
    data, geometry_data = model.createData(), pin.GeometryData(geometry)
    out = []
    for theta in joints:
        q = np.concatenate([np.zeros(3), [0, 0, 0, 1], theta])  # Pinocchio's xyzw free flyer
        pin.computeDistances(model, data, geometry, geometry_data, q)
        out.append([r.min_distance for r in geometry_data.distanceResults])
    names = [tuple(objects[p.first].name.rsplit("_", 1)[0] if k == 0 else
                   objects[p.second].name.rsplit("_", 1)[0] for k in (0, 1))
             for p in geometry.collisionPairs]
    return np.array(out), names


#: The UR5's start before configs/ur5.toml moved it: base_link and upper_arm_link 16.28 mm apart
#: (hulls), at a crest of the faceted hulls' distance over the shoulder joints, from which no
#: motion to the target keeps it (docs/collision.md, "The UR5's start").
CREST_START = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]


def ur5_plan(tmp_path, capsys, clearance=None, joint_initial=None):
    """A small-budget UR5 plan: (exit code, result.json, robot, stderr)."""
    args = ["--robot", "ur5", "--generations", "2", "--out", str(tmp_path / "out"), "--quiet"]
    lines = ([] if clearance is None else [f"clearance = {clearance}"]) + (
        [] if joint_initial is None else [f"joint_initial = {list(joint_initial)}"])
    if lines:  # configs/ur5.toml with another clearance or start
        shipped = CONFIG_DIR / "ur5.toml"
        text = shipped.read_text().replace('"../robots/', f'"{shipped.parent.parent}/robots/')
        text = "\n".join(line for line in text.splitlines()
                         if not line.startswith("joint_initial") or joint_initial is None)
        config = tmp_path / "c.toml"
        config.write_text(text.replace("[task]\n", "[task]\n" + "\n".join(lines) + "\n", 1))
        args = ["--config", str(config), *args[2:]]
    code = main(args)
    err = capsys.readouterr().err
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    robot = load_robot(doc["robot"], srdf=load_settings(robot=doc["robot"]).srdf)
    return code, doc, robot, err


def recheck(doc, robot):
    """Independent distances on the saved plan at >= 2001 instants, and the start thresholds."""
    dense = resample(doc, 2000.0 / doc["duration"], robot)
    assert dense.t.size >= 2001
    distances, names = independent_distances(robot, dense.positions)
    start, _ = independent_distances(robot, np.asarray(doc["joint_initial"])[None])
    return dense.t, distances, names, np.minimum(doc["clearance"], start[0])


@pytest.mark.slow
def test_a_ur5_plan_at_exit_0_keeps_the_clearance_everywhere(tmp_path, capsys):
    code, doc, robot, err = ur5_plan(tmp_path, capsys, clearance=0.01)
    assert code == 0, err
    assert doc["clearance_kept"] is True and "clearance" not in err
    t, distances, names, thresholds = recheck(doc, robot)
    assert distances.shape[1] == len(names) > 10
    assert (distances >= thresholds - KEPT_TOLERANCE).all(), names[
        int(np.argmin((distances - thresholds).min(axis=0)))]
    assert doc["collision"]["min_distance"] <= distances.min() + 1e-9  # refined: at most


@pytest.mark.slow
def test_a_ur5_plan_that_cannot_keep_it_exits_3_naming_pair_distance_and_time(tmp_path,
                                                                                capsys):
    # the UR5's task from its old start, at a crest of base_link - upper_arm_link (16.28 mm)
    code, doc, robot, err = ur5_plan(tmp_path, capsys, joint_initial=CREST_START)
    lines = [s for s in err.splitlines() if s.startswith("warning: clearance")]
    assert code == 3 and len(lines) == 1 and doc["clearance_kept"] is False
    t, distances, names, thresholds = recheck(doc, robot)
    line = lines[0]
    pair = next(n for n in names if f"{n[0]} and {n[1]} come" in line)
    k = names.index(pair)
    at = float(line.split("at t = ")[1].split(" s")[0])
    shown = float(line.split(" come ")[1].split(" mm")[0]) * 1e-3
    assert distances[:, k].min() < thresholds[k] - KEPT_TOLERANCE  # below: truly
    assert shown <= distances[:, k].min() + 1e-5  # the refined minimum, to the digits printed
    assert abs(t[np.argmin(distances[:, k])] - at) < 0.05 or shown < distances[:, k].min()


def test_the_paper_term_builds_with_a_urdf_path():
    term = build_clearance_term(load_robot(PAPER_URDF), 0.02)
    assert len(term.mesh_thresholds(np.zeros(term.collision.robot.n_joints))) == len(
        term.collision.pairs)
