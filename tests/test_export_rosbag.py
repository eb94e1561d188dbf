"""Tests of planner.export.rosbag: a ROS 2 bag of a real result.json, read back with rosbags."""

import csv
import json
import os
import re

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from planner import export, solve
from planner.export import rosbag
from planner.model.robot import load_robot

TOL = 1e-12


def evaluate(out, *extra):
    """python -m planner.solve of coefficients that move every joint (evaluated, not optimized)."""
    x = np.random.default_rng(17).uniform(-2.0, 2.0, 12)
    a = x * np.tile([8.0 ** -6, 8.0 ** -7], 6)
    return solve.main(["--coefficients", *map(repr, a.tolist()), "--out", str(out), "--quiet",
                       *extra])


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """A real result.json, with its --export files at 7 Hz."""
    out = tmp_path_factory.mktemp("plan")
    assert evaluate(out, "--export", "7") == 0
    return out


def read_csv(path):
    """Header and table of a CSV export (a flagged plan's ``#`` comment lines skipped)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(line for line in fh if not line.startswith("#")))
    return rows[0], np.array(rows[1:], dtype=float)


def read_bag(path):
    """Every message of the bag, [(topic, msgtype, timestamp, message)], and the counts."""
    store = rosbag.typestore()
    with Reader(path) as reader:
        read = [(c.topic, c.msgtype, stamp, store.deserialize_cdr(raw, c.msgtype))
                for c, stamp, raw in reader.messages()]
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert reader.message_count == len(read)
    return read, counts


def check_bag_against_exports(bag, csv_path, jtraj_path, doc):
    """The bag's two messages equal the CSV and jtraj exports of the same rate, point by point."""
    read, counts = read_bag(bag)
    assert [(topic, msgtype) for topic, msgtype, _, _ in read] == list(rosbag.TOPICS.items())
    assert counts == dict.fromkeys(rosbag.TOPICS, 1)
    assert all(stamp == 0 for _, _, stamp, _ in read)
    joints, base = (message for _, _, _, message in read)
    header, table = read_csv(csv_path)
    msg = json.loads(jtraj_path.read_text())
    n = len(doc["joint_names"])
    # the joint trajectory: names, one point per CSV row, at the jtraj's exact times
    assert joints.joint_names == doc["joint_names"] == msg["joint_names"]
    assert (joints.header.stamp.sec, joints.header.stamp.nanosec) == (0, 0)
    assert len(joints.points) == table.shape[0] == len(msg["points"]) > 2
    for k, (point, want) in enumerate(zip(joints.points, msg["points"])):
        assert (point.time_from_start.sec, point.time_from_start.nanosec) == (
            want["time_from_start"]["sec"], want["time_from_start"]["nanosec"])
        assert point.time_from_start.sec + point.time_from_start.nanosec / 1e9 == \
            pytest.approx(table[k, 0], abs=1e-15)
        for i, key in enumerate(("positions", "velocities", "accelerations")):
            np.testing.assert_allclose(getattr(point, key), table[k, 1 + i * n:1 + (i + 1) * n],
                                       rtol=0, atol=TOL, err_msg=f"{key} at point {k}")
            np.testing.assert_allclose(getattr(point, key), want[key], rtol=0, atol=TOL)
        assert point.effort.size == 0
    # the base pose: the free flyer in the inertial frame, at the same times, as the CSV's
    assert base.joint_names == ["root_joint"] and base.header.frame_id == rosbag.INERTIAL_FRAME
    assert len(base.points) == len(joints.points)
    base_table = table[:, 1 + 3 * n:]
    for k, (point, joint_point) in enumerate(zip(base.points, joints.points)):
        assert point.time_from_start == joint_point.time_from_start
        (transform,) = point.transforms
        assert point.velocities == [] and point.accelerations == []
        p, q = transform.translation, transform.rotation
        np.testing.assert_allclose([p.x, p.y, p.z, q.w, q.x, q.y, q.z], base_table[k], rtol=0,
                                   atol=TOL, err_msg=f"base pose at point {k}")
    first, last = base.points[0].transforms[0], base.points[-1].transforms[0]
    np.testing.assert_allclose([first.translation.x, first.translation.y, first.translation.z],
                               doc["base_initial"]["position"], atol=TOL)
    np.testing.assert_allclose([last.translation.x, last.translation.y, last.translation.z],
                               doc["base_final"]["position"], atol=1e-8)
    np.testing.assert_allclose([last.rotation.w, last.rotation.x, last.rotation.y,
                                last.rotation.z], doc["base_final"]["quaternion_wxyz"],
                               atol=1e-8)
    return joints, base


@pytest.mark.parametrize("rate", ["7", "3.3"])
def test_bag_reads_back_as_the_csv_and_jtraj_exports(result, tmp_path, rate):
    path = str(result / "result.json")
    doc = json.loads((result / "result.json").read_text())
    for fmt, out in (("csv", "p.csv"), ("jtraj", "p.json"), ("rosbag2", "bag")):
        assert export.main([path, "--format", fmt, "--rate", rate, "--out",
                            str(tmp_path / out)]) == 0
    joints, _ = check_bag_against_exports(tmp_path / "bag", tmp_path / "p.csv",
                                          tmp_path / "p.json", doc)
    ns = [p.time_from_start.sec * 10**9 + p.time_from_start.nanosec for p in joints.points]
    assert ns[0] == 0 and ns[-1] == round(doc["duration"] * 1e9)
    # the bag's metadata: format version 8 on sqlite3, the files it lists and nothing else
    meta = (tmp_path / "bag" / "metadata.yaml").read_text()
    assert re.search(r"^  version: 8$", meta, re.M) and "storage_identifier: sqlite3" in meta
    assert sorted(os.listdir(tmp_path / "bag")) == ["bag.db3", "metadata.yaml"]
    assert sorted(os.listdir(tmp_path)) == ["bag", "p.csv", "p.json"]  # no staging left


def test_solve_export_writes_the_bag_next_to_result(result):
    doc = json.loads((result / "result.json").read_text())
    names = export.EXPORT_NAMES
    check_bag_against_exports(result / names["rosbag2"], result / names["csv"],
                              result / names["jtraj"], doc)


def test_solve_export_again_replaces_the_bag_in_out(tmp_path):
    assert evaluate(tmp_path, "--export", "2") == 0
    assert evaluate(tmp_path, "--export", "5") == 0
    bag = tmp_path / export.EXPORT_NAMES["rosbag2"]
    assert [len(m.points) for *_, m in read_bag(bag)[0]] == [41, 41]
    assert sorted(os.listdir(bag)) == ["metadata.yaml", "trajectory.rosbag2.db3"]


def test_an_old_bag_is_replaced_whole(result, tmp_path):
    bag = tmp_path / "bag"
    path = str(result / "result.json")
    assert export.main([path, "--format", "rosbag2", "--rate", "2", "--out", str(bag)]) == 0
    (bag / "old.mcap").write_bytes(b"an old storage file")  # a bag file the new one does not have
    assert export.main([path, "--format", "rosbag2", "--rate", "5", "--out", str(bag)]) == 0
    joints = read_bag(bag)[0][0][3]
    assert len(joints.points) == 41  # 5 Hz over 8 s, not 2 Hz
    assert sorted(os.listdir(bag)) == ["bag.db3", "metadata.yaml"]
    assert os.listdir(tmp_path) == ["bag"]


def test_a_failed_write_leaves_the_old_bag_and_nothing_else(result, tmp_path, monkeypatch,
                                                             capfd):
    bag = tmp_path / "bag"
    path = str(result / "result.json")
    assert export.main([path, "--format", "rosbag2", "--rate", "2", "--out", str(bag)]) == 0
    before = {name: (bag / name).read_bytes() for name in os.listdir(bag)}
    real = rosbag.write_rosbag2

    def half_then_fail(samples, where):
        real(samples, where)  # the whole new bag exists in the staging folder, then it fails
        raise rosbag.OutputError(f"cannot write the bag {where}: disk full")

    monkeypatch.setattr(rosbag, "write_rosbag2", half_then_fail)
    assert export.main([path, "--format", "rosbag2", "--rate", "5", "--out", str(bag)]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1 and f"bag {bag}:" in err, err
    assert {name: (bag / name).read_bytes() for name in os.listdir(bag)} == before
    assert os.listdir(tmp_path) == ["bag"]


def _not_a_bag(tmp_path, kind):
    out = tmp_path / "target"
    if kind == "file":
        out.write_text("keep me")
    elif kind == "folder-of-other-files":
        out.mkdir()
        (out / "notes.txt").write_text("keep me")
    elif kind == "folder-without-metadata":
        out.mkdir()
        (out / "x.db3").write_text("keep me")
    elif kind == "folder-with-subfolder":
        out.mkdir()
        (out / "metadata.yaml").write_text("keep me")
        (out / "sub").mkdir()
    elif kind == "symlink":
        (tmp_path / "real").mkdir()
        out.symlink_to(tmp_path / "real")
    return out


BAD_OUT = {
    "file": "is a file, not a folder",
    "folder-of-other-files": "not a rosbag2 bag (it holds notes.txt)",
    "folder-without-metadata": "no metadata.yaml",
    "folder-with-subfolder": "not a rosbag2 bag (it holds sub)",
    "symlink": "is a symlink",
}


def _tree(folder):
    return sorted((str(p.relative_to(folder)), p.is_symlink() or not p.is_file()
                   or p.read_text()) for p in folder.rglob("*"))


@pytest.mark.parametrize("kind", sorted(BAD_OUT))
def test_an_out_that_is_not_a_bag_is_refused_and_kept(result, tmp_path, capfd, kind):
    out = _not_a_bag(tmp_path, kind)
    before = _tree(tmp_path)
    assert export.main([str(result / "result.json"), "--format", "rosbag2", "--out",
                        str(out)]) == 2
    err = capfd.readouterr().err
    assert err.startswith(f"error: --out {out} ") and err.count("\n") == 1, err
    assert BAD_OUT[kind] in err, err
    assert _tree(tmp_path) == before


def test_an_empty_folder_becomes_the_bag(result, tmp_path):
    (tmp_path / "bag").mkdir()
    assert export.main([str(result / "result.json"), "--format", "rosbag2", "--rate", "1",
                        "--out", str(tmp_path / "bag")]) == 0
    assert len(read_bag(tmp_path / "bag")[0]) == 2


@pytest.mark.parametrize("case", ["missing-parent", "bad-result", "bad-rate"])
def test_bad_input_writes_no_bag(result, tmp_path, capfd, case):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"robot": "x"}))
    path = bad if case == "bad-result" else result / "result.json"
    out = tmp_path / ("nope/bag" if case == "missing-parent" else "bag")
    rate = ["--rate", "0"] if case == "bad-rate" else []
    assert export.main([str(path), "--format", "rosbag2", *rate, "--out", str(out)]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert sorted(os.listdir(tmp_path)) == ["bad.json"]


@pytest.mark.parametrize("kind, words", [("file", "not a folder"),
                                         ("folder-of-other-files", "not a rosbag2 bag")])
def test_solve_refuses_an_export_bag_in_the_way_before_planning(tmp_path, capfd, kind, words):
    out = tmp_path / "o"
    out.mkdir()
    _not_a_bag(out, kind).rename(out / export.EXPORT_NAMES["rosbag2"])
    before = _tree(out)
    assert solve.main(["--export", "--out", str(out), "--quiet"]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: ") and words in err and err.count("\n") == 1, err
    assert _tree(out) == before


def test_csv_header_units_follow_the_joint_kind(result, tmp_path):
    """A prismatic joint's columns are in m, m/s, m/s^2; a revolute one's in rad."""
    doc = json.loads((result / "result.json").read_text())
    text = open(doc["robot"]).read()
    urdf = tmp_path / "prismatic.urdf"
    urdf.write_text(text.replace('<joint name="joint4" type="revolute">',
                                 '<joint name="joint4" type="prismatic">'))
    samples = export.resample(doc, 1.0, robot=load_robot(urdf))
    assert samples.prismatic.tolist() == [False, False, False, True, False, False]
    header = export.to_csv(samples).splitlines()[0].split(",")
    assert header[0] == "t [s]" and "joint4.position [m]" in header
    assert "joint3.position [rad]" in header and "joint4.acceleration [m/s^2]" in header
    assert header[-7:] == ["base.x [m]", "base.y [m]", "base.z [m]", "base.qw [1]",
                           "base.qx [1]", "base.qy [1]", "base.qz [1]"]
    assert all(re.fullmatch(r"[\w.]+ \[[\w/^]+\]", h) for h in header)
