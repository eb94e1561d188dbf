"""The paper's URDF against Tables I and II, the loader, and the mounted standard arms."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_BASE_POSITION

from planner.core.errors import RobotDescriptionError
from planner.model.mount import compose_urdf, mount_arm
from planner.model.robot import load_robot

L = dict(l0=4.0, l1=0.2, l2=0.3, l3=1.0, l4=1.0, l5=0.3, l6=0.2)
# Table I: mass, Ixx = Iyy, Izz (l1's printed Ixx 0.168 is read as 0.0168, see robots/README.md)
TABLE_I = [(4.239, 0.0168, 0.0009), (6.3585, 0.0517, 0.0013), (21.195, 1.7804, 0.0044),
           (21.195, 1.7804, 0.0044), (6.3585, 0.0517, 0.0013), (4.239, 0.0168, 0.0009)]


def modified_dh(alpha, a, d, theta):
    """Craig's T_{i-1,i} = RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0, a],
                     [st * ca, ct * ca, -sa, -sa * d],
                     [st * sa, ct * sa, ca, ca * d],
                     [0, 0, 0, 1]])


def table_ii(theta):
    """Frames 1..6 and e of Table II in the base frame."""
    rows = [(0, 0, L["l0"] / 2 + L["l1"], np.pi / 2 + theta[0]),
            (-np.pi / 2, 0, 0, theta[1]),
            (np.pi / 2, 0, L["l2"] + L["l3"], theta[2]),
            (-np.pi / 2, 0, 0, theta[3]),
            (0, L["l4"], 0, theta[4]),
            (-np.pi / 2, 0, 0, theta[5]),
            (0, 0, L["l5"] + L["l6"], 0)]
    frames, t = [], np.eye(4)
    for row in rows:
        t = t @ modified_dh(*row)
        frames.append(t)
    return frames


def test_forward_kinematics_matches_table_ii(paper_robot, rng):
    model = paper_robot.model
    data = model.createData()
    for _ in range(20):
        theta = rng.uniform(-np.pi, np.pi, 6)
        q = paper_robot.configuration([0, 0, 0], [1, 0, 0, 0], theta)
        pin.framesForwardKinematics(model, data, q)
        frames = table_ii(theta)
        for i in range(6):
            placement = data.oMi[model.getJointId(f"joint{i + 1}")]
            np.testing.assert_allclose(placement.homogeneous, frames[i], atol=1e-12)
        np.testing.assert_allclose(data.oMf[paper_robot.ee_frame_id].homogeneous, frames[6],
                                   atol=1e-12)


def test_initial_end_effector_is_paper_p_e0(paper_robot):
    q = paper_robot.configuration(PAPER_BASE_POSITION, [1, 0, 0, 0], np.zeros(6))
    np.testing.assert_allclose(paper_robot.ee_position(q), [0, 0.6666, -0.0966], atol=1e-4)


def test_masses_and_inertias_match_table_i(paper_robot):
    inertias = paper_robot.model.inertias
    assert inertias[1].mass == pytest.approx(500.0)
    np.testing.assert_allclose(inertias[1].inertia, np.diag([1166.7, 1166.7, 166.7]))
    np.testing.assert_allclose(inertias[1].lever, 0.0)
    for i, (mass, ixx, izz) in enumerate(TABLE_I, start=2):
        assert inertias[i].mass == pytest.approx(mass)
        # the cylinder's principal moments, whatever the link frame's orientation
        np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(inertias[i].inertia)),
                                   np.sort([izz, ixx, ixx]), rtol=1e-12)
    assert paper_robot.total_mass == pytest.approx(500 + 2 * (4.239 + 6.3585 + 21.195))


def test_link_centres_of_mass_are_the_segment_midpoints(paper_robot):
    """Each link's CoM lies at the middle of its segment of the Table II chain (at Theta = 0)."""
    model = paper_robot.model
    data = model.createData()
    q = paper_robot.configuration([0, 0, 0], [1, 0, 0, 0], np.zeros(6))
    pin.forwardKinematics(model, data, q)
    com = [data.oMi[i].act(model.inertias[i].lever) for i in range(2, 8)]
    # segments along the chain at Theta = 0 (base frame): see robots/README.md
    expected = [[0, 0, 2.1], [0, 0, 2.35], [0, 0, 3.0], [0, 0.5, 3.5], [0, 1.0, 3.35],
                [0, 1.0, 3.1]]
    np.testing.assert_allclose(com, expected, atol=1e-12)


def test_joint_limits_come_from_the_urdf(paper_robot):
    np.testing.assert_allclose(paper_robot.lower, -3.14159265359)
    np.testing.assert_allclose(paper_robot.upper, 3.14159265359)
    assert paper_robot.joint_names == tuple(f"joint{i}" for i in range(1, 7))


@pytest.mark.parametrize("text, match", [
    ("<robot", "not valid XML"),
    ("<notrobot/>", "expected <robot>"),
    ('<robot name="r"><link name="a"/></robot>', "no movable joint"),
])
def test_bad_urdf_is_a_clear_error(tmp_path, text, match):
    path = tmp_path / "r.urdf"
    path.write_text(text)
    with pytest.raises(RobotDescriptionError, match=match):
        load_robot(path)


def test_continuous_joint_is_rejected(tmp_path):
    path = tmp_path / "c.urdf"
    path.write_text(compose_urdf("ur5").replace('name="elbow_joint" type="revolute"',
                                                'name="elbow_joint" type="continuous"'))
    with pytest.raises(RobotDescriptionError, match="elbow_joint.*continuous"):
        load_robot(path)


def test_missing_urdf_and_unknown_frame(tmp_path, paper_robot):
    with pytest.raises(RobotDescriptionError, match="not found"):
        load_robot(tmp_path / "nope.urdf")
    with pytest.raises(RobotDescriptionError, match="no frame 'tool'.*end_effector"):
        load_robot(paper_robot.urdf_path, ee_frame="tool")


@pytest.mark.parametrize("name, joints", [("ur5", 6), ("panda", 7)])
def test_mounted_arms_load(tmp_path, name, joints):
    path = mount_arm(name, tmp_path)
    assert path.parent == tmp_path and path.is_file()
    robot = load_robot(path)
    assert robot.n_joints == joints
    assert robot.base_link == "satellite"
    # Pinocchio lumps the arm's fixed base link into the satellite body
    import xml.etree.ElementTree as ET
    masses = [float(m.get("value")) for m in ET.parse(path).getroot().iter("mass")]
    assert robot.total_mass == pytest.approx(sum(masses))
    assert 500.0 < robot.model.inertias[1].mass < 510.0
    # every mesh the composed URDF refers to resolves through the package folders
    from planner.model.robot import package_dirs
    models = pin.buildModelsFromUrdf(str(path), package_dirs=package_dirs(),
                                     root_joint=pin.JointModelFreeFlyer())
    visual = models[2]
    assert visual.ngeoms > 0
    meshes = [g.meshPath for g in visual.geometryObjects
              if g.meshPath.endswith((".dae", ".stl", ".obj"))]
    assert len(meshes) >= joints
    for mesh in meshes:
        assert Path(mesh).is_file(), mesh


_LINK1_COLLISION = ('<collision>\n      <origin xyz="0 0 -0.1" rpy="0 0 0"/>\n'
                    '      <geometry><cylinder radius="0.05" length="0.2"/></geometry>\n'
                    '    </collision>')


def _paper_with_link1_collision(tmp_path, replacement: str) -> Path:
    from conftest import PAPER_URDF
    text = PAPER_URDF.read_text()
    assert text.count(_LINK1_COLLISION) == 1
    path = tmp_path / "hostile.urdf"
    path.write_text(text.replace(_LINK1_COLLISION, replacement))
    return path


HOSTILE_COLLISIONS = [
    ('<collision><geometry><cylinder radius="nan" length="0.2"/></geometry></collision>',
     "cylinder radius=\"nan\""),
    ("<collision></collision>", "0 <geometry>"),
    ("<collision><geometry></geometry></collision>", "0 shapes"),
    ('<collision><geometry><box size="-0.1 0.1 0.2"/></geometry></collision>',
     "box size=\"-0.1 0.1 0.2\""),
    ('<collision><geometry><box size="0.1 0.1"/></geometry></collision>', "need 3 numbers"),
    ('<collision><geometry><sphere radius="0"/></geometry></collision>', "sphere radius"),
    ('<collision><geometry><cylinder radius="0.05"/></geometry></collision>',
     "cylinder length=\"None\""),
    ('<collision><geometry><capsule radius="0.05" length="0.2"/></geometry></collision>',
     "<capsule>"),
    ('<collision><geometry><mesh filename=""/></geometry></collision>', "without a filename"),
    ('<collision><geometry><sphere radius="0.1"/><sphere radius="0.1"/></geometry></collision>',
     "2 shapes"),
    ('<collision><origin xyz="0 0 inf"/><geometry><sphere radius="0.1"/></geometry></collision>',
     "origin xyz"),
]


@pytest.mark.parametrize("collision, match", HOSTILE_COLLISIONS)
def test_a_collision_urdfdom_would_drop_or_keep_degenerate_is_refused(tmp_path, capfd,
                                                                       collision, match):
    path = _paper_with_link1_collision(tmp_path, collision)
    with pytest.raises(RobotDescriptionError, match="link 'link1'") as info:
        load_robot(path)
    assert match in str(info.value)
    assert capfd.readouterr().err == ""  # urdfdom never saw it


def test_a_visual_urdfdom_cannot_parse_is_refused(tmp_path, capfd):
    """urdfdom drops the link's collisions with a visual it cannot parse."""
    from conftest import PAPER_URDF
    path = tmp_path / "visual.urdf"
    path.write_text(PAPER_URDF.read_text().replace('radius="0.05" length="0.2"',
                                                   'radius="nan" length="0.2"', 1))
    with pytest.raises(RobotDescriptionError, match="<visual> 1 of link 'link1'"):
        load_robot(path)
    assert capfd.readouterr().err == ""


def test_a_collision_urdfdom_did_not_read_is_an_error_not_an_unchecked_link(
        tmp_path, capfd, monkeypatch):
    """The count check behind the XML checks: what urdfdom lost is named, its C++ lines kept."""
    from conftest import PAPER_URDF

    from planner.collision.geometry import build_collision_model
    from planner.model import validation
    monkeypatch.setattr(validation, "check_collisions", lambda link, path: None)
    path = tmp_path / "visual.urdf"
    path.write_text(PAPER_URDF.read_text().replace('radius="0.05" length="0.2"',
                                                   'radius="nan" length="0.2"', 1))
    robot = load_robot(path)
    capfd.readouterr()
    with pytest.raises(RobotDescriptionError,
                       match=r"link 'link1' .* 1 <collision> elements but 0 were read "
                             r"\(radius \[nan\] is not a valid float\)"):
        build_collision_model(robot)
    assert capfd.readouterr().err == ""


def test_the_cli_refuses_a_degenerate_collision_in_one_line(tmp_path, capfd):
    from planner.cli.solve import main
    path = _paper_with_link1_collision(tmp_path, HOSTILE_COLLISIONS[0][0])
    out = tmp_path / "out"
    code = main(["--robot", str(path), "--out", str(out), "--quiet", "--generations", "0"])
    err = capfd.readouterr().err
    assert code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and "link1" in err
    assert not out.exists()
