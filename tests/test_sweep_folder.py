"""A tampered sweep folder is refused with one line naming the file, by the sweep (before any
plan), ``viz.map`` and ``viz.replay``; no Dask cluster is started."""

from __future__ import annotations

import io
import json
import os
import stat

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from planner.cli.sweep import main as sweep_main
from planner.config.files import load_settings
from planner.sweep.grid import parse_grid
from planner.sweep.rows import SweepStore, sweep_manifest, unreachable_row
from viz import map as viz_map
from viz import replay as viz_replay

BOX = "box:0.4,0.8,0.9,1.3,0.1714,0.1714:2"  # 4 points


@pytest.fixture
def folder(tmp_path):
    """A sweep folder of the 4-point grid with the rows of points 0 and 1 (unreachable rows)."""
    out = tmp_path / "sweep"
    grid = parse_grid(BOX)
    store = SweepStore(out)
    settings = load_settings()
    manifest = sweep_manifest(grid, settings, 1, 0)
    manifest.update(urdf=settings.robot, joint_names=[f"joint{i}" for i in range(1, 7)])
    store.create(manifest)
    for i in (0, 1):
        store.write(unreachable_row(point=i, target=grid.targets[i], seed=1, wall_s=0.0,
                                    worker=None, error="test"))
    return out


def _parquet(table) -> bytes:
    buffer = io.BytesIO()
    pq.write_table(table, buffer)
    return buffer.getvalue()


def _foreign_row(folder) -> bytes:
    """Point 7 of another grid, a valid row otherwise."""
    row = pq.read_table(folder / "rows" / "point-000001.parquet").to_pylist()[0]
    row["point"] = 7
    return _parquet(pa.Table.from_pylist([row], schema=pq.read_schema(
        folder / "rows" / "point-000001.parquet")))


def _tamper(folder, case):
    rows = folder / "rows"
    good = rows / "point-000001.parquet"
    if case == "truncated":
        good.write_bytes(good.read_bytes()[:40])
        return good
    if case == "empty":
        good.write_bytes(b"")
        return good
    if case == "other schema":
        good.write_bytes(_parquet(pa.table({"a": [1, 2]})))
        return good
    if case == "wrong type":
        table = pq.read_table(good)
        good.write_bytes(_parquet(table.set_column(
            table.schema.get_field_index("x"), "x", pa.array(["far"]))))
        return good
    if case == "stray name":
        stray = rows / "point-x.parquet"
        stray.write_bytes(good.read_bytes())
        return stray
    if case == "rows is a file":
        for path in rows.iterdir():
            path.unlink()
        rows.rmdir()
        rows.write_text("not a folder")
        return rows
    if case == "outside the grid":
        foreign = rows / "point-000007.parquet"
        foreign.write_bytes(_foreign_row(folder))
        return foreign
    if case == "moved point":
        moved = rows / "point-000002.parquet"
        good.rename(moved)
        return moved
    raise AssertionError(case)


CASES = ["truncated", "empty", "other schema", "wrong type", "stray name", "rows is a file",
         "outside the grid", "moved point"]


def _one_error(err: str, path) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "error:" in lines[0] and str(path) in lines[0], lines[0]
    assert "Traceback" not in err


@pytest.mark.parametrize("case", CASES)
def test_viz_map_and_replay_refuse_a_tampered_folder(folder, case, capsys, tmp_path):
    bad = _tamper(folder, case)
    png = tmp_path / "map.png"
    assert viz_map.main([str(folder), "--out", str(png)]) == 2
    _one_error(capsys.readouterr().err, bad)
    assert not png.exists()
    html = tmp_path / "scene.html"
    assert viz_replay.main([str(folder), "--html", str(html)]) == 2
    _one_error(capsys.readouterr().err, bad)
    assert not html.exists()


@pytest.mark.parametrize("case", ["truncated", "stray name", "rows is a file",
                                  "outside the grid"])
def test_the_sweep_refuses_a_tampered_folder_before_any_plan(folder, case, capsys,
                                                             monkeypatch):
    bad = _tamper(folder, case)
    import planner.cli.sweep as cli

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(cli, "dask_client", no_cluster)
    before = sorted(p.name for p in folder.rglob("*"))
    assert sweep_main(["--grid", BOX, "--out", str(folder), "--generations", "1",
                       "--seed", "0"]) == 2
    _one_error(capsys.readouterr().err, bad)
    assert sorted(p.name for p in folder.rglob("*")) == before


def test_an_untampered_folder_resumes_its_pending_points(folder):
    store = SweepStore(folder)
    (folder / "rows" / ".point-000003.parquet.abc.tmp").write_bytes(b"killed mid-write")
    assert store.finished() == {0, 1}
    rows = store.read(targets=parse_grid(BOX).targets)
    assert list(rows["point"]) == [0, 1]


def _refused(argv, capsys, monkeypatch, needle):
    """The sweep exits 2 with one error line holding ``needle``, with no cluster started."""
    import planner.cli.sweep as cli

    def no_cluster(*args, **kwargs):
        raise AssertionError("a cluster was started")

    monkeypatch.setattr(cli, "dask_client", no_cluster)
    assert sweep_main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error:"), err
    assert needle in err, err


def test_workers_are_capped_as_in_planner_solve(tmp_path, capsys, monkeypatch):
    from planner.solve.parallel import max_workers

    out = tmp_path / "sweep"
    _refused(["--grid", BOX, "--out", str(out), "--workers", str(max_workers() + 1)], capsys,
             monkeypatch, f"at most {max_workers()}")
    assert not out.exists()


def test_a_long_out_name_is_one_error_line(tmp_path, capsys, monkeypatch):
    out = tmp_path / ("x" * 300)
    _refused(["--grid", BOX, "--out", str(out)], capsys, monkeypatch, "300 bytes")
    assert list(tmp_path.iterdir()) == []


def test_a_read_only_out_is_one_error_line(tmp_path, capsys, monkeypatch):
    import planner.core.io as io_module

    out = tmp_path / "sweep"
    out.mkdir()
    real = io_module.os.access
    monkeypatch.setattr(io_module.os, "access",  # we may be root: os.access would say yes
                        lambda path, mode: False if str(path) == str(out) else real(path, mode))
    _refused(["--grid", BOX, "--out", str(out)], capsys, monkeypatch, "not writable")
    assert list(out.iterdir()) == []


def _manifest_with(folder, **fields):
    path = folder / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest.update(fields)
    path.write_text(json.dumps(manifest))
    return path


@pytest.mark.parametrize("kind", ["device", "fifo"])
def test_replay_of_a_sweep_whose_urdf_is_unbounded_refuses_it(folder, kind, tmp_path, capsys):
    node = tmp_path / f"urdf-{kind}"
    if kind == "device":  # the zero device, but our own node in tmp_path
        os.mknod(node, stat.S_IFCHR | 0o600, os.makedev(1, 5))
    else:
        os.mkfifo(node)
    try:
        _manifest_with(folder, urdf=str(node))
        html = tmp_path / "scene.html"
        assert viz_replay.main([str(folder), "--html", str(html)]) == 2
        err = capsys.readouterr().err
        _one_error(err, node)
        assert "not a regular file" in err
        assert not html.exists()
    finally:
        node.unlink()


@pytest.mark.parametrize("fields, named", [
    ({"joint_names": None}, "joint_names"), ({"urdf": 7}, "urdf"),
    ({"settings": {"task": {"base_position": [0, 0]}}}, "base_position"),
    ({"points": "4"}, "points"), ({"grid": "box:nonsense"}, "grid"),
])
def test_replay_of_a_sweep_names_a_bad_manifest_field(folder, fields, named, tmp_path, capsys):
    manifest = _manifest_with(folder, **fields)
    html = tmp_path / "scene.html"
    assert viz_replay.main([str(folder), "--html", str(html)]) == 2
    err = capsys.readouterr().err
    _one_error(err, manifest)
    assert named in err
    assert not html.exists()


def test_an_unbounded_manifest_is_refused(folder, tmp_path, capsys):
    manifest = folder / "manifest.json"
    manifest.unlink()
    os.mkfifo(manifest)
    try:
        assert viz_map.main([str(folder), "--out", str(tmp_path / "m.png")]) == 2
        _one_error(capsys.readouterr().err, manifest)
    finally:
        manifest.unlink()


def test_an_untampered_folder_is_drawn(folder, tmp_path):
    html, png = tmp_path / "scene.html", tmp_path / "map.png"
    assert viz_replay.main([str(folder), "--html", str(html)]) == 0
    assert viz_map.main([str(folder), "--out", str(png)]) == 0
    assert html.stat().st_size > 0 and png.stat().st_size > 0
