"""``[task] approach_distance``: the pre-grasp pose, then the straight approach onto the target.

The saved approach is checked without the planner's rollout or kinematics: its joints are the
segment rebuilt from result.json by the export, the base pose is integrated here from the saved
base pose at the approach's start (Pinocchio's centroidal map, zero momentum, the exponential
midpoint rule on fine steps), and the end effector is placed by Pinocchio.
"""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pinocchio as pin
import pytest

from planner.cli.solve import main
from planner.config.assemble import robot_from_settings
from planner.config.files import load_settings
from planner.core.errors import TaskError
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.export.formats import trajectory_from_result
from planner.model.ik import solve_ik
from planner.problem.task import Task
from planner.results.json_schema import shipped_schema

ROOT = Path(__file__).resolve().parent.parent
DISTANCE = 0.05
#: Fine integration steps of the base over the approach; every 10th is checked (2001 instants).
STEPS = 20000


def _ee_frame(robot, data, q):
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.ee_frame_id]


@pytest.fixture(scope="module")
def paper():
    """(settings, robot, target quaternion): the paper's target in the end effector's own
    orientation there at the IK solution nearest Theta_0 (a reachable pose)."""
    settings = load_settings()
    robot = robot_from_settings(settings)
    task = settings.task
    ik = solve_ik(robot, task.target_position, task.base_position, task.base_quaternion_wxyz,
                  task.joint_initial)
    data = robot.model.createData()
    frame = _ee_frame(robot, data, robot.configuration(task.base_position,
                                                       task.base_quaternion_wxyz, ik.joints))
    return settings, robot, rotation_to_quaternion_wxyz(frame.rotation)


def _config(tmp_path: Path, quat, extra: str) -> Path:
    path = tmp_path / "approach.toml"
    path.write_text(f"[task]\ntarget_orientation_wxyz = {list(map(float, quat))}\n{extra}")
    return path


# -- the task --------------------------------------------------------------------------------

def test_pre_grasp_point_is_d_back_along_the_target_z_axis(paper):
    settings, _, quat = paper
    task = Task(settings.task.base_position, settings.task.base_quaternion_wxyz,
                settings.task.joint_initial, target_position=settings.task.target_position,
                target_orientation_wxyz=quat, approach_distance=DISTANCE)
    z = quaternion_wxyz_to_rotation(quat)[:, 2]
    np.testing.assert_allclose(task.approach_axis, z, atol=1e-15)
    np.testing.assert_allclose(task.target_position - task.reach_position, DISTANCE * z,
                               atol=1e-15)
    off = Task(settings.task.base_position, settings.task.base_quaternion_wxyz,
               settings.task.joint_initial, target_position=settings.task.target_position,
               target_orientation_wxyz=quat)
    assert off.reach_position is off.target_position and off.approach_axis is None


@pytest.mark.parametrize("value, words", [(-0.01, "(0, 1] m"), (1.5, "(0, 1] m"),
                                          (float("nan"), "(0, 1] m"), (True, "(0, 1] m")])
def test_task_refuses_bad_distances(paper, value, words):
    settings, _, quat = paper
    with pytest.raises(TaskError, match="approach_distance") as err:
        Task(settings.task.base_position, settings.task.base_quaternion_wxyz,
             settings.task.joint_initial, target_position=settings.task.target_position,
             target_orientation_wxyz=quat, approach_distance=value)
    assert words in str(err.value)


def test_task_needs_an_orientation(paper):
    settings = paper[0]
    with pytest.raises(TaskError, match="target_orientation_wxyz"):
        Task(settings.task.base_position, settings.task.base_quaternion_wxyz,
             settings.task.joint_initial, target_position=settings.task.target_position,
             approach_distance=DISTANCE)


@pytest.mark.slow
@pytest.mark.parametrize("text, words", [
    ("approach_distance = 0.05\n", "target_orientation_wxyz"),
    ("approach_distance = 1.5\n", "(0, 1] m"),
    ("approach_distance = -0.05\n", "(0, 1] m"),
    ('approach_distance = "far"\n', "number"),
])
def test_bad_inputs_exit_2(tmp_path, capfd, text, words):
    config = tmp_path / "bad.toml"
    config.write_text("[task]\n" + text)
    out = tmp_path / "out"
    code = main(["--config", str(config), "--out", str(out), "--quiet", "--generations", "1"])
    err = capfd.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), err
    assert "approach_distance" in err[0] and words in err[0]
    assert not out.exists()


# -- a whole plan ----------------------------------------------------------------------------

def _base_path(robot, segment, q0, steps: int = STEPS) -> np.ndarray:
    """Configurations (steps + 1, nq) along ``segment`` from ``q0``, zero momentum.

    Each step: the joints and rates at its midpoint, the base twist from Pinocchio's centroidal
    map (``A_b v_b + A_m theta_dot = 0``), ``pin.integrate`` over the step.
    """
    model, data = robot.model, robot.model.createData()
    h = segment.duration / steps
    theta_mid, rate_mid = segment.evaluate((np.arange(steps) + 0.5) * h, derivatives=1)
    theta_ends = segment.evaluate(np.arange(steps + 1) * h, derivatives=0)[0]
    out = np.empty((steps + 1, model.nq))
    q, v = np.array(q0, dtype=float), np.zeros(model.nv)
    out[0] = q
    for k in range(steps):
        q_mid = q.copy()
        q_mid[7:] = theta_mid[k]
        ag = pin.computeCentroidalMap(model, data, q_mid)
        v[:6] = np.linalg.solve(ag[:, :6], -ag[:, 6:] @ rate_mid[k])
        q = pin.integrate(model, q, h * v)
        q[7:] = theta_ends[k + 1]
        out[k + 1] = q
    return out


@pytest.mark.slow
def test_approach_moves_straight_onto_the_target(paper, tmp_path, capfd):
    """Exit 0; the approach starts at the pre-grasp pose, stays on the axis with the orientation
    held at 2001 instants, ends on the target pose, and keeps the joint limits."""
    settings, robot, quat = paper
    out = tmp_path / "out"
    code = main(["--config", str(_config(tmp_path, quat, f"approach_distance = {DISTANCE}\n")),
                 "--out", str(out), "--quiet", "--workers", "1", "--generations", "2"])
    assert code == 0, capfd.readouterr().err
    doc = json.loads((out / "result.json").read_text())
    jsonschema.validate(doc, shipped_schema(), cls=jsonschema.Draft202012Validator)
    record = doc["approach"]
    kinds = [s["kind"] for s in doc["segments"]]
    assert kinds == ["plan", "approach"] and record["checked_instants"] >= 2001
    segments = trajectory_from_result(doc)
    approach = segments[1]
    assert approach.start_time == pytest.approx(segments[0].duration, abs=1e-12)
    assert record["duration"] == pytest.approx(approach.duration, rel=1e-12)

    # the saved base pose where the approach starts (the first motion's last sample)
    traj = doc["trajectory"]
    start = int(np.flatnonzero(np.asarray(traj["segment"]) == 1)[0]) - 1
    assert traj["t"][start] == pytest.approx(approach.start_time, abs=1e-12)
    q0 = robot.configuration(traj["base_position"][start], traj["base_quaternion_wxyz"][start],
                             approach.evaluate([0.0], derivatives=0)[0][0])
    qs = _base_path(robot, approach, q0)[::10]
    assert qs.shape[0] == 2001

    target, rot_t = np.asarray(doc["ee_target"]), quaternion_wxyz_to_rotation(quat)
    z = rot_t[:, 2]
    data = robot.model.createData()
    off, turn, along = [], [], []
    for q in qs:
        frame = _ee_frame(robot, data, q)
        rel = frame.translation - target
        off.append(np.linalg.norm(rel - (rel @ z) * z))
        along.append(rel @ z)
        turn.append(np.linalg.norm(pin.log3(frame.rotation @ rot_t.T)))
    off, turn, along = map(np.asarray, (off, turn, along))
    assert off.max() <= 1e-6 and turn.max() <= 1e-6
    assert record["max_axis_deviation"] == pytest.approx(off.max(), abs=1e-8)
    # from d before the target, monotonically onto it (the rest-to-rest profile on the line)
    assert along[0] == pytest.approx(-DISTANCE, abs=1e-6) and abs(along[-1]) <= 1e-6
    assert np.all(np.diff(along) >= -1e-9)
    # the end: the independent integration and the saved last state both on the target pose
    last = _ee_frame(robot, data, robot.configuration(traj["base_position"][-1],
                                                      traj["base_quaternion_wxyz"][-1],
                                                      traj["joints"][-1]))
    for frame in (last, _ee_frame(robot, data, qs[-1])):
        assert np.linalg.norm(frame.translation - target) <= 1e-6
        assert np.linalg.norm(pin.log3(frame.rotation @ rot_t.T)) <= 1e-6
    assert doc["reached"] and doc["warnings"] == []
    # the limits at the same instants
    t = np.linspace(0.0, approach.duration, 2001)
    _, rate, acc = approach.evaluate(t)
    assert np.all(np.abs(rate) <= np.asarray(doc["rate_limit"]))
    assert np.all(np.abs(acc) <= np.asarray(doc["acceleration_limit"]))


def test_summary_line_names_the_deviation_or_the_failure():
    from planner.results.summary import approach_line

    line = approach_line({"distance": 0.05, "duration": 0.5, "max_axis_deviation": 5.5e-10,
                          "max_orientation_deviation_deg": 1.4e-8, "checked_instants": 2001})
    assert "50 mm" in line and "5.5e-10 m" in line and "2001 instants" in line
    assert "NOT planned: no IK" in approach_line({"failed": "no IK"})


def test_an_approach_that_fails_leaves_the_plan_at_the_pre_grasp_pose(paper, monkeypatch):
    """No approach found: {"failed"} in the record, the plan ends d from the target (not
    reached), and no segment is added."""
    import planner.results.outcome as outcome
    from planner.api import load_problem
    from planner.config.files import PAPER_CONFIG
    from planner.core.errors import UnreachableTargetError
    from planner.solve.plan import evaluate_coefficients

    def no_approach(*args, **kwargs):
        raise UnreachableTargetError("no IK on the line", 1.0)

    monkeypatch.setattr(outcome, "approach_segment", no_approach)
    problem = load_problem(PAPER_CONFIG, target_orientation_wxyz=list(paper[2]),
                           approach_distance=DISTANCE, clearance=0.0)
    problem = getattr(problem, "problem", problem)
    plan = evaluate_coefficients(problem, np.zeros(problem.shape_dimension))
    out = outcome.finish(plan)
    assert out.approach == {"failed": "no IK on the line"} and len(out.segments) == 1
    assert out.ee_miss == pytest.approx(DISTANCE, abs=1e-6) and not out.reached
