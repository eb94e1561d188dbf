"""F(a) and each of its terms recomputed independently from a rollout."""

import numpy as np
import pinocchio as pin
import pytest

from planner.dynamics.rollout import rollout
from planner.problem.objective import Weights, quaternion_error


def test_weights_are_the_papers():
    w = Weights()
    assert w.attitude == pytest.approx(np.sin(np.pi / 360))
    assert (w.position, w.rate, w.acceleration) == (2e-3, 0.01, 0.01)


@pytest.mark.parametrize("reach", ["exact", "paper"])
def test_each_term_recomputed_from_a_rollout(reach, paper_robot, paper_problem,
                                             paper_reach_problem):
    problem = paper_problem if reach == "exact" else paper_reach_problem
    task, traj = problem.task, problem.trajectory
    rng = np.random.default_rng(11)
    m = problem.shape_dimension
    x = rng.uniform(problem.box_lower, problem.box_upper, (4, problem.dimension))
    x[0, :m] = 0.0
    x[3, :m] = 25.0 * np.sign(x[3, :m])   # far outside the box: large rates and accelerations
    if reach == "exact":
        x[:, m:] = problem.ik.joints  # seeds on the branch nearest Theta_0
    ev = problem.evaluate(x)
    theta_d = ev.theta_final
    if reach == "paper":
        np.testing.assert_array_equal(theta_d, np.tile(traj.theta_final, (4, 1)))
    x = x[:, :m]
    motion = rollout(paper_robot, traj, x, problem.initial_rotation, task.base_position,
                     problem.discretization, theta_final=theta_d)
    t = np.linspace(0, task.duration, 4001)
    for i in range(len(x)):
        # attitude: vector part of conj(Q_desired) * Q_final, with Pinocchio's quaternions
        w, qx, qy, qz = task.desired_base_quaternion_wxyz
        q_err = pin.Quaternion(w, qx, qy, qz).conjugate() * pin.Quaternion(
            motion.final_rotation[i])
        assert ev.terms["attitude"][i] == pytest.approx(
            np.linalg.norm([q_err.x, q_err.y, q_err.z]), abs=1e-14)
        assert ev.terms["position"][i] == pytest.approx(
            np.linalg.norm(motion.final_position[i] - task.desired_base_position), abs=1e-14)
        # rate/acceleration: per joint, the excess of the provable peak bound, summed; the
        # bound is >= the peak on a dense grid, so each term is >= the dense excess
        end = theta_d[i:i + 1]
        rate_b, acc_b = traj.peak_derivative_bounds(x[i], theta_final=end)
        rate_excess = np.maximum(rate_b[0] - task.rate_limit, 0.0).sum()
        acc_excess = np.maximum(acc_b[0] - task.acceleration_limit, 0.0).sum()
        assert ev.terms["rate"][i] == pytest.approx(rate_excess, abs=1e-12)
        assert ev.terms["acceleration"][i] == pytest.approx(acc_excess, abs=1e-12)
        _, rates, accs = traj.evaluate(x[i], t, theta_final=end)
        peak_rate, peak_acc = np.abs(rates[0]).max(axis=0), np.abs(accs[0]).max(axis=0)
        assert np.all(rate_b[0] >= peak_rate) and np.all(acc_b[0] >= peak_acc)
        assert rate_excess >= np.maximum(peak_rate - task.rate_limit, 0.0).sum()
        assert acc_excess >= np.maximum(peak_acc - task.acceleration_limit, 0.0).sum()
        w = problem.weights
        expected = (ev.terms["attitude"][i] / w.attitude + ev.terms["position"][i] / w.position
                    + rate_excess / w.rate + acc_excess / w.acceleration
                    + ev.terms["clearance"][i] / w.clearance)  # tests/test_collision.py
        if reach == "exact":
            # every plan ends on the target: the end effector from the rollout's final pose
            q = paper_robot.configuration(motion.final_position[i],
                                          pin.Quaternion(motion.final_rotation[i]).coeffs()[
                                              [3, 0, 1, 2]], theta_d[i])
            miss = np.linalg.norm(paper_robot.ee_position(q) - task.target_position)
            assert miss <= problem.reach_tolerance and ev.reach_miss[i] == pytest.approx(
                miss, abs=1e-12)
            assert ev.terms["reach"][i] == 0.0
        else:
            assert ev.reach_miss is None and ev.terms["reach"][i] == 0.0
        assert ev.fitness[i] == pytest.approx(expected, rel=1e-12)
    assert ev.terms["rate"][3] > 0 and ev.terms["acceleration"][3] > 0
    assert ev.terms["rate"][0] == 0 and ev.terms["acceleration"][0] == 0


def test_quaternion_error_is_eq_3_15():
    rng = np.random.default_rng(5)
    for _ in range(10):
        a, b = rng.normal(size=(2, 4))
        a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
        eta0, q0, etaf, qf = a[0], a[1:], b[0], b[1:]
        expected = np.concatenate([[eta0 * etaf + q0 @ qf],
                                   eta0 * qf - etaf * q0 - np.cross(q0, qf)])
        np.testing.assert_allclose(quaternion_error(a, b), expected, atol=1e-15)


def test_paper_result_decomposes_into_its_errors():
    """(6.5)-(6.7): F = 4.8309 is the attitude plus position terms of (6.7), no penalties,
    with ||dq|| the norm of the vector part of the error quaternion."""
    w = Weights()
    dq = np.array([-0.0123, -0.0039, 0.0140])
    dp = np.array([0.0013, -0.0047, -0.0023])
    f = np.linalg.norm(dq) / w.attitude + np.linalg.norm(dp) / w.position
    assert f == pytest.approx(4.8309, rel=0.01)


def test_non_finite_values_become_inf(paper_problem):
    x = np.zeros((4, paper_problem.dimension))
    x[1, 0] = np.nan
    x[2, 3] = np.inf
    x[3] = 1e300
    f = paper_problem.objective(x)
    assert np.isfinite(f[0])
    assert np.all(f[1:] == np.inf)
