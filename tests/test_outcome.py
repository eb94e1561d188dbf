"""Tests of planner.results.outcome's reported values: the final base pose, the end-effector miss
and F's pose terms converge (4x the steps and an independent DOP853 integration agree to
1e-10), and base_peak is the dense maximum of the motion, not the largest of its samples."""

import numpy as np
import pytest

from planner.config.assemble import build_problem
from planner.core.lie import rotation_to_quaternion_wxyz, rotation_vector
from planner.dynamics.reference import reference_final_pose
from planner.dynamics.rollout import Discretization, pose_between, rollout
from planner.problem.objective import attitude_degrees, quaternion_error
from planner.results.outcome import converged_poses, dense_base_peak, finish, sampled_base_peak
from planner.solve.plan import Plan

TOL = 1e-10


def _plan(problem, rng, spread=0.3):
    m = problem.shape_dimension
    lo, hi = problem.box_lower[:m], problem.box_upper[:m]
    shape = problem.trajectory.neutral_shape() + spread * (hi - lo) * rng.uniform(-0.5, 0.5, m)
    x = np.concatenate([shape, problem.trajectory.theta_final]) if problem.exact_reach \
        else shape
    return Plan(problem=problem, x=x, optimizer=None, seed=None, optimization=None,
                wall_time_s=0.0)


@pytest.fixture(scope="module")
def bspline_problem(paper_robot, paper_task):
    return build_problem(paper_robot, paper_task, trajectory="bspline")


def _chained(problem, segments, steps):
    """The final base pose of the segments, each rolled out on ``steps[k]`` steps."""
    rot, pos = problem.initial_rotation, np.asarray(problem.task.base_position, float)
    for seg, n in zip(segments, steps):
        motion = rollout(problem.robot, seg.trajectory, seg.shape[None], rot, pos,
                         Discretization(n, problem.discretization.order),
                         theta_final=seg.theta_final[None])
        rot, pos = motion.final_rotation[0], motion.final_position[0]
    return rot, pos


def _angle(rot, quat_wxyz):
    """Rotation angle [rad] between a rotation matrix and a wxyz quaternion."""
    err = quaternion_error(rotation_to_quaternion_wxyz(rot), np.asarray(quat_wxyz))
    return 2.0 * np.arcsin(min(1.0, np.linalg.norm(err[1:])))


def _check_converged(problem, out):
    task, robot = problem.task, problem.robot
    steps = out.final_steps
    assert len(steps) == len(out.segments)
    assert all(n >= 4 * problem.discretization.steps for n in steps)
    rot, pos = _chained(problem, out.segments, [4 * n for n in steps])
    quat = rotation_to_quaternion_wxyz(rot)
    assert _angle(rot, out.base_final["quaternion_wxyz"]) < TOL
    np.testing.assert_allclose(out.base_final["position"], pos, rtol=0, atol=TOL)
    dquat = quaternion_error(task.desired_base_quaternion_wxyz, quat)
    assert out.attitude_deg == pytest.approx(
        float(attitude_degrees(np.linalg.norm(dquat[1:]))), rel=0, abs=np.degrees(TOL))
    np.testing.assert_allclose(out.position_error, pos - task.desired_base_position, rtol=0,
                               atol=TOL)
    assert out.terms["attitude"] == pytest.approx(np.linalg.norm(dquat[1:]), rel=0, abs=TOL)
    ee = robot.ee_position(robot.configuration(pos, quat, out.segments[-1].theta_final))
    assert out.ee_miss == pytest.approx(np.linalg.norm(ee - out.target), rel=0, abs=TOL)
    return rot, pos


def test_the_reported_end_converges_where_the_search_rollout_does_not(bspline_problem, rng):
    problem = bspline_problem
    out = finish(_plan(problem, rng))
    rot, pos = _check_converged(problem, out)
    # an independent integrator (DOP853 on the quaternion ODE) agrees to 1e-10 too
    (seg,) = out.segments
    ref_rot, ref_pos = reference_final_pose(problem.robot, seg.trajectory.with_endpoints(
        seg.trajectory.theta_initial, seg.theta_final), seg.shape, problem.initial_rotation,
        problem.task.base_position)
    assert _angle(ref_rot, out.base_final["quaternion_wxyz"]) < TOL
    np.testing.assert_allclose(out.base_final["position"], ref_pos, rtol=0, atol=TOL)
    # the search's own 28-step rollout is not that accurate: the test can tell them apart
    coarse_rot, _ = _chained(problem, out.segments, [problem.discretization.steps])
    assert np.linalg.norm(rotation_vector(coarse_rot.T @ rot)) > 10 * TOL


def test_the_paper_reach_end_converges_over_both_segments(paper_reach_problem, rng):
    out = finish(_plan(paper_reach_problem, rng, spread=0.1))
    assert len(out.segments) == 2
    _check_converged(paper_reach_problem, out)
    # the first motion's own end, converged too
    first = out.first_motion
    rot, pos = _chained(paper_reach_problem, out.segments[:1], [4 * out.final_steps[0]])
    assert _angle(rot, first["base_final"]["quaternion_wxyz"]) < TOL
    np.testing.assert_allclose(first["base_final"]["position"], pos, rtol=0, atol=TOL)


def _disturbance_at(problem, out, t):
    """Rotation angle [deg] and distance [m] from the initial pose at time t, rolled out from 0."""
    task = problem.task
    rot, pos = problem.initial_rotation, np.asarray(task.base_position, float)
    for seg in out.segments:
        local = min(t - seg.start_time, seg.duration)
        end = float(seg.family_time(local))
        rot, pos = pose_between(problem.robot, seg.trajectory, seg.shape, 0.0, end, rot, pos,
                                1e-3, theta_final=seg.theta_final)
        if t <= seg.start_time + seg.duration:
            break
    quat = rotation_to_quaternion_wxyz(rot)
    angle = attitude_degrees(np.linalg.norm(quaternion_error(task.base_quaternion_wxyz,
                                                             quat)[1:]))
    return float(angle), float(np.linalg.norm(pos - task.base_position))


@pytest.mark.parametrize("family, order", [("bspline", 6), ("paper", 4)])
def test_base_peak_is_the_dense_maximum_of_the_motion(paper_robot, paper_task, rng, family,
                                                      order):
    # (order 4: the samples' own 200-step rollout is less accurate; the peak is not)
    problem = build_problem(paper_robot, paper_task, trajectory=family,
                            discretization=Discretization(28, order))
    out = finish(_plan(problem, rng))
    peak, sampled = out.base_peak(), sampled_base_peak(out.samples)
    (seg,) = out.segments
    # an independent dense look: 4000 recorded steps of the whole motion
    motion = rollout(problem.robot, seg.trajectory, seg.shape[None], problem.initial_rotation,
                     problem.task.base_position, Discretization(4000, 6), record=True,
                     theta_final=seg.theta_final[None])
    quat = rotation_to_quaternion_wxyz(motion.rotation[0])
    angle = attitude_degrees(np.linalg.norm(quaternion_error(
        problem.task.base_quaternion_wxyz, quat)[:, 1:], axis=1))
    dist = np.linalg.norm(motion.position[0] - problem.task.base_position, axis=1)
    for key, fine, tol in (("attitude_deg", angle, np.degrees(TOL) / 10), ("position", dist,
                                                                         TOL / 10)):
        # at least every fine sample (to the two rollouts' accuracy), and the 201 samples' max
        assert peak[key] >= fine.max() - tol and fine.max() >= sampled[key] - tol
        assert peak[key] - fine.max() < 1e-6 * max(fine.max(), 1e-3)
    # from every 7th sample only (and the end), the maximization finds the same peaks, where
    # those samples' largest are far below them
    keep = np.union1d(np.arange(0, out.samples["t"].size, 7), [out.samples["t"].size - 1])
    coarse = {k: v[keep] for k, v in out.samples.items()}
    again, rough = (dense_base_peak(problem, out.segments, coarse,
                                    converged_poses(problem, out.segments)),
                    sampled_base_peak(coarse))
    if family == "bspline":  # this plan's peaks lie between those samples (the paper's: at t_f)
        assert max(1 - rough[key] / peak[key] for key in ("attitude_deg", "position")) > 1e-6
    for key in ("attitude_deg", "position"):
        assert again[key] == pytest.approx(peak[key], rel=1e-12, abs=TOL)
    # the reported value is the motion's at the reported time (rolled out from t = 0)
    angle_t, _ = _disturbance_at(problem, out, peak["attitude_t"])
    _, dist_t = _disturbance_at(problem, out, peak["position_t"])
    assert angle_t == pytest.approx(peak["attitude_deg"], rel=0, abs=np.degrees(TOL))
    assert dist_t == pytest.approx(peak["position"], rel=0, abs=TOL)


def test_a_plan_over_its_limits_reports_the_excess_beside_its_verdict(paper_robot, paper_task):
    """At 1 s the paper's path is far over its limits: F's limit terms are the excess of the
    bounds, not proved, not within; at 8 s the same path is proved within and its terms are 0."""
    import dataclasses

    for duration, within in ((1.0, False), (8.0, True)):
        task = dataclasses.replace(paper_task, duration=duration)
        problem = build_problem(paper_robot, task)
        out = finish(_plan(problem, np.random.default_rng(0), spread=0.0))
        lim = out.limits
        assert lim.within is within and lim.proved is within
        rate, acc = lim.excess()
        assert (out.terms["rate"], out.terms["acceleration"]) == (rate, acc)
        assert (rate + acc == 0.0) is within
        if not within:
            assert acc == pytest.approx(np.maximum(lim.acceleration_bound
                                                   - lim.acceleration_limit, 0).sum())
