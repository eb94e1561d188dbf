"""Pose targets: IK branches, seed coverage and the cost of a pose: ``python -m bench.pose``.

For each arm (the paper's, ``ur5``, ``panda``) the pose target is the config's target position in
the orientation the end effector has there at the IK solution nearest Theta_0 (reachable by
construction; tests/test_pose_target.py plans the same poses). Printed per arm:

- the pose's IK branches with the base at its initial pose (:func:`planner.model.ik.ik_branches`)
  from 256 starts (what the planner uses) and from 4096 (does the count grow?);
- of uniform seeds of Theta_d in the joint box (as the swarm draws them), the share whose
  kinematic IK alone converges, and the share on the pose after exact reach with the branch
  fallback (``PlanningProblem.pose_branches``), on the swarm's ranking rollout;
- the time of ``problem.objective`` for those rows, pose target against position target, as a
  ratio measured in one run (median of repeats).

``--quick``: the paper arm only, fewer rows and repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from planner.config.assemble import robot_from_settings, run_from_settings
from planner.config.files import load_settings
from planner.core.lie import rotation_to_quaternion_wxyz
from planner.model.ik import fixed_base_ik, ik_branches, solve_ik
from planner.model.kinematics import arm_kinematics, pose_residual


def pose_of(settings, robot) -> np.ndarray:
    """The orientation (wxyz) of the end effector at the IK solution nearest Theta_0."""
    task = settings.task
    ik = solve_ik(robot, task.target_position, task.base_position, task.base_quaternion_wxyz,
                  task.joint_initial)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(
        task.base_position, task.base_quaternion_wxyz, ik.joints))
    return rotation_to_quaternion_wxyz(data.oMf[robot.ee_frame_id].rotation)


def _timed(function, x, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function(x)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(name: str, rows: int, repeats: int) -> dict:
    """The figures of one arm (see the module docstring)."""
    settings = load_settings(robot=None if name == "paper" else name)
    robot = robot_from_settings(settings)
    quat = pose_of(settings, robot)
    task = settings.task
    base = (task.base_position, task.base_quaternion_wxyz)
    counts = [len(ik_branches(robot, task.target_position, quat, *base, starts=n))
              for n in (256, 4096)]
    pose = run_from_settings(settings, robot, target_orientation_wxyz=quat)[0]
    position = run_from_settings(settings, robot)[0]
    rng = np.random.default_rng(3)
    x = rng.uniform(pose.box_lower, pose.box_upper, (rows, pose.dimension))
    m = pose.shape_dimension
    lo, hi = pose.final_joint_bounds
    theta = fixed_base_ik(robot, task.target_position, pose.initial_rotation, task.base_position,
                          x[:, m:], lo, hi, target_rotation=pose.target_rotation)
    kin = arm_kinematics(robot, theta, with_base=False, with_com=False, with_orientation=True)
    alone = np.linalg.norm(pose_residual(pose.initial_rotation, task.base_position, kin,
                                         task.target_position, pose.target_rotation), axis=1)
    ranking = pose.ranking_problem
    on = ranking.evaluate(x).reach_miss <= ranking.reach_tolerance
    pose.objective(x[:2]), position.objective(x[:2])  # warm: compiled kernels, branches
    ratio = _timed(pose.objective, x, repeats) / _timed(position.objective, x, repeats)
    return {"arm": name, "branches_256": counts[0], "branches_4096": counts[1],
            "kinematic_alone": float(np.mean(alone < 1e-6)), "on_pose": float(np.mean(on)),
            "cost_ratio": ratio, "n": robot.n_joints}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the paper arm, few rows")
    args = parser.parse_args(argv)
    arms, rows, repeats = (("paper",), 16, 1) if args.quick else (("paper", "ur5", "panda"),
                                                                   256, 5)
    print("| arm | n | branches (256 starts) | (4096 starts) | seeds: kinematic IK alone | "
          "on the pose after exact reach | objective time, pose / position |")
    print("|---|---|---|---|---|---|---|")
    for name in arms:
        r = measure(name, rows, repeats)
        print(f"| {r['arm']} | {r['n']} | {r['branches_256']} | {r['branches_4096']} | "
              f"{r['kinematic_alone']:.0%} | {r['on_pose']:.0%} | {r['cost_ratio']:.2f} |")


if __name__ == "__main__":
    main()
