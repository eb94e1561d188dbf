"""Collision geometry, pair choice, the exact check (coal) and the conservative capsule proxy."""

import itertools

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_URDF

from planner.collision.distances import primitive_distances
from planner.collision.geometry import (
    DEFAULT_CLEARANCE,
    SATELLITE_JOINT,
    CollisionModelError,
    build_collision_model,
    clearance_penalty,
    link_name,
)
from planner.collision.proxy import build_proxy
from planner.config.files import shipped_srdf
from planner.model.mount import mount_arm
from planner.model.robot import load_robot

#: Default initial joint angles of configs/ur5.toml and configs/panda.toml.
INITIAL = {"paper": np.zeros(6),
           "ur5": np.array([-0.228, -1.2782, 1.5708, -1.6182, -0.157, 0.0]),
           "panda": np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])}


@pytest.fixture(scope="module", params=["paper", "ur5", "panda"])
def collision(request, tmp_path_factory):
    if request.param == "paper":
        urdf = PAPER_URDF
    else:
        urdf = mount_arm(request.param, tmp_path_factory.mktemp(request.param))
    model = build_collision_model(load_robot(urdf, srdf=shipped_srdf(request.param)))
    return request.param, model, build_proxy(model)


@pytest.fixture(scope="module")
def paper_collision():
    return build_collision_model(load_robot(PAPER_URDF))


def random_states(robot, count, seed):
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper,
                                               (count, robot.n_joints))


def test_paper_pairs_are_all_but_neighbours(paper_collision):
    bodies = ["base"] + [f"link{i}" for i in range(1, 7)]
    neighbours = {frozenset(bodies[i:i + 2]) for i in range(6)}
    expected = {frozenset(p) for p in itertools.combinations(bodies, 2)} - neighbours
    got = [frozenset(p) for p in paper_collision.pair_names]
    assert len(got) == len(set(got)) and set(got) == expected


def test_pairs_skip_same_and_adjacent_bodies_and_cover_the_satellite(collision):
    name, model, _ = collision
    robot, objects = model.robot, model.geometry.geometryObjects
    parents = robot.model.parents
    chosen = {frozenset(p) for p in model.pairs}
    off = {frozenset(names) for names in robot.disabled_pairs}
    satellite = [g for g, o in enumerate(objects) if o.parentJoint == SATELLITE_JOINT]
    assert any(link_name(objects[g]) in ("base", "satellite") for g in satellite)
    for i, j in itertools.combinations(range(len(objects)), 2):
        a, b = objects[i].parentJoint, objects[j].parentJoint
        adjacent = a == b or parents[a] == b or parents[b] == a
        disabled = frozenset((link_name(objects[i]), link_name(objects[j]))) in off
        assert (frozenset((i, j)) in chosen) == (not adjacent and not disabled), \
            (name, objects[i].name, objects[j].name)
    arm = [g for g, o in enumerate(objects)
           if o.parentJoint != SATELLITE_JOINT and parents[o.parentJoint] != SATELLITE_JOINT]
    assert arm
    for g, s in itertools.product(arm, satellite):  # every arm link not on the mount
        assert frozenset((g, s)) in chosen


def test_proxy_is_conservative_against_coal(collision):
    name, model, proxy = collision
    theta = random_states(model.robot, 400, 2)
    exact = model.distances(theta)
    approx = proxy.distances(theta)
    assert approx.shape == exact.shape
    apart = exact >= 0
    assert apart.any() and (~apart).any(), "the sample must hold touching and free pairs"
    assert np.all(approx[apart] <= exact[apart] + 1e-9), name
    assert np.all(approx[~apart] <= 1e-9), name  # intersecting objects: proxy says so too
    assert np.median(exact[apart] - approx[apart]) < 0.035  # and stays useful


def test_proxy_accepts_a_time_axis(paper_collision):
    proxy = build_proxy(paper_collision)
    theta = random_states(paper_collision.robot, 12, 3).reshape(3, 4, 6)
    np.testing.assert_array_equal(proxy.distances(theta),
                                  proxy.distances(theta.reshape(12, 6)).reshape(3, 4, -1))


def test_initial_poses_are_collision_free(collision):
    name, model, _ = collision
    check = model.check(INITIAL[name][None, :])
    assert check.min_distance[0] > 0.01, (name, check.pair_names[0])


#: The UR5's pairs under the 20 mm clearance in every state (hulls at most 16.9 and 15.5 mm
#: apart; they intersect in some states): the start's distance is their threshold.
ALWAYS_CLOSE = {("base_link", "upper_arm_link"), ("forearm_link", "wrist_2_link")}


def test_the_start_keeps_the_clearance_but_where_no_state_can(collision):
    # and the UR5's start puts those pairs at a local least distance, so a motion can keep
    # them (the old start sat on a crest of base_link - upper_arm_link: every motion to the
    # target came closer, docs/collision.md "The UR5's start")
    name, model, _ = collision
    start = model.distances(INITIAL[name])[0]
    close = {model.pair_names[k] for k in np.flatnonzero(start < DEFAULT_CLEARANCE)}
    assert close == (ALWAYS_CLOSE if name == "ur5" else set()), close
    rng = np.random.default_rng(0)
    near = INITIAL[name] + rng.uniform(-0.1, 0.1, (40, INITIAL[name].size))
    for k in np.flatnonzero(start < DEFAULT_CLEARANCE):
        assert model.pair_distances(near, k).min() >= start[k] - 1e-6, model.pair_names[k]


def test_distances_do_not_depend_on_the_base_pose(paper_collision):
    theta = random_states(paper_collision.robot, 20, 4)
    moved = paper_collision.distances(theta, [0.3, -1.2, 4.0],
                                      [np.cos(0.4), 0.0, np.sin(0.4) * 0.6, np.sin(0.4) * 0.8])
    np.testing.assert_allclose(moved, paper_collision.distances(theta), atol=1e-9)


def _axis_depth(robot, geometry, theta):
    """Deepest point of each link's axis inside the base cylinder: independent of coal [m]."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.configuration([0, 0, 0], [1, 0, 0, 0], theta))
    depth = {}
    for obj in geometry.geometryObjects:
        if obj.parentJoint == SATELLITE_JOINT:
            continue
        placement = data.oMi[obj.parentJoint] * obj.placement
        half = obj.geometry.halfLength
        points = [placement.act(np.array([0, 0, z])) for z in np.linspace(-half, half, 101)]
        sdf = [max(np.hypot(p[0], p[1]) - 2.0, abs(p[2]) - 2.0) for p in points]
        depth[link_name(obj)] = -min(sdf)
    return depth


def test_a_link_pushed_into_the_satellite_is_found_with_its_pair(paper_collision):
    robot = paper_collision.robot
    found = 0
    for theta2 in np.linspace(0.8, 0.98, 7):  # the wrist dips into the top face, alone
        theta = np.array([0.0, theta2, 0.3, 0.0, -0.4, 0.0])
        depth = _axis_depth(robot, paper_collision.geometry, theta)
        inside = [link for link, d in depth.items() if d > 0]
        if len(inside) != 1:
            continue
        found += 1
        check = paper_collision.check(theta[None, :])
        assert check.min_distance[0] < 0
        assert set(check.pair_names[0]) == {"base", inside[0]}
        assert abs(-check.min_distance[0] - depth[inside[0]]) < 0.06
    assert found >= 4


def test_clearance_penalty():
    d = np.array([[[0.5, 0.03], [0.01, 0.04]],     # path 0: pair 0 dips to 0.01 m
                  [[0.5, -0.10], [0.3, 0.02]]])    # path 1: pair 1 penetrates 0.10 m
    np.testing.assert_allclose(clearance_penalty(d, 0.02), [0.01, 0.12])
    assert clearance_penalty(np.full((1, 3, 2), 0.02), 0.02)[0] == 0.0
    deeper = d.copy()
    deeper[1, 0, 1] = -0.2
    assert clearance_penalty(deeper)[1] > clearance_penalty(d)[1]
    for bad in ({"distances": np.zeros(3)}, {"distances": d, "clearance": -0.01},
                {"distances": d, "clearance": np.nan}):
        with pytest.raises(CollisionModelError):
            clearance_penalty(**{"clearance": 0.02, **bad})


def test_a_urdf_without_collision_geometry_is_refused(tmp_path):
    text = PAPER_URDF.read_text()
    start = text.index("<collision>")
    while "<collision>" in text:
        start = text.index("<collision>")
        text = text[:start] + text[text.index("</collision>") + len("</collision>"):]
    urdf = tmp_path / "bare.urdf"
    urdf.write_text(text)
    with pytest.raises(CollisionModelError, match="no <collision>"):
        build_collision_model(load_robot(urdf))


@pytest.mark.parametrize("shape", [coal.Cylinder(2.0, 4.0), coal.Box(1.0, 2.0, 3.0)])
def test_segment_to_primitive_bound_is_below_the_dense_minimum(shape):
    rng = np.random.default_rng(5)
    start = rng.uniform([-3, -3, 0.5], [3, 3, 4.5], (2000, 3))
    step = rng.normal(size=(2000, 3))
    end = start + step / np.linalg.norm(step, axis=1)[:, None] * rng.uniform(0.1, 1.0, (2000, 1))
    u = np.linspace(0.0, 1.0, 2001)
    points = start[:, None] + u[:, None] * (end - start)[:, None]  # (N, U, 3)
    if isinstance(shape, coal.Box):
        q = np.abs(points) - np.asarray(shape.halfSide)
    else:
        q = np.stack([np.hypot(points[..., 0], points[..., 1]) - shape.radius,
                      np.abs(points[..., 2]) - shape.halfLength], axis=-1)
    sdf = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)
    dense = sdf.min(axis=1)
    bound = primitive_distances(shape, start.T, end.T)
    assert np.all(bound <= dense + 1e-9)
    near = np.abs(dense) < 0.3
    assert np.percentile(dense[near] - bound[near], 90) < 0.01


def test_replay_draws_the_collision_geometry_and_names_the_closest_pair(tmp_path, capsys):
    import json

    from test_viz import make_result

    from viz import replay
    from viz.collision import closest_approach

    path = make_result(tmp_path, PAPER_URDF)
    result = json.loads(path.read_text())
    dip = np.array([0.0, 0.9, 0.3, 0.0, -0.4, 0.0])  # the wrist in the top face at mid-motion
    blend = np.sin(np.linspace(0.0, np.pi, len(result["trajectory"]["t"])))[:, None]
    result["trajectory"]["joints"] = (blend * dip).tolist()
    result["joint_final"] = result["trajectory"]["joints"][-1]
    path.write_text(json.dumps(result))
    approach = closest_approach(build_collision_model(load_robot(PAPER_URDF)), result)
    t = np.array(result["trajectory"]["t"])
    assert set(approach.pair) == {"base", "link6"} and approach.distance < -0.1
    assert approach.t == pytest.approx(t[np.argmax(blend[:, 0])] - t[0])
    k = int(np.argmax(blend[:, 0]))
    w, x, y, z = result["trajectory"]["base_quaternion_wxyz"][k]
    local = pin.Quaternion(w, x, y, z).matrix().T @ (
        approach.points[0] - result["trajectory"]["base_position"][k])
    assert local[2] == pytest.approx(2.0, abs=1e-6)  # on the satellite's top face
    out = tmp_path / "page.html"
    assert replay.main([str(path), "--collision", "--html", str(out)]) == 0
    page = out.read_text()
    assert "closest pair base - link6" in page and "COLLIDING" in page
    assert replay.main([str(path), "--html", str(tmp_path / "plain.html")]) == 0
    assert "closest pair" not in (tmp_path / "plain.html").read_text()


def test_clearance_term_bounds_the_exact_shortfall_and_rechecks_densely(paper_collision):
    import json

    from planner.collision.clearance import ClearanceTerm
    from planner.paths.paper import PaperFamily

    robot = paper_collision.robot
    term = ClearanceTerm(paper_collision, build_proxy(paper_collision), clearance=0.02,
                         samples=32)
    x = np.random.default_rng(6).uniform(-5, 5, (30, 12))
    dip = PaperFamily(np.zeros(6), np.array([0.0, 0.9, 0.3, 0.0, -0.4, 0.0]),
                          robot.lower, robot.upper, 8.0)
    t = np.linspace(0.0, 8.0, 32)
    exact = np.stack([paper_collision.distances(th) for th in dip.evaluate(x, t, 0)[0]])
    penalty = term.penalty(dip, x)
    # the proxy is below coal pair by pair, so its penalty is at least coal's on the same grid
    assert np.all(penalty >= clearance_penalty(exact, 0.02) - 1e-9)
    assert np.all(penalty > 0.2)  # every path ends with the wrist 0.2 m in the top face
    found = term.check_path(dip, x[0])
    assert not found.collision_free and set(found.pair) == {"base", "link6"}
    assert found.min_distance <= exact[0].min() + 1e-3  # at least as deep as the coarse grid
    t_dense = np.linspace(0.0, 8.0, found.samples)
    at = paper_collision.distances(dip.evaluate(x[:1], [found.t], 0)[0][0])[0]
    # refined between the samples: at its time, and at most the dense grid's least
    on_grid = paper_collision.distances(dip.evaluate(x[:1], t_dense, 0)[0][0]).min()
    assert 0.0 <= found.t <= 8.0 and found.min_distance <= on_grid + 1e-12
    assert at.min() == pytest.approx(found.min_distance, abs=1e-5)
    assert json.loads(json.dumps(found.as_dict()))["pair"] == list(found.pair)
    clear = PaperFamily(np.zeros(6), np.array([0.3, -0.2, 0.1, 0.2, 0.1, 0.0]),
                            robot.lower, robot.upper, 8.0)
    assert term.penalty(clear, np.zeros((1, 12)))[0] == 0.0
    assert term.check_path(clear, np.zeros(12)).min_distance > 0.02
