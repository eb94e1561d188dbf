"""The compiled end-effector and CoM kinematics against Pinocchio, on every arm."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import PAPER_URDF
from test_proxy_kernel import odd_joints_urdf

from planner.model.chain import chain_arrays, robot_chain
from planner.model.kinematics import arm_kinematics, pinocchio_kinematics
from planner.model.kinematics_kernel import joint_placements
from planner.model.mount import mount_arm
from planner.model.robot import load_robot


@pytest.fixture(scope="module", params=["paper", "ur5", "panda", "odd joints"])
def robot(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(request.param.replace(" ", "_"))
    urdf = {"paper": lambda: PAPER_URDF, "odd joints": lambda: odd_joints_urdf(folder)}.get(
        request.param, lambda: mount_arm(request.param, folder))()
    return load_robot(urdf)


def test_the_kernel_covers_every_shipped_arm(robot):
    assert chain_arrays(robot.model, robot.ee_frame_id) is not None


@pytest.mark.parametrize("with_com", [True, False])
def test_compiled_kinematics_equal_pinocchio(robot, with_com):
    lower, upper = np.maximum(robot.lower, -3), np.minimum(robot.upper, 3)
    theta = np.random.default_rng(3).uniform(lower, upper, (200, robot.n_joints))
    fast = arm_kinematics(robot, theta, with_base=True, with_com=with_com)
    ref = pinocchio_kinematics(robot, theta, True, with_com)
    for name in ("ee", "ee_jacobian", "com", "com_jacobian", "base_angular"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-12,
                                   err_msg=name)
    assert np.abs(ref.ee_jacobian).max() > 0.1 and (not with_com or np.abs(ref.com).max() > 0)


def test_a_model_changed_in_place_is_followed(robot):
    theta = np.zeros((1, robot.n_joints))
    before = arm_kinematics(robot, theta, with_base=False).com
    inertia = robot.model.inertias[robot.model.njoints - 1]
    inertia.mass = inertia.mass * 4.0
    robot.model.inertias[robot.model.njoints - 1] = inertia
    try:
        after = arm_kinematics(robot, theta, with_base=False).com
        np.testing.assert_allclose(after, pinocchio_kinematics(robot, theta, False, True).com,
                                   atol=1e-12)
        assert np.abs(after - before).max() > 1e-6
    finally:
        inertia.mass = inertia.mass / 4.0
        robot.model.inertias[robot.model.njoints - 1] = inertia


def test_base_angular_rows_are_those_of_the_full_base_jacobian(robot):
    # the reach's 3x3 solve against I_G alone must equal the angular rows of -A_b^-1 A_m solved
    # in full (eq. (2.15)); it would not if A_b's angular rows had a linear block
    from planner.model.coupling import base_jacobian

    lower, upper = np.maximum(robot.lower, -3), np.minimum(robot.upper, 3)
    theta = np.random.default_rng(5).uniform(lower, upper, (40, robot.n_joints))
    fast = arm_kinematics(robot, theta).base_angular
    ref = np.array([base_jacobian(robot, row)[3:] for row in theta])
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-12)
    assert np.abs(ref).max() > 1e-3


def test_joint_placements_equal_pinocchio(robot):
    # more states than a block, and a last block that is not full
    lower, upper = np.maximum(robot.lower, -3), np.minimum(robot.upper, 3)
    theta = np.random.default_rng(7).uniform(lower, upper, (45, robot.n_joints))
    rot, pos = joint_placements(robot_chain(robot), theta)
    data = robot.model.createData()
    for b in range(len(theta)):
        pin.forwardKinematics(robot.model, data, robot.configuration([0, 0, 0], [1, 0, 0, 0],
                                                                     theta[b]))
        for j in range(robot.model.njoints):
            np.testing.assert_allclose(rot[b, j], data.oMi[j].rotation, rtol=0, atol=1e-12)
            np.testing.assert_allclose(pos[b, j], data.oMi[j].translation, rtol=0, atol=1e-12)
    assert np.abs(pos[:, -1]).max() > 0.1


def test_a_model_the_chain_does_not_cover_is_named():
    from planner.model.chain import unsupported_joint

    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    model.addJoint(1, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert chain_arrays(model) is None
    assert "JointModelSpherical" in unsupported_joint(model)


def test_ee_residual_is_the_inertial_end_effector_less_the_target(robot):
    from planner.core.lie import rotation_to_quaternion_wxyz
    from planner.model.kinematics import ee_residual

    rng = np.random.default_rng(11)
    lower, upper = np.maximum(robot.lower, -3), np.minimum(robot.upper, 3)
    theta = rng.uniform(lower, upper, (6, robot.n_joints))
    rotations = np.array([pin.exp3(rng.normal(size=3)) for _ in theta])
    positions, target = rng.normal(size=(6, 3)), rng.normal(size=3)
    ee = arm_kinematics(robot, theta, with_base=False, with_com=False).ee
    per_row = ee_residual(rotations, positions, ee, target)
    for b in range(len(theta)):
        q = robot.configuration(positions[b], rotation_to_quaternion_wxyz(rotations[b]), theta[b])
        np.testing.assert_allclose(per_row[b] + target, robot.ee_position(q), rtol=0, atol=1e-12)
        shared = ee_residual(rotations[b], positions[b], ee[b:b + 1], target)
        np.testing.assert_allclose(shared[0], per_row[b], rtol=0, atol=1e-14)
    assert np.abs(per_row).max() > 0.1
