"""Flags travel with the plan, and nothing is left unchecked in silence (issue 29, items 4-5).

A flagged plan (result.json ``warnings``) exported by ``python -m planner.export`` or
``python -m planner.solve --export`` exits 3, repeats each warning on stderr and carries it in
every file; a robot without collision geometry is planned with one warning that says so.
"""

import contextlib
import csv
import io
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml
from conftest import PAPER_URDF, ROOT
from rosbags.rosbag2 import Reader

from planner import export, solve
from planner.export import rosbag

#: The paper's case in 1 s instead of 8 s: the same path is 8x faster, over its limits.
ONE_SECOND = "[task]\nduration = 1.0\n"


def warning_lines(err: str) -> list:
    return [line for line in err.splitlines() if line.startswith("warning: ")]


def evaluate(out, *extra):
    """python -m planner.solve of the paper's family at its neutral shape (no search)."""
    return solve.main(["--coefficients", *["0"] * 12, "--out", str(out), "--quiet", "--workers",
                       "1", *extra])


@pytest.fixture(scope="module")
def flagged(tmp_path_factory):
    """The 1 s plan with its --export files, and the warnings its solve printed."""
    folder = tmp_path_factory.mktemp("one_second")
    (folder / "one.toml").write_text(ONE_SECOND)
    out, err = folder / "out", io.StringIO()
    with contextlib.redirect_stderr(err):
        code = evaluate(out, "--config", str(folder / "one.toml"), "--export", "20")
    return out, code, err.getvalue()


def read_csv(path):
    """Comment lines (``#``), the header and the table of a CSV export."""
    with open(path, newline="") as fh:
        lines = fh.read().splitlines()
    comments = [line for line in lines if line.startswith("#")]
    rows = list(csv.reader(line for line in lines if not line.startswith("#")))
    return comments, rows[0], np.array(rows[1:], dtype=float)


def test_the_one_second_plan_is_flagged_and_its_exports_carry_the_flags(flagged):
    out, code, err = flagged
    doc = json.loads((out / "result.json").read_text())
    assert code == 3 and doc["warnings"] and any("limit" in w for w in doc["warnings"])
    assert warning_lines(err) == [f"warning: {w}" for w in doc["warnings"]]
    names = export.EXPORT_NAMES
    comments, header, table = read_csv(out / names["csv"])
    assert comments == [f"# warning: {w}" for w in doc["warnings"]]
    assert header == export.csv_columns(doc["joint_names"]) and table.shape[0] == 21
    assert (out / names["csv"]).read_text().startswith("# warning: ")  # before the header
    assert json.loads((out / names["jtraj"]).read_text())["warnings"] == doc["warnings"]
    with Reader(out / names["rosbag2"]) as reader:
        assert reader.message_count == 2
    meta = (out / names["rosbag2"] / "metadata.yaml").read_text()
    assert rosbag.WARNINGS_KEY in meta


@pytest.mark.parametrize("fmt", export.FORMATS)
def test_export_of_a_flagged_plan_exits_3_with_the_warnings(flagged, tmp_path, capfd, fmt):
    out, _, _ = flagged
    doc = json.loads((out / "result.json").read_text())
    target = tmp_path / ("bag" if fmt == "rosbag2" else f"x.{fmt}")
    assert export.main([str(out / "result.json"), "--format", fmt, "--rate", "10", "--out",
                        str(target)]) == 3
    err = capfd.readouterr().err
    assert warning_lines(err) == [f"warning: {w}" for w in doc["warnings"]]
    assert err.count("\n") == len(doc["warnings"])  # nothing else, no error line
    if fmt == "csv":
        assert read_csv(target)[0] == [f"# warning: {w}" for w in doc["warnings"]]
    elif fmt == "jtraj":
        assert json.loads(target.read_text())["warnings"] == doc["warnings"]
    else:
        meta = yaml.safe_load((target / "metadata.yaml").read_text())
        custom = meta["rosbag2_bagfile_information"]["custom_data"]
        assert json.loads(custom[rosbag.WARNINGS_KEY]) == doc["warnings"]


def test_a_clean_plan_exports_without_flags(tmp_path, capfd):
    """The 8 s plan is within its limits: exit 0, no comment line, no ``warnings`` key."""
    assert evaluate(tmp_path / "out") == 0
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    assert doc["warnings"] == [] and doc["collision_checked"] is True
    for fmt, name in (("csv", "x.csv"), ("jtraj", "x.json"), ("rosbag2", "bag")):
        assert export.main([str(tmp_path / "out" / "result.json"), "--format", fmt,
                            "--rate", "5", "--out", str(tmp_path / name)]) == 0
    assert capfd.readouterr().err == ""
    assert (tmp_path / "x.csv").read_text().startswith("t [s],")
    assert "warnings" not in json.loads((tmp_path / "x.json").read_text())
    assert rosbag.WARNINGS_KEY not in (tmp_path / "bag" / "metadata.yaml").read_text()


def test_a_warning_is_one_comment_line_without_double_quotes():
    """A multi-line or quoted warning cannot open a CSV field that swallows the header."""
    doc = {"warnings": ['pair "a,b"\n  touches']}
    flags = export.plan_flags(doc)
    assert flags == ('pair "a,b" touches',)
    samples = export.Samples(["j"], np.array([0]), np.zeros(1), np.zeros((1, 1)),
                             np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 3)),
                             np.array([[1.0, 0, 0, 0]]), np.array([False]), "root_joint", flags)
    text = export.to_csv(samples)
    assert text.splitlines()[0] == "# warning: pair 'a,b' touches"
    assert list(csv.reader(text.splitlines()[1:]))[0][0] == "t [s]"


@pytest.mark.parametrize("bad", [3, "one", [1, 2], [["x"]]])
def test_malformed_warnings_are_one_error_line(flagged, tmp_path, capfd, bad):
    out, _, _ = flagged
    doc = dict(json.loads((out / "result.json").read_text()), warnings=bad)
    (tmp_path / "r.json").write_text(json.dumps(doc))
    target = tmp_path / "x.csv"
    assert export.main([str(tmp_path / "r.json"), "--out", str(target)]) == 2
    err = capfd.readouterr().err
    assert err.startswith("error: ") and "'warnings'" in err and err.count("\n") == 1
    assert not target.exists()


def bare_urdf(folder):
    """robots/paper_6dof.urdf with every <collision> element stripped."""
    text = re.sub(r"<collision>.*?</collision>", "", PAPER_URDF.read_text(), flags=re.S)
    assert "<collision" not in text and "<visual" in text
    path = folder / "bare.urdf"
    path.write_text(text)
    return path


def test_a_robot_without_collision_geometry_is_flagged_not_silent(tmp_path, capfd):
    urdf = bare_urdf(tmp_path)
    assert solve.main(["--robot", str(urdf), "--coefficients", *["0"] * 12, "--workers", "1",
                       "--out", str(tmp_path / "out")]) == 3
    captured = capfd.readouterr()
    lines = warning_lines(captured.err)
    assert len(lines) == 1 and lines[0].startswith("warning: collision was not checked: ")
    assert "no <collision> element" in lines[0] and str(urdf) in lines[0]
    assert "collision NOT checked (no collision geometry to check)" in captured.out
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    assert doc["collision_checked"] is False and doc["collision"] is None
    assert doc["collision_free"] is None and doc["warnings"] == [lines[0][len("warning: "):]]


def test_clearance_zero_turns_the_check_off_by_choice(tmp_path, capfd):
    """``clearance = 0`` is the user's choice: recorded in result.json, no warning, exit 0."""
    (tmp_path / "c.toml").write_text("[task]\nclearance = 0.0\n")
    assert evaluate(tmp_path / "out", "--config", str(tmp_path / "c.toml")) == 0
    assert warning_lines(capfd.readouterr().err) == []
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    assert doc["collision_checked"] is False and doc["collision"] is None


@pytest.mark.slow
def test_the_searched_one_second_plan_stays_flagged_through_both_commands(tmp_path):
    """``python -m planner.solve --export`` of the 1 s paper case (2 generations), then
    ``python -m planner.export`` of its result.json, as processes: exit 3 both, the warnings."""
    (tmp_path / "one.toml").write_text(ONE_SECOND)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    solved = subprocess.run([sys.executable, "-m", "planner.solve", "--config", "one.toml",
                             "--generations", "2", "--workers", "1", "--export", "--quiet",
                             "--out", "out"], cwd=tmp_path, env=env, capture_output=True,
                            text=True, timeout=300)
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    assert solved.returncode == 3 and doc["warnings"], solved.stderr
    assert warning_lines(solved.stderr) == [f"warning: {w}" for w in doc["warnings"]]
    assert read_csv(tmp_path / "out" / export.EXPORT_NAMES["csv"])[0] == [
        f"# warning: {w}" for w in doc["warnings"]]
    exported = subprocess.run([sys.executable, "-m", "planner.export", "out/result.json",
                               "--format", "jtraj", "--out", "plan.json"], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=300)
    assert exported.returncode == 3, exported.stderr
    assert exported.stderr.splitlines() == [f"warning: {w}" for w in doc["warnings"]]
    assert json.loads((tmp_path / "plan.json").read_text())["warnings"] == doc["warnings"]
