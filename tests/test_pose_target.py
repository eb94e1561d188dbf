"""Pose targets: ``[task] target_orientation_wxyz``, exact reach of the whole pose, IK branches.

The errors a plan ends with are recomputed here with Pinocchio alone (frame placement at the saved
final base pose and joints), never with the planner's kinematics; the orientation error is the
angle of ``R_e R_t^T`` (``pin.log3``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from planner.cli.solve import main
from planner.config.assemble import robot_from_settings, run_from_settings
from planner.config.files import load_settings
from planner.core.errors import TaskError
from planner.core.lie import (
    exp_se3,
    left_jacobian_inverse,
    quaternion_wxyz_to_rotation,
    rotation_to_quaternion_wxyz,
    rotation_vector,
)
from planner.model.ik import fixed_base_ik, ik_branches, inner_limits, same_branch, solve_ik
from planner.model.kinematics import arm_kinematics, orientation_jacobian, orientation_residual
from planner.problem.task import Task

ROOT = Path(__file__).resolve().parent.parent
ARMS = ("paper", "ur5", "panda")


def _ee_pose(robot, base_position, base_quaternion, joints):
    """Pinocchio's end-effector placement (R (3, 3), p (3,)) in the inertial frame."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data,
                                robot.configuration(base_position, base_quaternion, joints))
    placement = data.oMf[robot.ee_frame_id]
    return placement.rotation.copy(), placement.translation.copy()


def _pose_errors(robot, base_position, base_quaternion, joints, target, target_quat):
    """(position error [m], orientation error [rad]) of the end effector, by Pinocchio."""
    rot, pos = _ee_pose(robot, base_position, base_quaternion, joints)
    turn = rot @ quaternion_wxyz_to_rotation(target_quat).T
    return float(np.linalg.norm(pos - target)), float(np.linalg.norm(pin.log3(turn)))


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    """(name, settings, robot, target quaternion): the config's target position, in the
    orientation the end effector has there at the IK solution nearest Theta_0 (reachable)."""
    name = request.param
    settings = load_settings(robot=None if name == "paper" else name)
    robot = robot_from_settings(settings)
    task = settings.task
    ik = solve_ik(robot, task.target_position, task.base_position, task.base_quaternion_wxyz,
                  task.joint_initial)
    rot, _ = _ee_pose(robot, task.base_position, task.base_quaternion_wxyz, ik.joints)
    return name, settings, robot, rotation_to_quaternion_wxyz(rot)


def _pose_config(tmp_path: Path, name: str, quat, extra: str = "") -> Path:
    """configs/<arm>.toml with ``target_orientation_wxyz`` added (paths made absolute)."""
    text = (ROOT / "configs" / f"{name}.toml").read_text()
    text = text.replace('"../robots/', f'"{ROOT / "robots"}/')
    text = text.replace("[task]\n", f"[task]\ntarget_orientation_wxyz = {list(map(float, quat))}"
                        "\n", 1)
    path = tmp_path / f"{name}_pose.toml"
    path.write_text(text + extra)
    return path


# -- the pieces ----------------------------------------------------------------------------------

def test_left_jacobian_inverse_is_the_change_of_the_log(rng):
    """log(exp(w h) exp(phi)) = phi + J_l^-1(phi) w h + O(h^2), small and large angles."""
    for scale in (1e-6, 0.3, 2.5):
        phi = rng.normal(size=3)
        phi *= scale / np.linalg.norm(phi)
        w, h = rng.normal(size=3), 1e-6
        turned = exp_se3(np.r_[0, 0, 0, w * h])[0] @ exp_se3(np.r_[0, 0, 0, phi])[0]
        change = (rotation_vector(turned) - phi) / h
        np.testing.assert_allclose(change, left_jacobian_inverse(phi) @ w, atol=1e-5)


def test_orientation_and_its_jacobian_match_pinocchio(arm, rng):
    """The end effector's attitude and angular Jacobian (base at the identity) are Pinocchio's,
    and the orientation error's Jacobian is its finite difference."""
    _, _, robot, _ = arm
    lo, hi = inner_limits(robot)
    theta = rng.uniform(lo, hi, (4, robot.n_joints))
    kin = arm_kinematics(robot, theta, with_base=False, with_orientation=True)
    data = robot.model.createData()
    for row, rot, jac in zip(theta, kin.ee_rotation, kin.ee_angular_jacobian):
        q = robot.configuration(np.zeros(3), [1.0, 0, 0, 0], row)
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        np.testing.assert_allclose(rot, data.oMf[robot.ee_frame_id].rotation, atol=1e-12)
        ref = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id,
                                   pin.LOCAL_WORLD_ALIGNED)[3:, 6:]
        np.testing.assert_allclose(jac, ref, atol=1e-12)
    base = exp_se3(np.r_[0, 0, 0, rng.normal(size=3)])[0]
    target = exp_se3(np.r_[0, 0, 0, rng.normal(size=3)])[0]
    error = orientation_residual(base, kin.ee_rotation, target)
    jac = orientation_jacobian(error, base @ kin.ee_angular_jacobian)
    h, step = 1e-6, rng.normal(size=robot.n_joints)
    moved = arm_kinematics(robot, theta + h * step, with_base=False, with_orientation=True)
    change = (orientation_residual(base, moved.ee_rotation, target) - error) / h
    np.testing.assert_allclose(change, jac @ step, atol=1e-4)


def test_fixed_base_pose_ik_reaches_a_known_pose(arm, rng):
    """From seeds near a configuration, the batched IK ends on its pose to 1e-10 (Pinocchio)."""
    _, settings, robot, _ = arm
    task = settings.task
    lo, hi = inner_limits(robot)
    known = np.clip(task.joint_initial + 0.4 * np.sin(np.arange(robot.n_joints) + 1.0), lo, hi)
    rot, pos = _ee_pose(robot, task.base_position, task.base_quaternion_wxyz, known)
    seeds = known + rng.normal(scale=0.2, size=(5, robot.n_joints))
    theta = fixed_base_ik(robot, pos, quaternion_wxyz_to_rotation(task.base_quaternion_wxyz),
                          task.base_position, seeds, lo, hi, target_rotation=rot, iterations=200)
    quat = rotation_to_quaternion_wxyz(rot)
    for row in theta:
        dp, dr = _pose_errors(robot, task.base_position, task.base_quaternion_wxyz, row, pos, quat)
        assert dp < 1e-10 and dr < 1e-10


def test_ik_branches_of_a_six_dof_pose(arm):
    """A 6-DoF arm: finitely many branches, each on the pose (Pinocchio), pairwise distinct
    modulo 2 pi, the known configuration's among them; the count does not grow with starts."""
    name, settings, robot, _ = arm
    if robot.n_joints != 6:
        pytest.skip("a redundant arm's solutions are manifolds, not branches")
    task = settings.task
    known = task.joint_initial + 0.4 * np.sin(np.arange(robot.n_joints) + 1.0)
    rot, pos = _ee_pose(robot, task.base_position, task.base_quaternion_wxyz, known)
    quat = rotation_to_quaternion_wxyz(rot)
    base = (task.base_position, task.base_quaternion_wxyz)
    found = ik_branches(robot, pos, quat, *base)
    assert 2 <= len(found) <= 16
    for b in found:
        assert max(_pose_errors(robot, *base, b, pos, quat)) < 1e-8
    for i in range(len(found)):
        assert not any(same_branch(robot, found[i], found[j]) for j in range(i))
    assert any(same_branch(robot, known, b, 1e-6) for b in found)
    assert len(ik_branches(robot, pos, quat, *base, starts=512, seed=1)) == len(found)


def test_exact_reach_of_the_pose_from_random_seeds(arm, rng):
    """problem.evaluate: every converged row's end effector is on the pose from the base pose its
    own rollout returns (Pinocchio), and most random seeds converge (the branch fallback)."""
    name, settings, robot, quat = arm
    problem = run_from_settings(settings, robot, target_orientation_wxyz=quat)[0]
    x = rng.uniform(problem.box_lower, problem.box_upper, (24, problem.dimension))
    x[0] = problem.start_point()
    ev = problem.evaluate(x)
    on = np.flatnonzero(ev.reach_miss <= problem.reach_tolerance)
    assert on.size >= 12 and 0 in on  # without the branch fallback about a quarter (paper arm)
    target = problem.task.target_position
    for i in on:
        quat_f = rotation_to_quaternion_wxyz(ev.base_rotation[i])
        dp, dr = _pose_errors(robot, ev.base_position[i], quat_f, ev.theta_final[i], target,
                              quat)
        assert dp < 1e-8 and dr < 1e-8


def test_redundant_direction_of_the_panda(rng):
    """7 DoF: seeds along the self-motion give plans on the pose with distinct Theta_d and
    distinct final base attitudes (a direction left for the base); a 6-DoF arm's seeds near
    one solution give the same Theta_d."""
    for name in ("panda", "ur5"):
        settings = load_settings(robot=name)
        robot = robot_from_settings(settings)
        task = settings.task
        ik = solve_ik(robot, task.target_position, task.base_position, task.base_quaternion_wxyz,
                      task.joint_initial)
        rot, _ = _ee_pose(robot, task.base_position, task.base_quaternion_wxyz, ik.joints)
        problem = run_from_settings(settings, robot,
                                    target_orientation_wxyz=rotation_to_quaternion_wxyz(rot))[0]
        x = np.tile(problem.start_point(), (2, 1))
        m = problem.shape_dimension
        x[1, m:] += 0.15 * np.sign(np.sin(np.arange(robot.n_joints) + 1.0))
        ev = problem.evaluate(x)
        assert np.all(ev.reach_miss <= problem.reach_tolerance)
        apart = np.max(np.abs(ev.theta_final[0] - ev.theta_final[1]))
        turn = rotation_vector(ev.base_rotation[0] @ ev.base_rotation[1].T)
        if name == "panda":
            assert apart > 1e-3 and np.linalg.norm(turn) > 1e-6
        else:
            assert apart < 1e-6


# -- bad input -----------------------------------------------------------------------------------

def test_task_checks_the_orientation():
    base = dict(base_position=[0, 0, 0], base_quaternion_wxyz=[1, 0, 0, 0],
                joint_initial=np.zeros(6), target_position=[1, 0, 0])
    task = Task(**base, target_orientation_wxyz=[2e-7 + 1.0, 0, 0, 0])
    assert np.linalg.norm(task.target_orientation_wxyz) == pytest.approx(1.0, abs=1e-15)
    for bad, words in (([1.0, 0.1, 0, 0], "unit quaternion"), ([1.0, 0, 0], "4 values"),
                       ([0, 0, 0, 0], "unit quaternion"), ([1.0, np.nan, 0, 0], "finite")):
        with pytest.raises(TaskError, match=words):
            Task(**base, target_orientation_wxyz=bad)
    with pytest.raises(TaskError, match="reach = 'exact'"):
        Task(**base, target_orientation_wxyz=[1, 0, 0, 0], reach="paper")
    with pytest.raises(TaskError, match="nearest"):
        Task(**base, target_orientation_wxyz=[1, 0, 0, 0], target_ik="min_base_offset")
    joints = dict(base, target_position=None, target_joints=np.full(6, 0.1))
    with pytest.raises(TaskError, match="give a target_position"):
        Task(**joints, target_orientation_wxyz=[1, 0, 0, 0])


def test_position_only_problem_is_unchanged(paper_problem):
    """Without an orientation: three residuals, no branches, 4 columns of path_values."""
    assert paper_problem.target_rotation is None and paper_problem.pose_branches is None
    y = np.concatenate([paper_problem.trajectory.neutral_shape(), paper_problem.ik.joints])
    assert paper_problem.path_values(y[None]).shape == (1, 4)


@pytest.mark.slow
@pytest.mark.parametrize("value, words", [("[1.0, 0.1, 0.0, 0.0]", "unit quaternion"),
                                          ("[1.0, 0.0, 0.0]", "4 numbers"),
                                          ('"north"', "list of numbers")])
def test_bad_quaternion_exit_2(tmp_path, capfd, value, words):
    config = tmp_path / "bad.toml"
    config.write_text(f"[task]\ntarget_orientation_wxyz = {value}\n")
    out = tmp_path / "out"
    code = main(["--config", str(config), "--out", str(out), "--quiet", "--generations", "1"])
    err = capfd.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: ") and words in err[0]
    assert "target_orientation_wxyz" in err[0]
    assert not out.exists()


# -- whole plans ---------------------------------------------------------------------------------

def _plan(tmp_path, config: Path, generations: int = 2) -> tuple:
    out = tmp_path / "out"
    code = main(["--config", str(config), "--out", str(out), "--quiet", "--workers", "1",
                 "--generations", str(generations)])
    return code, json.loads((out / "result.json").read_text())


def _saved_errors(robot, doc) -> tuple:
    """The pose errors of the saved motion's last state, recomputed with Pinocchio."""
    traj = doc["trajectory"]
    return _pose_errors(robot, traj["base_position"][-1], traj["base_quaternion_wxyz"][-1],
                        traj["joints"][-1], np.array(doc["ee_target"]),
                        doc["ee_target_orientation_wxyz"])


@pytest.mark.slow
def test_pose_plans_reach_exactly(arm, tmp_path, capfd):
    """The paper arm, the UR5 and the Panda: exit 0, the saved motion ends on the pose."""
    name, _, robot, quat = arm
    code, doc = _plan(tmp_path, _pose_config(tmp_path, name, quat))
    assert code == 0, capfd.readouterr().err
    dp, dr = _saved_errors(robot, doc)
    assert dp <= 1e-6 and dr <= 1e-6
    assert doc["reached"] and doc["warnings"] == []
    assert doc["ee_orientation_error_deg"] == pytest.approx(np.degrees(dr), abs=1e-9)
    np.testing.assert_allclose(doc["ee_target_orientation_wxyz"], quat, atol=1e-12)
    branches = doc["ik_branches"]
    assert branches["redundancy"] == robot.n_joints - 6
    if robot.n_joints == 6:  # the plan's Theta_d is one of the branches at its final base pose
        assert branches["initial_base"] >= 1 and branches["kept"] is not None
    else:
        assert branches["final_base"] is None


@pytest.mark.slow
def test_pose_with_bspline_and_attitude_stage(tmp_path, capfd):
    """configs/paper_bspline.toml with attitude_tolerance_deg = 0.001: pose and attitude held."""
    settings = load_settings()
    robot = robot_from_settings(settings)
    task = settings.task
    ik = solve_ik(robot, task.target_position, task.base_position, task.base_quaternion_wxyz,
                  task.joint_initial)
    quat = rotation_to_quaternion_wxyz(
        _ee_pose(robot, task.base_position, task.base_quaternion_wxyz, ik.joints)[0])
    extra = (ROOT / "configs" / "paper_bspline.toml").read_text()
    config = _pose_config(tmp_path, "paper", quat, "\n" + extra)
    text = config.read_text().replace("[objective]\n", "[objective]\nattitude_tolerance_deg = "
                                      "0.001\n", 1)
    config.write_text(text)
    code, doc = _plan(tmp_path, config, generations=1)
    assert code == 0, capfd.readouterr().err
    assert doc["trajectory_family"]["kind"] == "bspline"
    assert doc["base_error"]["attitude_deg"] <= 0.001
    dp, dr = _saved_errors(robot, doc)
    assert dp <= 1e-6 and dr <= 1e-6


@pytest.mark.slow
def test_unreachable_pose_is_flagged(tmp_path, capfd):
    """A reachable position in an orientation no IK branch attains: exit 3, one warning line,
    result written (not reached, no branch)."""
    quat = [-0.446269, -0.802458, -0.395245, 0.026207]
    config = _pose_config(tmp_path, "paper", quat)
    code, doc = _plan(tmp_path, config)
    err = capfd.readouterr().err.splitlines()
    assert code == 3
    assert len(err) == 1 and err[0].startswith("warning: ") and "target pose" in err[0]
    assert not doc["reached"] and doc["ik_branches"]["initial_base"] == 0
    dp, dr = _saved_errors(robot_from_settings(load_settings()), doc)
    assert max(dp, dr) > 1e-6
    assert doc["ee_orientation_error_deg"] == pytest.approx(np.degrees(dr), abs=1e-9)


def test_config_layers_and_keyword_changes(tmp_path):
    """The key reads from a config; a later layer's target_joints drops it (and the position);
    a changed target_position keeps it (the pose moves), target_joints drops it."""
    config = tmp_path / "pose.toml"
    config.write_text("[task]\ntarget_orientation_wxyz = [0.0, 1.0, 0.0, 0.0]\n")
    settings = load_settings(config)
    np.testing.assert_array_equal(settings.task.target_orientation_wxyz, [0, 1, 0, 0])
    joints = load_settings(config, overrides={"task": {"target_joints": [0.1] * 6}})
    assert joints.task.target_orientation_wxyz is None and joints.task.target_position is None
    robot = robot_from_settings(settings)
    moved = run_from_settings(settings, robot, target_position=[0.69, 1.14, 0.17])[0]
    np.testing.assert_array_equal(moved.task.target_orientation_wxyz, [0, 1, 0, 0])
    given = run_from_settings(settings, robot, target_joints=[0.1] * 6)[0]
    assert given.task.target_orientation_wxyz is None and given.target_rotation is None
