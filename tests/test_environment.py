"""Bodies in the environment (``[[environment]]``), targets on them, and the capture scenario.

The fast tests check the body, its frames, the proxy against coal and the bad inputs; the slow
ones plan ``configs/capture.toml`` and a target inside the client, and recheck the saved motion
with coal objects assembled here (not the planner's own collision model).
"""

import json
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_URDF
from test_cli import assert_bad_input

from planner.cli.solve import main
from planner.collision.clearance import build_clearance_term
from planner.collision.environment import (
    EnvironmentBody,
    EnvironmentBodyError,
    environment_from_tables,
    objects_from_records,
)
from planner.config.files import load_settings
from planner.core.lie import quaternion_wxyz_to_rotation
from planner.model.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
CLIENT = ROOT / "robots" / "client.urdf"
CAPTURE = ROOT / "configs" / "capture.toml"


def client(position=(0.7, 2.08, 0.17), quaternion=(1.0, 0.0, 0.0, 0.0)) -> EnvironmentBody:
    return EnvironmentBody("client", position, quaternion, urdf=str(CLIENT))


def independent_frame(position, quaternion, frame) -> pin.SE3:
    """The frame's pose from Pinocchio's URDF model alone, placed by the body pose."""
    model = pin.buildModelFromUrdf(str(CLIENT))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    rot = quaternion_wxyz_to_rotation(np.asarray(quaternion, float))
    return pin.SE3(rot, np.asarray(position, float)) * data.oMf[model.getFrameId(frame)]


# ---------------------------------------------------------------------------------------------
# The body and its frames


def test_the_handle_is_12_cm_out_of_the_bar_its_z_axis_pointing_into_the_client():
    handle = client(position=(0, 0, 0)).frame_pose("handle")
    # the bus's -y face is at y = -0.75, the bar 0.04 thick 0.85 out: its face at -0.87
    assert handle.translation == pytest.approx([0.0, -0.99, 0.0], abs=1e-12)
    # the approach direction: an end effector whose z axis points out of the gripper, put on
    # this frame, faces the bar (and its link stays on the servicer's side)
    assert handle.rotation[:, 2] == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)


def test_target_frame_follows_the_body_when_the_client_is_moved_and_turned(tmp_path):
    quat = np.array([np.cos(0.3), 0.0, 0.0, np.sin(0.3)])  # 0.6 rad about z
    config = tmp_path / "moved.toml"
    config.write_text(f"""
[[environment]]
name = "client"
urdf = "{CLIENT}"
position = [0.5, 2.2, 0.3]
quaternion_wxyz = {quat.tolist()}

[task]
target_frame = "client/handle"
""")
    task = load_settings(config).task
    expected = independent_frame([0.5, 2.2, 0.3], quat, "handle")
    assert task.target_position == pytest.approx(expected.translation, abs=1e-12)
    got = quaternion_wxyz_to_rotation(task.target_orientation_wxyz)
    assert got == pytest.approx(expected.rotation, abs=1e-12)
    # the unmoved client puts it elsewhere: the target did follow
    assert np.linalg.norm(task.target_position - client().frame_pose("handle").translation) > 0.1


def test_capture_config_targets_the_handle_pose():
    task = load_settings(CAPTURE).task
    expected = independent_frame(
        [1.0519, 1.8959, 0.7126],
        [0.06235430723981904, 0.2095767245188899, 0.9352835066403236, 0.27827019084903], "handle")
    assert task.target_position == pytest.approx(expected.translation, abs=1e-12)
    assert quaternion_wxyz_to_rotation(task.target_orientation_wxyz) == pytest.approx(
        expected.rotation, abs=1e-12)
    assert [body.name for body in task.environment] == ["client"]


def test_the_shipped_client_is_clear_of_the_satellite():
    """The scene itself is possible: every client object at least 0.5 m from the satellite's
    cylinder (coal, the URDF's base collision geometry placed at the base's start pose)."""
    import coal

    task = load_settings(CAPTURE).task
    satellite = coal.Cylinder(2.0, 4.0)  # robots/paper_6dof.urdf, link base
    at = coal.Transform3s(quaternion_wxyz_to_rotation(task.base_quaternion_wxyz),
                          np.asarray(task.base_position, dtype=float))
    for name, shape, placement in task.environment[0].placed_objects():
        d = coal.distance(shape, coal.Transform3s(placement.rotation, placement.translation),
                          satellite, at, coal.DistanceRequest(), coal.DistanceResult())
        assert d > 0.5, f"{name} is {d:.3f} m from the satellite"


def test_a_body_pickles_and_its_record_rebuilds_the_same_objects():
    import pickle

    body = client()
    again = pickle.loads(pickle.dumps(body))
    assert again.frame_pose("handle").isApprox(body.frame_pose("handle"))
    rebuilt = objects_from_records([json.loads(json.dumps(body.as_dict()))])
    for (name, shape, placement), (name2, shape2, placement2) in zip(body.placed_objects(),
                                                                      rebuilt):
        assert name == name2 and placement.isApprox(placement2)
        assert np.asarray(shape.halfSide) == pytest.approx(np.asarray(shape2.halfSide))


# ---------------------------------------------------------------------------------------------
# The proxy and the exact check


@pytest.fixture(scope="module")
def paper_term():
    robot = load_robot(PAPER_URDF)
    bodies = (client(), EnvironmentBody("ball", (0.3, 0.9, 0.6), sphere=0.2),
              EnvironmentBody("post", (-0.8, 0.8, -0.3), (np.cos(0.4), np.sin(0.4), 0, 0),
                              cylinder=[0.15, 1.0]))
    return robot, build_clearance_term(robot, environment=bodies)


def test_environment_proxy_is_conservative_against_coal(paper_term):
    """Proxy <= coal where coal is apart, proxy <= 0 where it penetrates, random base poses."""
    robot, term = paper_term
    rng = np.random.default_rng(3)
    n = robot.n_joints
    theta = rng.uniform(-np.pi / 2, np.pi / 2, (300, n))
    axis = rng.normal(size=(300, 3))
    angle = rng.uniform(0, 0.4, 300)
    quat = np.column_stack([np.cos(angle / 2), np.sin(angle / 2)[:, None] * axis
                            / np.linalg.norm(axis, axis=1, keepdims=True)])
    position = np.array([0.0, -0.3333, -3.0966]) + rng.uniform(-0.3, 0.3, (300, 3))
    rot = quaternion_wxyz_to_rotation(quat)
    proxy = term.environment_distances(theta[:, None], rot[:, None], position[:, None])[:, 0]
    exact = term.environment_check.distances(theta, position, quat)
    assert proxy.shape == exact.shape == (300, len(term.environment.pair_names))
    near = exact < 0.3
    assert near.sum() > 20 and (exact < 0).sum() > 0, "the sample does not test contact"
    assert np.all(proxy[exact >= 0] <= exact[exact >= 0] + 1e-9)
    assert np.all(proxy[exact < 0] <= 1e-9)
    # and not uselessly loose: the median slack of the near pairs is a few centimetres
    assert np.median((exact - proxy)[near & (exact >= 0)]) < 0.08


def test_the_dense_check_names_an_environment_pair_where_the_arm_is_inside_a_body(paper_term):
    robot, term = paper_term
    ball_centre = np.array([0.3, 0.9, 0.6])
    joints = np.zeros(robot.n_joints)
    q = robot.configuration([0, -0.3333, -3.0966], [1, 0, 0, 0], joints)
    ee = robot.ee_position(q)
    # move the base so the end effector sits at the ball's centre
    shifted = np.array([0, -0.3333, -3.0966]) + ball_centre - ee
    d = term.environment_check.distances(joints[None], shifted[None], [[1.0, 0, 0, 0]])[0]
    k = int(np.argmin(d))
    assert d[k] < -0.1
    assert term.environment_check.pair_names[k] == ("link6", "ball")


@pytest.mark.parametrize("ranking, metres, degrees", [(True, 5e-3, 1.5), (False, 5e-4, 0.15)])
def test_base_poses_between_rollout_steps_match_a_finer_rollout(ranking, metres, degrees):
    """Interpolated between the 8 (ranking) or 28 steps, against a 248-step rollout."""
    from planner.api import load_problem
    from planner.dynamics.rollout import Discretization, rollout

    problem = load_problem(CAPTURE)
    rng = np.random.default_rng(0)
    shape = rng.uniform(-1, 1, (3, problem.shape_dimension))
    # end joints of a moderate motion, fixed (not the IK's, which follows the client's pose)
    theta_f = rng.uniform(-1.2, 1.2, (3, problem.robot.n_joints))
    times = np.linspace(0, problem.trajectory.duration, 32)
    source = problem.ranking_problem if ranking else problem
    rot, pos = source.base_poses(shape, theta_f, times)
    fine = rollout(problem.robot, problem.trajectory, shape, problem.initial_rotation,
                   problem.task.base_position, Discretization(steps=31 * 8), record=True,
                   theta_final=theta_f)
    ref_rot, ref_pos = fine.rotation[:, ::8], fine.position[:, ::8]
    assert np.abs(ref_pos - ref_pos[:, :1]).max() > 0.01  # the base does move (cm)
    assert np.abs(pos - ref_pos).max() < metres
    angle = np.arccos(np.clip((np.einsum("ptij,ptij->pt", rot, ref_rot) - 1) / 2, -1, 1))
    assert np.degrees(angle.max()) < degrees


# ---------------------------------------------------------------------------------------------
# Bad input: exit 2, one error line, nothing written


BODY = '[[environment]]\nname = "client"\nposition = [0.7, 2.08, 0.17]\n'


@pytest.mark.parametrize("entry, words", [
    (BODY + 'box = [1, 1, 1]\nsphere = 0.5\n', ["exactly one of", "box and sphere"]),
    (BODY + 'box = [1, 1, 1]\ncolour = "red"\n', ["unknown key 'colour'", "valid keys"]),
    (BODY + 'urdf = "nowhere/client.urdf"\n', ["nowhere/client.urdf", "does not exist"]),
    (BODY + 'box = [1, 1, 1]\nquaternion_wxyz = [1.0, 0.1, 0.0, 0.0]\n', ["unit quaternion"]),
    (BODY + 'box = [1, 1, 1]\n' + BODY + 'sphere = 0.3\n', ["'client' is given twice"]),
    (BODY + 'box = [1, 0, 1]\n', ["box must be > 0"]),
    (BODY + 'cylinder = [0.3, -1]\n', ["cylinder", "> 0"]),
    (BODY + 'sphere = 0\n', ["sphere", "> 0"]),
    (BODY + 'box = [1, 1, 1]\n[task]\ntarget_frame = "client/handle"\n',
     ["no frame 'handle'", "primitive"]),
    (BODY + f'urdf = "{CLIENT}"\n[task]\ntarget_frame = "client/knob"\n',
     ["no frame 'knob'", "handle"]),
    (BODY + f'urdf = "{CLIENT}"\n[task]\ntarget_frame = "other/handle"\n',
     ["no [[environment]] body named 'other'"]),
    (BODY + f'urdf = "{CLIENT}"\n[task]\ntarget_frame = "client/handle"\n'
     'target_position = [0, 0, 0]\n', ["only one of"]),
])
def test_bad_environment_entries_are_one_error_line_and_nothing_written(tmp_path, capfd, entry,
                                                                        words):
    config = tmp_path / "bad.toml"
    config.write_text(entry)
    assert_bad_input(capfd, ["--config", str(config)], tmp_path / "out", *words)


def test_a_body_takes_arrays_and_refuses_booleans_and_strings():
    body = EnvironmentBody("b", np.array([1.0, 2.0, 3.0]), np.array([1.0, 0, 0, 0]),
                           box=np.array([1.0, 2.0, 3.0]))
    assert body.box == (1.0, 2.0, 3.0) and body.position.tolist() == [1.0, 2.0, 3.0]
    for bad in ([True, 0.0, 0.0], "0 0 0", np.array([True, False, True])):
        with pytest.raises(EnvironmentBodyError, match="position"):
            EnvironmentBody("b", bad, sphere=1.0)


def test_relative_urdf_is_relative_to_the_config_file(tmp_path):
    bodies = environment_from_tables([{"name": "c", "urdf": "../robots/client.urdf"}],
                                     ROOT / "configs")
    assert bodies[0].urdf == str(CLIENT)
    with pytest.raises(EnvironmentBodyError, match="does not exist"):
        environment_from_tables([{"name": "c", "urdf": "../robots/client.urdf"}], tmp_path)


# ---------------------------------------------------------------------------------------------
# Plans (slow)


def world_objects(urdf, robot_model, geometry_type=pin.GeometryType.COLLISION):
    """The client's collision objects in the inertial frame, from its URDF alone."""
    model = pin.buildModelFromUrdf(str(urdf))
    geometry = pin.buildGeomFromUrdf(model, str(urdf), geometry_type)
    data, gdata = model.createData(), pin.GeometryData(geometry)
    pin.updateGeometryPlacements(model, data, geometry, gdata, pin.neutral(model))
    return [(obj.name, obj.geometry, gdata.oMg[i].copy())
            for i, obj in enumerate(geometry.geometryObjects)]


def recheck(result: dict, samples: int = 2001):
    """Closest distance of every arm object to the client and to the satellite, with coal.

    The saved plan resampled at ``samples`` instants (planner.export's resampling of the
    saved coefficients and base rollout), the shapes from the URDFs through Pinocchio.
    """
    from planner.export.formats import resample

    robot = load_robot(result["robot"])
    duration = result["trajectory"]["t"][-1]
    motion = resample(result, (samples - 1) / duration, robot)
    assert motion.t.size >= samples
    arm_geometry = pin.buildGeomFromUrdf(robot.model, result["robot"], pin.GeometryType.COLLISION)
    body = result["environment"][0]
    pose = pin.SE3(quaternion_wxyz_to_rotation(np.asarray(body["quaternion_wxyz"])),
                   np.asarray(body["position"]))
    client_objects = [(n, g, pose * p) for n, g, p in world_objects(CLIENT, robot.model)]
    data, gdata = robot.model.createData(), pin.GeometryData(arm_geometry)
    to_client, to_satellite = np.inf, np.inf
    request, res = coal.DistanceRequest(), coal.DistanceResult()
    for theta, p, quat in zip(motion.positions, motion.base_position,
                              motion.base_quaternion_wxyz):
        q = robot.configuration(p, quat, theta)
        pin.updateGeometryPlacements(robot.model, data, arm_geometry, gdata, q)
        objects = arm_geometry.geometryObjects
        satellite = [k for k, o in enumerate(objects) if o.parentJoint == 1]
        for k, obj in enumerate(objects):
            if obj.parentJoint == 1:
                continue
            a = coal.Transform3s(gdata.oMg[k].rotation, gdata.oMg[k].translation)
            for _, shape, placement in client_objects:
                res.clear()
                d = coal.distance(obj.geometry, a, shape,
                                  coal.Transform3s(placement.rotation, placement.translation),
                                  request, res)
                to_client = min(to_client, d)
            if obj.parentJoint > 2:  # the links not mounted on the satellite
                for s in satellite:
                    res.clear()
                    d = coal.distance(obj.geometry, a, objects[s].geometry,
                                      coal.Transform3s(gdata.oMg[s].rotation,
                                                       gdata.oMg[s].translation), request, res)
                    to_satellite = min(to_satellite, d)
    return to_client, to_satellite, motion


@pytest.mark.slow
def test_capture_plans_the_grasp_clear_of_the_client_and_the_satellite(tmp_path, capfd):
    out = tmp_path / "capture"
    code = main(["--config", str(CAPTURE), "--out", str(out), "--quiet"])
    err = capfd.readouterr().err
    assert code == 0, err
    result = json.loads((out / "result.json").read_text())
    assert result["collision_free"] and result["warnings"] == []
    clearance = result["clearance"]
    to_client, to_satellite, motion = recheck(result)
    assert to_client >= clearance, f"{1e3 * to_client:.1f} mm from the client"
    assert to_satellite >= clearance, f"{1e3 * to_satellite:.1f} mm from the satellite"
    # the end effector ends on the handle (position: exact reach)
    robot = load_robot(result["robot"])
    q = robot.configuration(motion.base_position[-1], motion.base_quaternion_wxyz[-1],
                            motion.positions[-1])
    task = load_settings(CAPTURE).task
    assert np.linalg.norm(robot.ee_position(q) - task.target_position) < 1e-6
    # and in the handle's orientation (Pinocchio's frame, from the saved base pose and joints)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    turn = data.oMf[robot.ee_frame_id].rotation.T @ quaternion_wxyz_to_rotation(
        task.target_orientation_wxyz)
    assert np.linalg.norm(pin.log3(turn)) < 1e-6
    # the base attitude restored as the default plan restores it
    assert result["base_error"]["attitude_deg"] <= 0.001


@pytest.mark.slow
def test_a_target_inside_the_client_is_flagged_with_one_warning(tmp_path, capfd):
    config = tmp_path / "inside.toml"
    config.write_text(f"""
[[environment]]
name = "client"
urdf = "{CLIENT}"
position = [0.7, 2.08, 0.17]

[task]
target_position = [0.5, 1.6, 0.17]   # 0.27 m inside the bus's face
""")
    out = tmp_path / "inside"
    code = main(["--config", str(config), "--out", str(out), "--generations", "2", "--quiet"])
    err = capfd.readouterr().err
    assert code == 3, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: ") and "client/bus" in lines[0]
    result = json.loads((out / "result.json").read_text())
    assert result["collision_free"] is False
    assert result["collision"]["pair"][1] == "client/bus"
    assert result["collision"]["min_distance"] < 0


def test_com_in_base_is_the_kinematics_com_without_its_jacobians():
    from planner.model.kinematics import arm_kinematics, com_in_base

    robot = load_robot(PAPER_URDF)
    theta = np.random.default_rng(1).uniform(-2, 2, (40, robot.n_joints))
    expected = arm_kinematics(robot, theta, with_base=False).com
    assert np.abs(expected - expected[0]).max() > 0.01  # the CoM does move with the joints
    assert com_in_base(robot, theta) == pytest.approx(expected, abs=1e-12)
