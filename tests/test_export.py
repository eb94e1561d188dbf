"""Tests of planner.export.formats: resampled points are the trajectory family at its times."""

import csv
import json

import numpy as np
import pytest

from planner import export, solve
from planner.paths.paper import PaperFamily

TOL = 1e-12


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """A real result.json of coefficients that move every joint (evaluated, not optimized)."""
    out = tmp_path_factory.mktemp("plan")
    x = np.random.default_rng(17).uniform(-2.0, 2.0, 12)
    a = x * np.tile([8.0 ** -6, 8.0 ** -7], 6)
    args = ["--coefficients", *map(repr, a.tolist()), "--out", str(out), "--quiet",
            "--export", "3.3"]
    assert solve.main(args) == 0
    return out


def family(doc):
    """The paper's family built here from the fields, independently of the export's helper."""
    traj = PaperFamily(np.array(doc["joint_initial"]), np.array(doc["joint_final"]),
                           np.array(doc["joint_lower"]), np.array(doc["joint_upper"]),
                           doc["duration"])
    return traj, np.array(doc["coefficients_normalized"])


def expected(doc, t):
    traj, x = family(doc)
    return [a[0] for a in traj.evaluate(x, t, derivatives=2)]


def read_csv(path):
    """Header and table of a CSV export (a flagged plan's ``#`` comment lines skipped)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(line for line in fh if not line.startswith("#")))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("rate", ["3.3", "25", "100"])
def test_csv_round_trip_is_the_trajectory_at_its_times(result, tmp_path, rate):
    doc = json.loads((result / "result.json").read_text())
    out = tmp_path / "plan.csv"
    assert export.main([str(result / "result.json"), "--rate", rate, "--out", str(out)]) == 0
    header, table = read_csv(out)
    n = len(doc["joint_names"])
    assert header == export.csv_columns(doc["joint_names"])
    assert header[1] == f"{doc['joint_names'][0]}.position [rad]"
    t = table[:, 0]
    assert t[0] == 0.0 and t[-1] == doc["duration"]
    assert np.all(np.diff(t) > 0) and np.diff(t).max() <= 1.0 / float(rate) + 1e-9
    theta, rate_, acc = expected(doc, t)
    np.testing.assert_allclose(table[:, 1:1 + n], theta, rtol=0, atol=TOL)
    np.testing.assert_allclose(table[:, 1 + n:1 + 2 * n], rate_, rtol=0, atol=TOL)
    np.testing.assert_allclose(table[:, 1 + 2 * n:1 + 3 * n], acc, rtol=0, atol=TOL)
    # boundary conditions (3.3): rest to rest from theta_0 to theta_d
    np.testing.assert_allclose(table[0, 1:1 + n], doc["joint_initial"], atol=TOL)
    np.testing.assert_allclose(table[-1, 1:1 + n], doc["joint_final"], atol=TOL)
    np.testing.assert_allclose(table[[0, -1], 1 + n:1 + 3 * n], 0.0, atol=1e-9)
    # the base pose: unit quaternions, the initial pose at t = 0, the plan's final pose at t_f
    base = table[:, 1 + 3 * n:]
    np.testing.assert_allclose(np.linalg.norm(base[:, 3:], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(base[0, :3], doc["base_initial"]["position"], atol=TOL)
    np.testing.assert_allclose(base[-1, :3], doc["base_final"]["position"], atol=1e-8)
    np.testing.assert_allclose(base[-1, 3:], doc["base_final"]["quaternion_wxyz"], atol=1e-8)


def test_base_pose_is_the_rollout_of_the_plan(result, tmp_path):
    """At 25 Hz the 8 s plan has the 200 steps of result.json's own sampled rollout."""
    doc = json.loads((result / "result.json").read_text())
    samples = export.resample(doc, 25.0)
    stored = doc["trajectory"]
    np.testing.assert_allclose(samples.t, stored["t"], atol=TOL)
    np.testing.assert_allclose(samples.base_position, stored["base_position"], atol=1e-12)
    np.testing.assert_allclose(samples.base_quaternion_wxyz, stored["base_quaternion_wxyz"],
                               atol=1e-12)
    # between step boundaries (3.3 Hz does not divide 8 s) the pose lies on the path: it moves
    # less between neighbouring samples than the whole plan does
    coarse = export.resample(doc, 3.3)
    jumps = np.linalg.norm(np.diff(coarse.base_position, axis=0), axis=1)
    assert jumps.max() < 0.2 * np.linalg.norm(
        np.subtract(doc["base_final"]["position"], doc["base_initial"]["position"])) + 1e-6


def test_jtraj_round_trip_is_a_joint_trajectory_message(result, tmp_path):
    doc = json.loads((result / "result.json").read_text())
    out = tmp_path / "plan.json"
    assert export.main([str(result / "result.json"), "--format", "jtraj", "--rate", "30",
                        "--out", str(out)]) == 0
    msg = json.loads(out.read_text())
    assert msg["joint_names"] == doc["joint_names"]
    ns = np.array([p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"]
                   for p in msg["points"]])
    assert all(0 <= p["time_from_start"]["nanosec"] < 10**9 for p in msg["points"])
    assert ns[0] == 0 and ns[-1] == round(doc["duration"] * 1e9) and np.all(np.diff(ns) > 0)
    theta, rate_, acc = expected(doc, ns / 1e9)
    for key, want in (("positions", theta), ("velocities", rate_), ("accelerations", acc)):
        got = np.array([p[key] for p in msg["points"]])
        np.testing.assert_allclose(got, want, rtol=0, atol=TOL, err_msg=key)


def test_solve_export_writes_both_formats_next_to_result(result, tmp_path):
    doc = json.loads((result / "result.json").read_text())
    header, table = read_csv(result / export.EXPORT_NAMES["csv"])
    assert header == export.csv_columns(doc["joint_names"])
    # 3.3 Hz over 8 s: 27 grid times (0 .. 7.88 s) and t_f
    assert table.shape[0] == 28
    msg = json.loads((result / export.EXPORT_NAMES["jtraj"]).read_text())
    assert len(msg["points"]) == table.shape[0]
    np.testing.assert_allclose(np.array([p["positions"] for p in msg["points"]]),
                               table[:, 1:1 + len(doc["joint_names"])], atol=TOL)


def _bad_results(tmp_path, result):
    doc = json.loads((result / "result.json").read_text())
    files = {}
    files["missing"] = tmp_path / "none.json"
    (tmp_path / "text.json").write_text("{not json")
    files["not-json"] = tmp_path / "text.json"
    (tmp_path / "list.json").write_text("[1, 2]")
    files["not-object"] = tmp_path / "list.json"
    for key in ("coefficients_normalized", "joint_final", "duration"):
        broken = {k: v for k, v in doc.items() if k != key}
        if "segments" in doc:  # the plan's motion segments, when the result has them
            broken["segments"] = [{k: v for k, v in seg.items() if k != key}
                                  for seg in doc["segments"]]
        (tmp_path / f"no-{key}.json").write_text(json.dumps(broken))
        files[f"no-{key}"] = tmp_path / f"no-{key}.json"
    short = dict(doc, coefficients_normalized=doc["coefficients_normalized"][:3])
    if "segments" in doc:
        short["segments"] = [dict(seg, coefficients_normalized=seg["coefficients_normalized"][:3])
                             for seg in doc["segments"]]
    (tmp_path / "short.json").write_text(json.dumps(short))
    files["short"] = tmp_path / "short.json"
    return files


BAD = {
    "missing": ("missing", [], "not found"),
    "not-json": ("not-json", [], "not valid JSON"),
    "not-object": ("not-object", [], "not a JSON object"),
    "no-coefficients": ("no-coefficients_normalized", [], "'coefficients_normalized'"),
    "no-joint_final": ("no-joint_final", [], "'joint_final'"),
    "no-duration": ("no-duration", [], "'duration'"),
    "short-coefficients": ("short", [], "12 finite numbers"),
    "rate-zero": (None, ["--rate", "0"], "[0.001, 1e+06] Hz"),
    "rate-negative": (None, ["--rate", "-5"], "[0.001, 1e+06] Hz"),
    "rate-nan": (None, ["--rate", "nan"], "[0.001, 1e+06] Hz"),
    "rate-text": (None, ["--rate", "fast"], "'fast'"),
    "format": (None, ["--format", "bag"], "bag"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_error_line_and_nothing_written(result, tmp_path, capfd, case):
    name, extra, words = BAD[case]
    path = result / "result.json" if name is None else _bad_results(tmp_path, result)[name]
    out = tmp_path / "out" / "x.csv"
    out.parent.mkdir()
    assert export.main([str(path), *extra, "--out", str(out)]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and words in err, err
    assert list(out.parent.iterdir()) == []


@pytest.mark.parametrize("where", ["folder", "missing-folder"])
def test_bad_out_is_one_error_line(result, tmp_path, capfd, where):
    out = tmp_path if where == "folder" else tmp_path / "nope" / "x.csv"
    assert export.main([str(result / "result.json"), "--out", str(out)]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: --out") and err.count("\n") == 1
    assert not (tmp_path / "nope").exists()


def test_solve_rejects_a_bad_export_rate_before_planning(tmp_path, capfd):
    assert solve.main(["--export", "0", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "rate" in capfd.readouterr().err
    assert not (tmp_path / "o").exists()


def two_segments(doc):
    """The plan, then a second rest-to-rest move (like the paper's correction) after it."""
    end = np.array(doc["joint_final"]) + 0.05 * np.cos(np.arange(len(doc["joint_final"])))
    plan = {k: doc[k] for k in ("joint_initial", "joint_final", "duration",
                                "coefficients_normalized")}
    second = {"joint_initial": doc["joint_final"], "joint_final": end.tolist(),
              "duration": 2.0, "coefficients_normalized": [0.3] * len(doc["coefficients"])}
    return dict(doc, segments=[dict(plan, kind="plan", start_time=0.0),
                               dict(second, kind="correction", start_time=doc["duration"])])


def test_segments_are_resampled_one_after_the_other(result):
    from planner.core.lie import quaternion_wxyz_to_rotation
    from planner.dynamics.rollout import Discretization, rollout
    from planner.model.robot import load_robot

    doc = two_segments(json.loads((result / "result.json").read_text()))
    samples = export.resample(doc, 25.0)
    t_f = doc["duration"]
    assert samples.t[0] == 0.0 and samples.t[-1] == t_f + 2.0
    for seg in doc["segments"]:
        traj, x = family(seg | {"joint_lower": doc["joint_lower"],
                                "joint_upper": doc["joint_upper"]})
        inside = (samples.t >= seg["start_time"]) & (
            samples.t <= seg["start_time"] + seg["duration"])
        want = [a[0] for a in traj.evaluate(x, samples.t[inside] - seg["start_time"])]
        for got, expect in zip((samples.positions, samples.velocities, samples.accelerations),
                               want):
            np.testing.assert_allclose(got[inside], expect, rtol=0, atol=TOL)
    # the base: the plan's own final pose at t_f, then the second move rolled out from there
    at_tf = np.flatnonzero(samples.t == t_f)[0]
    np.testing.assert_allclose(samples.base_position[at_tf], doc["base_final"]["position"],
                               atol=1e-9)
    robot = load_robot(doc["robot"])
    traj, x = family(doc["segments"][1] | {"joint_lower": doc["joint_lower"],
                                           "joint_upper": doc["joint_upper"]})
    rot0 = quaternion_wxyz_to_rotation(np.array(doc["base_final"]["quaternion_wxyz"]))
    moved = rollout(robot, traj, x[None], rot0, np.array(doc["base_final"]["position"]),
                    Discretization(50, 6))
    np.testing.assert_allclose(samples.base_position[-1], moved.final_position[0], atol=1e-9)
    assert not np.allclose(samples.base_position[-1], samples.base_position[at_tf], atol=1e-6)


def test_bad_segments_are_one_error_line(result, tmp_path, capfd):
    doc = two_segments(json.loads((result / "result.json").read_text()))
    del doc["segments"][1]["joint_final"]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    assert export.main([str(path), "--out", str(tmp_path / "x.csv")]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: ") and "'joint_final'" in err and err.count("\n") == 1


def test_the_result_reads_back_as_the_outcomes_segments(result):
    """The export rebuilds the outcome's own Segment type: one per ``segments`` entry, each
    with the kind, start, end joints and coefficients the document wrote."""
    from planner.export.formats import trajectory_from_result
    from planner.results.outcome import Segment

    doc = two_segments(json.loads((result / "result.json").read_text()))
    read = trajectory_from_result(doc)
    assert [type(s) for s in read] == [Segment, Segment]
    for seg, entry in zip(read, doc["segments"]):
        assert seg.kind == entry.get("kind", "plan")
        assert seg.start_time == entry["start_time"]
        assert seg.trajectory.duration == entry["duration"]
        np.testing.assert_array_equal(seg.shape, entry["coefficients_normalized"])
        np.testing.assert_array_equal(seg.theta_final, entry["joint_final"])
        np.testing.assert_array_equal(seg.trajectory.theta_initial, entry["joint_initial"])
