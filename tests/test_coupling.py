"""The base twist from Pinocchio's centroidal map against the paper's own formulas (2.8-2.17)."""

import numpy as np
import pinocchio as pin
import pytest

from planner.core.lie import quaternion_wxyz_to_rotation
from planner.model.coupling import base_jacobian, base_twists, generalized_jacobian
from planner.model.mount import mount_arm
from planner.model.robot import load_robot


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def paper_quantities(robot, q):
    """Everything eqs 2.5-2.14 need, from per-link masses, inertias, positions and axes."""
    model = robot.model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    base = data.oMi[1]
    r0 = base.act(model.inertias[1].lever)          # CoM of the base
    I0 = base.rotation @ model.inertias[1].inertia @ base.rotation.T
    links = []
    for j in range(2, model.njoints):
        placement = data.oMi[j]
        links.append(dict(
            m=model.inertias[j].mass,
            r=placement.act(model.inertias[j].lever),                    # CoM of link i
            I=placement.rotation @ model.inertias[j].inertia @ placement.rotation.T,
            p=placement.translation.copy(),                               # joint i
            k=placement.rotation @ np.asarray(data.joints[j].S).reshape(6)[3:],  # axis i
        ))
    return r0, I0, model.inertias[1].mass, links, data.oMf[robot.ee_frame_id].translation


def paper_twist(robot, q, theta_dot):
    """[v0; w0] = -I_b^-1 I_bm theta_dot, eqs 2.8-2.15 (v0: velocity of the base CoM)."""
    r0, I0, m0, links, _ = paper_quantities(robot, q)
    n = len(links)
    M = m0 + sum(link["m"] for link in links)
    rg = (m0 * r0 + sum(link["m"] * link["r"] for link in links)) / M
    r0g = rg - r0
    IM = I0.copy()
    JTM = np.zeros((3, n))
    IMphi = np.zeros((3, n))
    for i, link in enumerate(links):
        r0i = link["r"] - r0
        IM += link["I"] + link["m"] * skew(r0i).T @ skew(r0i)                  # (2.10)
        JT = np.zeros((3, n))
        JR = np.zeros((3, n))
        for j in range(i + 1):
            JT[:, j] = np.cross(links[j]["k"], link["r"] - links[j]["p"])    # (2.13)
            JR[:, j] = links[j]["k"]                                         # (2.14)
        JTM += link["m"] * JT                                                # (2.11)
        IMphi += link["I"] @ JR + link["m"] * skew(r0i) @ JT                 # (2.12)
    Ib = np.block([[M * np.eye(3), M * skew(r0g).T], [M * skew(r0g), IM]])   # (2.8)
    Ibm = np.vstack([JTM, IMphi])                                            # (2.9)
    return -np.linalg.solve(Ib, Ibm @ theta_dot), Ib, Ibm                  # (2.15)


def random_configuration(robot, rng):
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    return robot.configuration(rng.normal(size=3), quat,
                               rng.uniform(robot.lower, robot.upper)), quat


@pytest.fixture(scope="module", params=["paper", "ur5", "panda"])
def robot(request, paper_robot, tmp_path_factory):
    if request.param == "paper":
        return paper_robot
    return load_robot(mount_arm(request.param, tmp_path_factory.mktemp(request.param)))


def test_base_twist_equals_paper_formula(robot, rng):
    for _ in range(10):
        q, quat = random_configuration(robot, rng)
        theta_dot = rng.normal(size=robot.n_joints)
        expected, _, _ = paper_twist(robot, q, theta_dot)
        xi = base_twists(robot, q[7:], theta_dot)     # base frame, base at identity
        R = quaternion_wxyz_to_rotation(quat)
        lever = robot.model.inertias[1].lever         # base frame origin to base CoM
        v_com = R @ (xi[:3] + np.cross(xi[3:], lever))
        np.testing.assert_allclose(v_com, expected[:3], atol=1e-10)
        np.testing.assert_allclose(R @ xi[3:], expected[3:], atol=1e-10)


def test_full_velocity_has_zero_momentum(robot, rng):
    data = robot.model.createData()
    for _ in range(5):
        q, _ = random_configuration(robot, rng)
        theta_dot = rng.normal(size=robot.n_joints)
        v = np.concatenate([base_jacobian(robot, q[7:]) @ theta_dot, theta_dot])
        h = pin.computeCentroidalMomentum(robot.model, data, q, v)
        assert np.linalg.norm(h.vector) < 1e-10


def test_generalized_jacobian_equals_eq_2_17(robot, rng):
    for _ in range(5):
        q, _ = random_configuration(robot, rng)
        r0, _, _, links, pe = paper_quantities(robot, q)
        _, Ib, Ibm = paper_twist(robot, q, np.zeros(robot.n_joints))
        Jm = np.vstack([np.column_stack([np.cross(link["k"], pe - link["p"]) for link in links]),
                        np.column_stack([link["k"] for link in links])])        # (2.5)
        Jb = np.block([[np.eye(3), -skew(pe - r0)], [np.zeros((3, 3)), np.eye(3)]])  # (2.6)
        expected = Jm - Jb @ np.linalg.solve(Ib, Ibm)                           # (2.17)
        np.testing.assert_allclose(generalized_jacobian(robot, q), expected, atol=1e-10)


def test_generalized_jacobian_predicts_end_effector_velocity(paper_robot, paper_problem, rng):
    """Finite difference of the end effector along a rollout equals J* theta_dot."""
    from planner.core.lie import rotation_to_quaternion_wxyz
    from planner.dynamics.rollout import Discretization, rollout
    x = rng.uniform(-2, 2, 12)
    traj = paper_problem.trajectory
    steps = 4000
    motion = rollout(paper_robot, traj, x, discretization=Discretization(steps, 6), record=True)
    k = steps // 3
    dt = traj.duration / steps
    theta, theta_dot = (a[0] for a in traj.evaluate(x, motion.times[k - 1:k + 2], 1))
    quat = rotation_to_quaternion_wxyz(motion.rotation[0, k - 1:k + 2])
    ee = [paper_robot.ee_position(paper_robot.configuration(motion.position[0, k - 1 + i],
                                                            quat[i], theta[i]))
          for i in range(3)]
    velocity = (ee[2] - ee[0]) / (2 * dt)
    q = paper_robot.configuration(motion.position[0, k], quat[1], theta[1])
    predicted = generalized_jacobian(paper_robot, q)[:3] @ theta_dot[1]
    np.testing.assert_allclose(velocity, predicted, atol=1e-6 * np.abs(predicted).max() + 1e-9)


def test_grouped_twists_equal_one_state_per_call(robot, rng):
    """The rollout's grouped evaluation (8 states per Pinocchio call, Schur solve about the
    group's CoM) equals the plain one-state-per-call solve, padding included."""
    from planner.dynamics.grouped import trajectory_twists
    theta = rng.uniform(robot.lower, robot.upper, (3, 13, robot.n_joints))
    theta_dot = rng.normal(size=theta.shape)
    grouped = trajectory_twists(robot, theta, theta_dot)          # (6, P, K)
    single = base_twists(robot, theta, theta_dot)                 # (P, K, 6)
    np.testing.assert_allclose(np.moveaxis(grouped, 0, -1), single, atol=1e-12, rtol=1e-10)


def test_rotation_vector_is_the_log_of_the_exponential(rng):
    # angles from 1e-12 rad (the small-angle branch) to just below pi, about random axes: the
    # log map must invert scipy's exponential; a lost factor 2 or a wrong branch is off by O(1)
    from scipy.spatial.transform import Rotation

    from planner.core.lie import rotation_vector

    axes = rng.normal(size=(600, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([10.0 ** rng.uniform(-12, -6, 200), rng.uniform(1e-6, 3.1, 400)])
    vectors = axes * angles[:, None]
    found = rotation_vector(Rotation.from_rotvec(vectors).as_matrix())
    np.testing.assert_allclose(found, vectors, rtol=1e-9, atol=1e-15)
    assert rotation_vector(np.eye(3)).tolist() == [0.0, 0.0, 0.0]
