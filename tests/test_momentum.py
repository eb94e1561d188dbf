"""A system with momentum: [task] base_twist and desired_base = "drift" (docs/momentum.md).

Each check is independent of the rollout it tests: Pinocchio's centroidal momentum of the saved
motion, Euler's equations of the composite inertia summed body by body, scipy's DOP853.
"""

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import planner
from planner.core.errors import PlannerError, TaskError
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_vector
from planner.core.ranges import resolution_warning
from planner.dynamics.reference import reference_final_pose
from planner.dynamics.rollout import Discretization, free_drift, reference_rollout, rollout
from planner.model.momentum import system_momentum
from planner.problem.task import Task
from planner.results.outcome import finish
from planner.solve.plan import evaluate_coefficients

#: A servicer drifting at a few cm/s and turning at about 2 deg/s about a skew axis [m/s, rad/s].
TWIST = [0.03, -0.02, 0.01, 0.02, -0.025, 0.03]


def _problem(**task):
    return planner.load_problem(**task)


def _twist_in_base(rot, twist):
    """The free flyer's velocity (base frame) for an inertial twist of the base, arm at rest."""
    return np.concatenate([rot.T @ np.asarray(twist[:3]), rot.T @ np.asarray(twist[3:])])


def test_the_momentum_is_pinocchios_of_the_initial_twist(paper_robot):
    # P = M v_com and L = I_G omega for the rigid system, from Pinocchio's own centroidal map
    q = paper_robot.configuration([0.1, -0.2, 0.3], [np.cos(0.2), 0.0, np.sin(0.2), 0.0],
                                  np.full(6, 0.3))
    rot = pin.Quaternion(q[6], *q[3:6]).toRotationMatrix()
    h = system_momentum(paper_robot, q[:3], [np.cos(0.2), 0.0, np.sin(0.2), 0.0], q[7:], TWIST)
    v = np.zeros(paper_robot.model.nv)
    v[:6] = _twist_in_base(rot, TWIST)
    data = paper_robot.model.createData()
    ag = pin.computeCentroidalMap(paper_robot.model, data, q)
    np.testing.assert_allclose(h, ag @ v, rtol=0, atol=1e-12)
    com = pin.centerOfMass(paper_robot.model, data, q)
    v_com = np.asarray(TWIST[:3]) + np.cross(TWIST[3:], com - q[:3])
    np.testing.assert_allclose(h[:3], paper_robot.total_mass * v_com, rtol=1e-12)
    assert not np.any(system_momentum(paper_robot, q[:3], [1, 0, 0, 0], q[7:], np.zeros(6)))


@pytest.mark.parametrize("order, coarse", [(4, 7), (6, 14)])
def test_momentum_rollout_converges_at_its_order_to_dop853(paper_problem, rng, order, coarse):
    # the collocation keeps the Magnus step's order: error ratio ~2^order per halving
    p = paper_problem
    x = rng.uniform(-0.5, 0.5, p.shape_dimension)
    h = system_momentum(p.robot, p.task.base_position, p.task.base_quaternion_wxyz,
                        p.task.joint_initial, TWIST)
    ref_rot, ref_pos = reference_final_pose(p.robot, p.trajectory, x, p.initial_rotation,
                                            p.task.base_position, rtol=1e-12, momentum=h)
    errors = []
    for steps in (coarse, 2 * coarse):
        m = rollout(p.robot, p.trajectory, x, p.initial_rotation, p.task.base_position,
                    Discretization(steps, order), momentum=h)
        errors.append(max(np.linalg.norm(rotation_vector(ref_rot.T @ m.final_rotation[0])),
                          np.linalg.norm(m.final_position[0] - ref_pos)))
    assert errors[0] / errors[1] > 0.7 * 2 ** order
    at_rest = rollout(p.robot, p.trajectory, x, p.initial_rotation, p.task.base_position,
                      Discretization(2 * coarse, order))
    assert np.abs(at_rest.final_position[0] - ref_pos).max() > 1e3 * errors[1]  # it matters


def test_zero_momentum_is_the_magnus_rollout_bit_for_bit(paper_problem, rng):
    p = paper_problem
    x = rng.uniform(-2, 2, (5, p.shape_dimension))
    args = (p.robot, p.trajectory, x, p.initial_rotation, p.task.base_position)
    plain = rollout(*args, record=True)
    zero = rollout(*args, record=True, momentum=np.zeros(6))
    np.testing.assert_array_equal(plain.rotation, zero.rotation)
    np.testing.assert_array_equal(plain.position, zero.position)
    task = Task(base_position=p.task.base_position, base_quaternion_wxyz=[1, 0, 0, 0],
                joint_initial=np.zeros(6), target_position=p.task.target_position,
                base_twist=np.zeros(6), desired_base="drift")
    assert not task.moving and task.desired_base_position is None
    resolved = task.with_drift()
    np.testing.assert_array_equal(resolved.desired_base_position, task.base_position)
    np.testing.assert_array_equal(resolved.desired_base_quaternion_wxyz,
                                  task.base_quaternion_wxyz)


def _composite_drift(robot, q0, twist, times):
    """Base poses (R, p) of the system locked at q0 as a torque-free rigid body, by DOP853.

    Independent of the planner's maps: the composite inertia is summed body by body from the
    URDF inertias at their placements, Euler's equations ``I w' = -w x I w`` in the base axes.
    """
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q0)
    masses, coms, inertias = [], [], []
    for i in range(1, model.njoints):
        body, placement = model.inertias[i], data.oMi[i]
        masses.append(body.mass)
        coms.append(placement.act(body.lever))
        inertias.append(placement.rotation @ body.inertia @ placement.rotation.T)
    masses, coms = np.array(masses), np.array(coms)
    mass = masses.sum()
    com = masses @ coms / mass
    inertia = sum(i_b + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
                  for i_b, m, r in zip(inertias, masses, coms - com))
    rot0 = pin.Quaternion(q0[6], *q0[3:6]).toRotationMatrix()
    p0 = q0[:3]
    omega0, v0 = np.asarray(twist[3:]), np.asarray(twist[:3])
    v_com = v0 + np.cross(omega0, com - p0)
    body_inertia = rot0.T @ inertia @ rot0
    offset = rot0.T @ (com - p0)  # the CoM in the base frame

    def rhs(t, y):
        rot, w = y[:9].reshape(3, 3), y[9:]
        hat = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        dw = np.linalg.solve(body_inertia, -np.cross(w, body_inertia @ w))
        return np.concatenate([(rot @ hat).ravel(), dw])

    sol = solve_ivp(rhs, (0, times[-1]), np.concatenate([rot0.ravel(), rot0.T @ omega0]),
                    method="DOP853", t_eval=times, rtol=1e-13, atol=1e-15)
    rots = sol.y[:9].T.reshape(-1, 3, 3)
    positions = com + np.outer(times, v_com) - rots @ offset
    return rots, positions


@pytest.mark.parametrize("robot", [None, "ur5"], ids=["paper", "ur5"])
def test_the_still_arm_drifts_as_a_torque_free_rigid_body(robot):
    # --coefficients of zeros to the initial joints: the arm never moves, so the base moves as
    # the whole system locked, a torque-free rigid body (Euler's equations, scipy): <= 1e-8
    start = _problem(robot=robot)
    task = start.task
    problem = _problem(robot=robot, base_twist=TWIST,
                       target_joints=np.asarray(task.joint_initial).tolist())
    # the family's neutral shape: the straight joint line, Theta_0 to Theta_0 (zeros are that for
    # the paper family, not for a B-spline's control points)
    plan = evaluate_coefficients(problem, problem.trajectory.neutral_shape())
    out = finish(plan)
    s = out.samples
    q0 = problem.robot.configuration(task.base_position, task.base_quaternion_wxyz,
                                     task.joint_initial)
    rots, positions = _composite_drift(problem.robot, q0, TWIST, s["t"])
    saved = quaternion_wxyz_to_rotation(s["base_quaternion_wxyz"])
    angle = np.linalg.norm(rotation_vector(np.einsum("kji,kjl->kil", rots, saved)), axis=1)
    assert angle.max() <= 1e-8
    assert np.abs(s["base_position"] - positions).max() <= 1e-8
    assert angle.max() < 1e-3 * np.linalg.norm(rotation_vector(rots[-1] @ rots[0].T))
    # the drift is the reference: nothing disturbed it
    assert out.attitude_deg <= 1e-6 and np.linalg.norm(out.position_error) <= 1e-8
    peak = out.base_peak()
    assert peak["attitude_deg"] <= 1e-6 and peak["position"] <= 1e-8
    # and the desired base pose is that drift's at t_f; F ~ 1e-12 is no resolution problem
    np.testing.assert_allclose(problem.task.desired_base_position, positions[-1], atol=1e-8)
    assert resolution_warning(problem, plan.x, plan.theta_final) is None


#: The relative error of the finite-difference momentum: midpoint differences of the 200
#: intervals of result.json over 8 s (dt = 40 ms) are O(dt^2) accurate; measured 2e-5 (paper
#: arm, TWIST) and 1.5e-6 (UR5, TWIST / 4). A rollout at zero momentum would be off by 1, one
#: that kept the momentum fixed in the base frame by about the base's rotation (0.2).
FD_TOLERANCE = 2e-4


@pytest.mark.slow
@pytest.mark.parametrize("robot, scale", [(None, 1.0), ("ur5", 0.25)], ids=["paper", "ur5"])
def test_the_saved_motion_keeps_pinocchios_centroidal_momentum(robot, scale):
    # (the UR5's target is out of reach from where TWIST drifts its base in 8 s: a quarter)
    twist = (scale * np.asarray(TWIST)).tolist()
    # at the paper's t_f (the UR5's own 16 s drifts its base twice as far, out of reach)
    configured = planner.load_problem(robot=robot, base_twist=twist, duration=8.0)
    result = planner.solve_problem(configured, generations=1, workers=1, refine=False)
    doc = result.document
    problem = configured
    model, data = problem.robot.model, problem.robot.model.createData()
    traj = doc["trajectory"]
    t = np.array(traj["t"])
    q = np.array([problem.robot.configuration(p, quat, theta) for p, quat, theta in zip(
        traj["base_position"], traj["base_quaternion_wxyz"], traj["joints"])])
    rot0 = quaternion_wxyz_to_rotation(np.array(doc["base_initial"]["quaternion_wxyz"]))
    v0 = np.zeros(model.nv)
    v0[:6] = _twist_in_base(rot0, twist)
    h0 = pin.computeCentroidalMomentum(model, data, q[0], v0)
    h0 = np.concatenate([h0.linear, h0.angular])
    np.testing.assert_allclose(np.concatenate([doc["momentum"]["linear"],
                                               doc["momentum"]["angular"]]), h0, atol=1e-12)
    errors = []
    for k in range(t.size - 1):
        dt = t[k + 1] - t[k]
        v = pin.difference(model, q[k], q[k + 1]) / dt
        mid = pin.interpolate(model, q[k], q[k + 1], 0.5)
        h = pin.computeCentroidalMomentum(model, data, mid, v)
        errors.append(np.linalg.norm(np.concatenate([h.linear, h.angular]) - h0))
    errors = np.array(errors) / np.linalg.norm(h0)
    print(f"relative finite-difference momentum error: {errors.max():.2g}")
    assert errors.max() <= FD_TOLERANCE
    # the arm does move (or the check is empty), and a zero-momentum base would break it
    assert np.abs(np.diff(np.array(traj["joints"]), axis=0)).max() > 1e-3
    assert doc["base_peak"]["position"] > 0
    assert doc["schema_version"] == "1.3"


def test_momentum_twin_and_drift(paper_problem, rng):
    p = paper_problem
    h = system_momentum(p.robot, p.task.base_position, p.task.base_quaternion_wxyz,
                        p.task.joint_initial, TWIST)
    x = rng.uniform(-1, 1, (3, p.shape_dimension))
    args = (p.robot, p.trajectory, x, p.initial_rotation, p.task.base_position,
            Discretization(9, 6))
    fast = rollout(*args, record=True, momentum=h)
    ref = reference_rollout(*args, record=True, momentum=h)
    np.testing.assert_allclose(fast.rotation, ref.rotation, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.position, ref.position, rtol=0, atol=1e-12)
    drift = free_drift(p.robot, p.task.joint_initial, h, p.task.duration, p.initial_rotation,
                       p.task.base_position, Discretization(16, 6))
    # the CoM of the drifting locked system moves uniformly: p_c(t) = p_c0 + P t / M
    for k in (0, 8, 16):
        quat = pin.Quaternion(drift.rotation[0, k])
        q = p.robot.configuration(drift.position[0, k],
                                  [quat.w, quat.x, quat.y, quat.z], p.task.joint_initial)
        com = pin.centerOfMass(p.robot.model, p.robot.model.createData(), q)
        q0 = p.robot.configuration(p.task.base_position, p.task.base_quaternion_wxyz,
                                   p.task.joint_initial)
        com0 = pin.centerOfMass(p.robot.model, p.robot.model.createData(), q0)
        np.testing.assert_allclose(com, com0 + h[:3] * drift.times[k] / p.robot.total_mass,
                                   atol=1e-12)


@pytest.mark.parametrize("twist, words", [
    ([np.nan, 0, 0, 0, 0, 0], "finite"),
    ([0, 0, 0, np.inf, 0, 0], "finite"),
    ([11.0, 0, 0, 0, 0, 0], "10 m/s"),
    ([0, 0, 0, 0, 0.8, 0.8], "1 rad/s"),
    ([0, 0, 0], "6 values"),
])
def test_bad_twists_are_refused(paper_task, twist, words):
    import dataclasses
    with pytest.raises(TaskError, match=words):
        dataclasses.replace(paper_task, base_twist=twist)


def test_unsupported_combinations_are_refused():
    with pytest.raises(PlannerError, match="desired_base"):
        planner.load_problem(desired_base="final")
    with pytest.raises(PlannerError, match="fixed duration"):
        planner.load_problem(base_twist=TWIST, duration="min")
    with pytest.raises(PlannerError, match="reach"):
        planner.load_problem(base_twist=TWIST, reach="paper")


def test_the_export_rolls_out_the_drifting_base():
    # result.json's trajectory is the drifting base, and the export, which rolls the base out
    # again from the document, follows it (its momentum field): at the sampled instants they
    # agree; without the field (a zero-momentum reader) they would not
    from planner.export.formats import resample
    from planner.results.document import result_document

    problem = _problem(base_twist=TWIST, target_joints=[0.3, -0.2, 0.4, 0.1, -0.3, 0.2])
    plan = evaluate_coefficients(problem, np.zeros(problem.shape_dimension))  # the arm moves
    doc = result_document(plan)
    samples = resample(doc, 25.0, robot=problem.robot)  # the 200 intervals' instants, 8 s
    traj = doc["trajectory"]
    np.testing.assert_allclose(samples.t, traj["t"], atol=1e-12)
    np.testing.assert_allclose(samples.base_position, traj["base_position"], atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(samples.base_quaternion_wxyz
                                             * np.array(traj["base_quaternion_wxyz"]), axis=1)),
                               1.0, atol=1e-12)
    at_rest = resample({key: v for key, v in doc.items() if key != "momentum"}, 25.0,
                       robot=problem.robot)
    assert np.abs(at_rest.base_position - samples.base_position).max() > 0.1


def test_a_step_too_long_for_the_rotation_is_no_pose_and_is_refused(paper_problem, rng):
    # the collocation's iteration diverges when a step turns the base by ~2 rad: NaN (the search
    # scores it +inf), never a wrong pose; a [rollout] that coarse is refused up front
    p = paper_problem
    h = system_momentum(p.robot, p.task.base_position, p.task.base_quaternion_wxyz,
                        p.task.joint_initial, [0, 0, 0, 1.0, 0, 0])
    x = rng.uniform(-1, 1, (2, p.shape_dimension))
    for engine in (rollout, reference_rollout):
        coarse = engine(p.robot, p.trajectory, x, p.initial_rotation, p.task.base_position,
                        Discretization(4, 6), momentum=h)
        assert np.isnan(coarse.final_position).all()
        fine = engine(p.robot, p.trajectory, x, p.initial_rotation, p.task.base_position,
                      Discretization(16, 6), momentum=h)
        assert np.isfinite(fine.final_position).all()
    with pytest.raises(PlannerError, match="too few for the base's rotation"):
        planner.load_problem(base_twist=[0, 0, 0, 1.0, 0, 0], rollout={"steps": 8})
    moving = planner.load_problem(base_twist=[0, 0, 0, 1.0, 0, 0], target_joints=[0.1] * 6)
    assert moving.ranking_problem.discretization.steps == 16  # 8 s at 1 rad/s, 0.5 rad a step
    assert moving.coarse_discretization.steps == 16
