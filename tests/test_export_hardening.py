"""Hostile input to planner.export and viz.map: one error line, exit 2, nothing touched.

Hostile result.json documents (a table of edits of a real one), rates out of range, and output
paths that are not regular files (symlinks, FIFOs, a device node made in tmp_path, long names,
read-only folders), each checked for: exit 2, one ``error:`` line naming the problem, no
traceback, and the earlier output (or the thing in the way) as it was.
"""

import copy
import csv
import json
import os
import stat

import numpy as np
import pytest

from planner import export, solve
from planner.export import reading

EARLIER = "earlier output\n"


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """A real result.json (given coefficients, evaluated, not optimized)."""
    out = tmp_path_factory.mktemp("plan")
    x = np.random.default_rng(17).uniform(-2.0, 2.0, 12)
    a = x * np.tile([8.0 ** -6, 8.0 ** -7], 6)
    assert solve.main(["--coefficients", *map(repr, a.tolist()), "--out", str(out),
                       "--quiet"]) == 0
    return out / "result.json"


def _one_error(capfd, code, *words):
    err = capfd.readouterr().err
    assert code == 2, err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in err, err
    return err


def _segment(**changes):
    def edit(doc):
        doc["segments"][0].update(changes)
    return edit


def _set(key, value):
    def edit(doc):
        doc[key] = value
    return edit


def _delete(key):
    def edit(doc):
        del doc[key]
    return edit


def _base(**changes):
    def edit(doc):
        doc["base_initial"].update(changes)
    return edit


def _second_segment(**changes):
    def edit(doc):
        seg = dict(doc["segments"][0], kind="correction",
                   start_time=doc["segments"][0]["duration"])
        seg.update(changes)
        doc["segments"].append(seg)
    return edit


#: Hostile documents: an edit of the real document (or its text), and words of the error.
HOSTILE = {
    "deep-nesting": ("text", lambda text: "[" * 100_000 + "]" * 100_000, "nested too deep"),
    "deep-nesting-in-field": ("text", lambda text: text.replace(
        '"robot":', '"x": ' + "[" * 50_000 + "]" * 50_000 + ', "robot":', 1), "nested too deep"),
    "5000-digit-integer": ("text", lambda text: text.replace(
        '"duration": 8.0', '"duration": 1' + "0" * 5000, 1), "not valid JSON"),
    "400-digit-duration": (_segment(duration=10 ** 400), "'segments[0].duration'"),
    "nan-duration": ("text", lambda text: text.replace('"duration": 8.0', '"duration": NaN'),
                     "NaN"),
    "infinite-coefficient": ("text", lambda text: text.replace(
        '"coefficients_normalized": [', '"coefficients_normalized": [Infinity, ', 1),
        "Infinity"),
    "huge-duration": (_segment(duration=1e300), "'segments[0].duration'"),
    "zero-duration": (_segment(duration=0.0), "'segments[0].duration'"),
    "negative-duration": (_segment(duration=-8.0), "'segments[0].duration'"),
    "string-duration": (_segment(duration="8"), "'segments[0].duration' must be a number"),
    "bool-duration": (_segment(duration=True), "'segments[0].duration' must be a number"),
    "huge-start-time": (_segment(start_time=1e300), "'segments[0].start_time'"),
    "negative-start-time": (_segment(start_time=-1.0), "'segments[0].start_time'"),
    "gap-between-segments": (_second_segment(start_time=100.0), "'segments[1].start_time'"),
    "segments-past-range": (_second_segment(start_time=8.0, duration=1e6),
                            "the segments end at"),
    "huge-coefficient": (_segment(coefficients_normalized=[1e300] * 12),
                         "'segments[0].coefficients_normalized[0]'"),
    "coefficients-not-list": (_segment(coefficients_normalized="0.1"),
                              "'segments[0].coefficients_normalized' must be a list"),
    "string-in-joints": (_segment(joint_final=["a"] * 6), "'segments[0].joint_final[0]'"),
    "short-joint-final": (_segment(joint_final=[0.1] * 5), "'segments[0].joint_final'"),
    "no-segment-duration": (lambda doc: doc["segments"][0].pop("duration"),
                            "'segments[0]' has no 'duration' field"),
    "segments-empty": (_set("segments", []), "'segments'"),
    "segments-not-list": (_set("segments", {"a": 1}), "'segments'"),
    "segment-not-object": (_set("segments", [3]), "'segments[0]' must be an object"),
    "segment-kind-number": (_segment(kind=7), "'segments[0].kind'"),
    "retiming-lengths": (_segment(retiming={"method": "topp-ra", "s": [0.0, 1.0],
                                            "sdot": [0.0]}), "'segments[0].retiming.sdot'"),
    "retiming-not-object": (_segment(retiming=[1, 2]), "'segments[0].retiming'"),
    "fewer-joint-names": (lambda doc: doc["joint_names"].pop(), "'joint_names' has 5 names"),
    "joint-names-numbers": (_set("joint_names", [1, 2, 3, 4, 5, 6]), "'joint_names'"),
    "joint-names-missing": (_delete("joint_names"), "'joint_names'"),
    "joint-upper-short": (lambda doc: doc["joint_upper"].pop(), "'joint_upper' 5 numbers"),
    "joint-lower-huge": (_set("joint_lower", [-1e300] * 6), "'joint_lower[0]'"),
    "robot-number": (_set("robot", 5), "'robot'"),
    "robot-missing": (_delete("robot"), "'robot'"),
    "ee-frame-list": (_set("ee_frame", ["a"]), "'ee_frame'"),
    "base-missing": (_delete("base_initial"), "'base_initial'"),
    "base-not-object": (_set("base_initial", [0, 0, 0]), "'base_initial' must be an object"),
    "base-position-short": (_base(position=[0.0, 0.0]), "'base_initial.position'"),
    "base-position-huge": (_base(position=[1e300, 0.0, 0.0]), "'base_initial.position[0]'"),
    "base-quaternion-zero": (_base(quaternion_wxyz=[0.0, 0.0, 0.0, 0.0]), "unit quaternion"),
    "base-quaternion-missing": (lambda doc: doc["base_initial"].pop("quaternion_wxyz"),
                                "'base_initial' has no 'quaternion_wxyz' field"),
    "rollout-list": (_set("rollout", [6]), "'rollout' must be an object"),
    "rollout-order-5": (_set("rollout", {"order": 5}), "'rollout.order'"),
    "family-string": (_set("trajectory_family", "paper"), "'trajectory_family'"),
    "family-kind-number": (_set("trajectory_family", {"kind": 3}), "'trajectory_family.kind'"),
    "schema-version-newer": (_set("schema_version", "99.0"), "newer"),
    "empty-file": ("text", lambda text: "", "not valid JSON"),
    "not-utf8": ("bytes", lambda text: b"\xff\xfe{}", "not valid JSON"),
}


def _write_hostile(result, tmp_path, case):
    entry = HOSTILE[case]
    path = tmp_path / "hostile.json"
    text = result.read_text()
    if entry[0] == "text":
        edited = entry[1](text)
        assert edited != text or case == "empty-file"  # the edit applies to this document
        path.write_text(edited)
    elif entry[0] == "bytes":
        path.write_bytes(entry[1](text))
    else:
        doc = copy.deepcopy(json.loads(text))
        entry[0](doc)
        path.write_text(json.dumps(doc))
    return path, entry[-1]


#: The formats share the reading: every case in CSV, a few in the others.
FORMAT_CASES = [(case, "csv") for case in sorted(HOSTILE)] + [
    (case, fmt) for fmt in ("jtraj", "rosbag2")
    for case in ("deep-nesting", "nan-duration", "huge-duration", "fewer-joint-names")]


@pytest.mark.parametrize("case, fmt", FORMAT_CASES)
def test_a_hostile_result_is_one_error_line_and_the_earlier_output_intact(
        result, tmp_path, capfd, case, fmt):
    path, words = _write_hostile(result, tmp_path, case)
    out = tmp_path / "out" / ("bag" if fmt == "rosbag2" else "x.out")
    out.parent.mkdir()
    if fmt != "rosbag2":
        out.write_text(EARLIER)
    code = export.main([str(path), "--format", fmt, "--out", str(out)])
    _one_error(capfd, code, words)
    assert sorted(p.name for p in out.parent.iterdir()) == ([] if fmt == "rosbag2" else ["x.out"])
    if fmt != "rosbag2":
        assert out.read_text() == EARLIER


def test_the_real_result_passes_the_check(result):
    """The check refuses only what is wrong: the document planner.solve writes passes it."""
    reading.check_result(json.loads(result.read_text()))


def test_the_checked_fields_are_fields_of_the_result_schema():
    """The reader names fields of result.json's JSON Schema, not fields of its own."""
    from planner.results.json_schema import FIELD_TYPES, SEGMENT

    assert set(reading.FIELDS) <= set(FIELD_TYPES)
    assert set(reading.SEGMENT_FIELDS) <= set(SEGMENT["properties"])


@pytest.mark.parametrize("rate, words", [
    ("1e-300", "[0.001, 1e+06] Hz"), ("0", "[0.001, 1e+06] Hz"), ("-1", "[0.001, 1e+06] Hz"),
    ("inf", "[0.001, 1e+06] Hz"), ("nan", "[0.001, 1e+06] Hz"), ("1e7", "[0.001, 1e+06] Hz"),
    ("200000", "samples over 8 s"), ("1e400", "[0.001, 1e+06] Hz"), ("0x10", "'0x10'")])
def test_a_rate_out_of_range_is_refused_before_any_work(result, tmp_path, capfd, rate, words):
    out = tmp_path / "x.csv"
    out.write_text(EARLIER)
    _one_error(capfd, export.main([str(result), "--rate", rate, "--out", str(out)]), words)
    assert out.read_text() == EARLIER
    assert [p.name for p in tmp_path.iterdir()] == ["x.csv"]


@pytest.mark.slow
def test_a_controller_rate_is_exported(result, tmp_path):
    """2 kHz on the 8 s plan (16 001 samples, more than the rollout's 10 000 steps) is written:
    the joints are the family's, and the base pose agrees with the 1 kHz export (every step
    boundary of its rollout) where their times meet."""
    fast, slow = tmp_path / "fast.csv", tmp_path / "slow.csv"
    assert export.main([str(result), "--rate", "2000", "--out", str(fast)]) == 0
    assert export.main([str(result), "--rate", "1000", "--out", str(slow)]) == 0
    tables = []
    for path in (fast, slow):
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        assert all(len(row) == len(rows[0]) for row in rows)  # the header matches every row
        tables.append(np.array(rows[1:], dtype=float))
    fast_t, slow_t = tables
    assert fast_t.shape[0] == 16_001 and np.isfinite(fast_t).all()
    np.testing.assert_allclose(fast_t[::2], slow_t, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_solve_exports_at_a_controller_rate(tmp_path):
    """``planner.solve --export 2000`` writes every export (it once ran the search, then
    refused with "cannot draw the figures")."""
    x = np.random.default_rng(17).uniform(-2.0, 2.0, 12) * np.tile([8.0 ** -6, 8.0 ** -7], 6)
    out = tmp_path / "o"
    assert solve.main(["--coefficients", *map(repr, x.tolist()), "--out", str(out), "--quiet",
                       "--export", "2000"]) == 0
    with open(out / export.EXPORT_NAMES["csv"], newline="") as fh:
        assert sum(1 for _ in fh) == 1 + 16_001
    points = json.loads((out / export.EXPORT_NAMES["jtraj"]).read_text())["points"]
    assert len(points) == 16_001


def test_solve_refuses_an_export_rate_out_of_range_before_the_search(tmp_path, capfd):
    for rate in ("1e-300", "1e7", "200000"):
        code = solve.main(["--export", rate, "--out", str(tmp_path / "o"), "--quiet"])
        _one_error(capfd, code, "--export")
        assert not (tmp_path / "o").exists()


def test_no_non_finite_value_is_written(result, tmp_path, capfd, monkeypatch):
    """A resampling that overflows (here forced) writes nothing, whatever the format."""
    real = export.formats.Segment.evaluate

    def overflowing(self, t):
        theta, rate, acc = real(self, t)
        theta = theta.copy()
        theta[-1, 0] = np.inf
        return theta, rate, acc

    monkeypatch.setattr(export.formats.Segment, "evaluate", overflowing)
    for fmt in ("csv", "jtraj"):
        out = tmp_path / f"x.{fmt}"
        out.write_text(EARLIER)
        code = export.main([str(result), "--format", fmt, "--out", str(out)])
        _one_error(capfd, code, "not finite", "t = 8 s")
        assert out.read_text() == EARLIER


# --- output rules --------------------------------------------------------------------------

def _make_obstacle(kind, tmp_path, name):
    """Put ``kind`` at tmp_path / name; return (path, victim file or None)."""
    target = tmp_path / name
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    if kind == "symlink":
        target.symlink_to(victim)
    elif kind == "dangling-symlink":
        target.symlink_to(tmp_path / "nowhere")
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "device":
        try:  # a null device node of our own, inside tmp_path (root only)
            os.mknod(target, stat.S_IFCHR | 0o600, os.makedev(1, 3))
        except PermissionError:
            pytest.skip("making a device node needs root")
    elif kind == "folder":
        target.mkdir()
    elif kind == "long-name":
        target = tmp_path / ("x" * 300 + ".out")
    elif kind == "read-only-folder":
        folder = tmp_path / "locked"
        folder.mkdir()
        folder.chmod(0o555)
        if os.access(folder, os.W_OK):
            folder.chmod(0o755)
            pytest.skip("this user writes into read-only folders (root)")
        target = folder / name
    return target, victim


def _unchanged(kind, target, victim):
    assert victim.read_text() == "precious\n"
    if kind in ("symlink", "dangling-symlink"):
        assert target.is_symlink()
    elif kind == "fifo":
        assert stat.S_ISFIFO(os.lstat(target).st_mode)
    elif kind == "device":
        assert stat.S_ISCHR(os.lstat(target).st_mode)
        os.unlink(target)
    elif kind == "folder":
        assert target.is_dir() and not list(target.iterdir())
    else:  # nothing was made (a name too long cannot even be looked up)
        assert target.name not in os.listdir(target.parent)
    leftovers = [p.name for p in target.parent.iterdir() if p.name.endswith(".tmp")]
    assert leftovers == []


OBSTACLES = ["symlink", "dangling-symlink", "fifo", "device", "folder", "long-name",
             "read-only-folder"]


@pytest.mark.parametrize("fmt", ["csv", "jtraj"])
@pytest.mark.parametrize("kind", OBSTACLES)
def test_export_only_replaces_a_regular_file(result, tmp_path, capfd, kind, fmt):
    target, victim = _make_obstacle(kind, tmp_path, "x.out")
    code = export.main([str(result), "--format", fmt, "--out", str(target)])
    _one_error(capfd, code, "--out", "304 bytes" if kind == "long-name" else "")
    _unchanged(kind, target, victim)


@pytest.mark.parametrize("kind", ["symlink", "fifo", "device", "long-name"])
def test_export_bag_folder_only_replaces_a_bag(result, tmp_path, capfd, kind):
    target, victim = _make_obstacle(kind, tmp_path, "bag")
    code = export.main([str(result), "--format", "rosbag2", "--out", str(target)])
    _one_error(capfd, code, "--out")
    _unchanged(kind, target, victim)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A sweep folder of two rows (one reached), as planner.sweep leaves it."""
    from planner.sweep.rows import SweepStore, unreachable_row

    out = tmp_path_factory.mktemp("sweep")
    store = SweepStore(out)
    store.create({"robot": "arm.urdf", "points": 2, "grid": "g", "generations": 2, "seed": 1})
    for point, x in enumerate((0.2, 0.4)):
        row = unreachable_row(point=point, target=(x, 1.0, 0.3), seed=1, wall_s=0.1,
                              worker=None, error="no IK")
        if point == 0:
            row.update(reached=True, attitude_final_deg=0.5, error=None)
        store.write(row)
    return out


@pytest.mark.parametrize("kind", OBSTACLES)
def test_map_only_replaces_a_regular_file(sweep, tmp_path, capfd, kind):
    from viz import map as sweep_map

    target, victim = _make_obstacle(kind, tmp_path, "map.png")
    code = sweep_map.main([str(sweep), "--out", str(target)])
    err = capfd.readouterr().err
    assert code == 2 and err.startswith("viz.map: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and (kind != "long-name" or "304 bytes" in err)
    _unchanged(kind, target, victim)


def test_map_replaces_a_regular_file(sweep, tmp_path, capfd):
    from viz import map as sweep_map

    target = tmp_path / "map.png"
    target.write_text(EARLIER)
    assert sweep_map.main([str(sweep), "--out", str(target)]) == 0
    assert target.read_bytes().startswith(b"\x89PNG")


@pytest.mark.parametrize("command", ["export", "map"])
def test_a_read_only_folder_is_refused_before_any_work(result, sweep, tmp_path, capfd,
                                                       monkeypatch, command):
    """As root a read-only folder is writable, so the folder's permission is simulated here
    (the skipped read-only-folder cases above run it for real as another user)."""
    from viz import map as sweep_map

    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda path, mode, **kw: False
                        if os.path.abspath(path) == str(locked) else real(path, mode, **kw))
    target = locked / "out.png"
    if command == "export":
        code = export.main([str(result), "--out", str(target)])
    else:
        code = sweep_map.main([str(sweep), "--out", str(target)])
    err = capfd.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "not writable" in err, err
    assert list(locked.iterdir()) == []
