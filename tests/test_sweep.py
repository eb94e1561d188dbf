"""planner.cli.sweep: grids, rows that rerun alone, resume after Ctrl-C, a worker killed
mid-sweep."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from planner.cli.solve import main as solve_main
from planner.cli.sweep import main as sweep_main
from planner.results.outcome import REACHED_TOLERANCE
from planner.sweep.grid import parse_grid, point_seed
from planner.sweep.rows import read_rows, row_from_document

pytestmark = pytest.mark.slow  # sweeps on a Dask cluster in subprocesses, with signals

BOX = "box:0.4,0.8,0.9,1.3,0.1714,0.1714:3"
TINY = "[optimizer]\npolish_evaluations = 0\nrefine = false\n"  # the swarm alone: fast


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def swept(tiny_config, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "map"
    code = sweep_main(["--config", str(tiny_config), "--grid", BOX, "--out", str(out),
                       "--workers", "2", "--generations", "1", "--seed", "5"])
    assert code == 0
    return out


def _command(config, out, generations=6):
    return [sys.executable, "-m", "planner.sweep", "--config", str(config), "--grid", BOX,
            "--out", str(out), "--workers", "2", "--generations", str(generations)]


def _wait_for_rows(out, count, proc, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(list((out / "rows").glob("point-*.parquet"))) >= count:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("no row appeared")


def _stats(out):
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in (out / "rows").glob("point-*.parquet")}


def test_box_grid_order_and_single_valued_axis():
    grid = parse_grid("box:0,1,2,3,5,5:3")
    assert grid.shape == (3, 3, 1) and len(grid) == 9
    np.testing.assert_array_equal(grid.targets[:3, 0], [0.0, 0.5, 1.0])  # x fastest
    np.testing.assert_array_equal(grid.targets[::3, 1], [2.0, 2.5, 3.0])
    assert set(grid.targets[:, 2]) == {5.0}


def test_point_seed_depends_on_seed_and_target_only():
    assert point_seed(0, [0.1, 0.2, 0.3]) == point_seed(0, np.array([0.1, 0.2, 0.3]))
    assert point_seed(0, [0.1, 0.2, 0.3]) != point_seed(1, [0.1, 0.2, 0.3])
    assert point_seed(0, [0.1, 0.2, 0.3]) != point_seed(0, [0.1, 0.2, 0.30000000000000004])


def test_row_builder_reads_fields_a_plan_may_not_have_yet():
    doc = {"fitness": 2.0, "terms": {"attitude": 0.01, "clearance": 0.5},
           "base_error": {"attitude_deg": 1.1, "position": [0.003, 0.0, 0.004]},
           "ee_final_error": [0.0, 0.0, 0.0], "evaluations": 7}
    row = row_from_document(doc, point=3, target=(1, 2, 3), seed=9, wall_s=0.1, worker=None)
    assert row["reached"] is True and row["collision_free"] is None
    assert row["attitude_peak_deg"] is None and row["term_clearance"] == 0.5
    assert row["base_position_error_m"] == pytest.approx(0.005)
    assert row["ee_miss_m"] == 0.0
    doc.update(reached=False, collision_free=False, base_peak={"attitude_deg": 4.0},
               ee_miss=0.25)  # the miss after a correction, not the first motion's
    row = row_from_document(doc, point=3, target=(1, 2, 3), seed=9, wall_s=0.1, worker=None)
    assert (row["reached"], row["collision_free"], row["attitude_peak_deg"]) == (False, False, 4.0)
    assert row["ee_miss_m"] == 0.25
    assert row["ffplanner"] is None  # a document written before the field existed
    assert row_from_document({**doc, "ffplanner": "9.9"}, point=3, target=(1, 2, 3), seed=9,
                             wall_s=0.1, worker=None)["ffplanner"] == "9.9"


def test_rows_and_manifest_record_the_version():
    import planner
    from planner.config.files import load_settings
    from planner.sweep.rows import COLUMNS, row_table, sweep_manifest, unreachable_row

    row = unreachable_row(point=0, target=(9, 9, 9), seed=1, wall_s=0.0, worker=None, error="x")
    assert row["ffplanner"] == planner.__version__ and set(row) == set(COLUMNS)
    assert row_table(row).column("ffplanner").to_pylist() == [planner.__version__]
    manifest = sweep_manifest(parse_grid(BOX), load_settings(), 1, 0)
    assert manifest["ffplanner"] == planner.__version__


def test_nine_rows_each_reruns_alone_with_planner_solve(swept, tiny_config, tmp_path):
    rows = read_rows(swept)
    grid = parse_grid(BOX)
    assert list(rows["point"]) == list(range(9))
    np.testing.assert_array_equal(rows[["x", "y", "z"]].to_numpy(), grid.targets)
    assert rows["reached"].all() and rows["worker"].str.startswith("tcp://").all()
    assert (rows["ee_miss_m"] <= REACHED_TOLERANCE).all()
    # the peak along the motion is at least the change at its end (the base starts as desired;
    # the sampled path's last point and the rollout's end agree to ~1e-9 deg)
    assert (rows["attitude_peak_deg"] >= rows["attitude_final_deg"] - 1e-6).all()
    assert (rows["attitude_peak_deg"] > 0).all()
    assert rows["collision_free"].notna().all()  # the paper arm has collision geometry
    assert len(set(rows["seed"])) == 9
    np.testing.assert_allclose(np.degrees(2 * np.arcsin(rows["term_attitude"])),
                               rows["attitude_final_deg"])
    for row in rows.itertuples():
        config = tmp_path / f"point{row.point}.toml"
        config.write_text(TINY + f"[task]\ntarget_position = [{row.x!r}, {row.y!r}, {row.z!r}]\n")
        out = tmp_path / f"solve{row.point}"
        assert solve_main(["--config", str(config), "--seed", str(row.seed), "--generations",
                           "1", "--workers", "1", "--out", str(out), "--quiet"]) == 0
        assert json.loads((out / "result.json").read_text())["fitness"] == row.F
    row = rows.iloc[4]  # the same with --target instead of a config per point
    out = tmp_path / "solve-target"
    target = [repr(float(row[a])) for a in "xyz"]
    assert solve_main(["--config", str(tiny_config), "--target", *target, "--seed",
                       str(row.seed), "--generations", "1", "--workers", "1", "--out", str(out),
                       "--quiet"]) == 0
    assert json.loads((out / "result.json").read_text())["fitness"] == row.F


@pytest.mark.parametrize("values", [["1", "2"], ["1", "x", "2"], ["1", "nan", "2"]])
def test_solve_bad_target_is_one_error_line(tmp_path, capsys, values):
    out = tmp_path / "out"
    assert solve_main(["--target", *values, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "--target" in err[0], err
    assert not out.exists()


def _is_png(path):
    from PIL import Image

    with Image.open(path) as image:
        return image.format == "PNG" and image.size


def test_the_sweep_writes_its_map(swept):
    from viz.sweep_map import DPI, PANEL

    # one height: one panel (a second panel would double the width)
    assert _is_png(swept / "map.png") == (round(PANEL[0] * DPI), round(PANEL[1] * DPI))
    assert not list(swept.glob(".map.png.*"))  # written beside, then renamed


def test_same_command_again_recomputes_nothing_and_redraws_the_map(swept, tiny_config, capsys):
    before = _stats(swept)
    (swept / "map.png").unlink()
    assert sweep_main(["--config", str(tiny_config), "--grid", BOX, "--out", str(swept),
                       "--workers", "2", "--generations", "1", "--seed", "5"]) == 0
    assert _stats(swept) == before
    out = capsys.readouterr().out
    assert "9 of 9 points" in out and f"map: {swept / 'map.png'}" in out
    assert _is_png(swept / "map.png")


def _rows_of_three_heights():
    import itertools

    import pandas as pd

    points = itertools.product([0.1, 0.2, 0.3], [1.0, 1.2], [0.2, 0.4, 0.6])  # z, y, x
    rows = pd.DataFrame([(x, y, z) for z, y, x in points], columns=["x", "y", "z"])
    rows["point"] = range(len(rows))
    rows["attitude_final_deg"] = np.arange(len(rows)) * 0.1 + 0.5
    rows["reached"] = True
    rows.loc[[4, 13], ["reached", "attitude_final_deg"]] = [False, np.nan]
    return rows


def test_the_map_has_one_heatmap_per_height_on_one_scale():
    from matplotlib.collections import QuadMesh

    from viz.sweep_map import draw_map

    rows = _rows_of_three_heights()
    fig = draw_map({"robot": "arm.urdf", "points": 18, "grid": "g"}, rows)
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_title().startswith("z = ")]
    assert [ax.get_title() for ax in panels] == ["z = 0.1 m", "z = 0.2 m", "z = 0.3 m"]
    meshes = [[c for c in ax.collections if isinstance(c, QuadMesh)][0] for ax in panels]
    for ax, mesh, z in zip(panels, meshes, (0.1, 0.2, 0.3)):
        part = rows[rows["z"] == z].sort_values(["y", "x"])
        cells = np.ma.filled(mesh.get_array().astype(float), np.nan).ravel()
        np.testing.assert_array_equal(cells, part["attitude_final_deg"])  # blank = unreachable
        lost = [c.get_offsets() for c in ax.collections if c.get_label() == "unreachable"]
        expected = part.loc[~part["reached"], ["x", "y"]].to_numpy()
        assert (len(lost) == 1 and np.array_equal(lost[0], expected)) if len(expected) \
            else not lost
    values = rows["attitude_final_deg"]
    assert all((m.norm.vmin, m.norm.vmax) == (values.min(), values.max()) for m in meshes)


@pytest.mark.parametrize("change, named", [
    (["--grid", "box:0.4,0.8,0.9,1.3,0.2,0.2:3"], "grid"),
    (["--generations", "2"], "--generations"),
    (["--seed", "6"], "--seed"),
    (["--config", "OTHER"], "config"),
])
def test_a_different_sweep_in_the_same_out_is_an_error(swept, tiny_config, tmp_path, capsys,
                                                       change, named):
    other = tmp_path / "other.toml"
    other.write_text(TINY + "[objective]\nK_p = 0.003\n")
    args = {"--config": str(tiny_config), "--grid": BOX, "--out": str(swept),
            "--generations": "1", "--seed": "5"}
    args[change[0]] = str(other) if change[1] == "OTHER" else change[1]
    manifest = (swept / "manifest.json").read_text()
    picture = (swept / "map.png").read_bytes()
    assert sweep_main([item for pair in args.items() for item in pair]) == 2
    assert (swept / "map.png").read_bytes() == picture
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and named in err[0]
    assert "different sweep" in err[0]
    assert (swept / "manifest.json").read_text() == manifest


@pytest.mark.parametrize("spec, message", [
    ("box:0,1,0,1,0:3", "6 numbers"),
    ("box:0,1,0,1,0,1:x", "integer"),
    ("box:0,1,0,1,0,1:0", ">= 1"),
    ("box:1,0,0,1,0,0:3", "x0 must be <= x1"),
    ("box:0,1,0,0,0,0:1", "n = 1"),
    ("box:0,nan,0,0,0,0:2", "finite"),
    ("grid:0,1", "box:x0,x1"),
    ("csv:MISSING", "not found"),
    ("csv:BADROW", "line 3"),
    ("csv:DUPLICATE", "line 2: target (0.5, 1.0, 0.1) repeats line 1"),
])
def test_bad_grid_is_one_error_line_and_writes_nothing(tmp_path, capsys, spec, message):
    (tmp_path / "bad.csv").write_text("x,y,z\n0.5,1.0,0.1\n0.5,1.0\n")
    (tmp_path / "dup.csv").write_text("0.5,1.0,0.1\n0.5,1.0,0.1\n")
    spec = spec.replace("MISSING", str(tmp_path / "none.csv")).replace(
        "BADROW", str(tmp_path / "bad.csv")).replace("DUPLICATE", str(tmp_path / "dup.csv"))
    out = tmp_path / "out"
    assert sweep_main(["--grid", spec, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("extra, message", [
    (["--workers", "0"], "--workers must be >= 1"),
    (["--generations", "x"], "--generations must be an integer"),
    (["--seed", "-1"], "--seed must be >= 0"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    (["--config", "MISSING"], "not found"),
])
def test_bad_options_are_one_error_line_and_write_nothing(tmp_path, capsys, extra, message):
    extra = [str(tmp_path / "none.toml") if e == "MISSING" else e for e in extra]
    out = tmp_path / "out"
    assert sweep_main(["--grid", BOX, "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err
    assert not out.exists()


def test_csv_grid_reads_targets_in_order(tmp_path):
    (tmp_path / "t.csv").write_text("# targets\nx,y,z\n0.5,1.0,0.1\n\n-0.2,0.9,0.3\n")
    grid = parse_grid(f"csv:{tmp_path / 't.csv'}")
    np.testing.assert_array_equal(grid.targets, [[0.5, 1.0, 0.1], [-0.2, 0.9, 0.3]])


def test_sigint_keeps_finished_rows_and_the_same_command_resumes(tiny_config, tmp_path):
    out = tmp_path / "map"
    proc = subprocess.Popen(_command(tiny_config, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for_rows(out, 1, proc)
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    kept = _stats(out)
    assert 1 <= len(kept) < 9 and not (out / "map.png").exists()
    done = subprocess.run(_command(tiny_config, out), capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    rows = read_rows(out)
    assert sorted(rows["point"]) == list(range(9))
    assert {k: v for k, v in _stats(out).items() if k in kept} == kept  # not recomputed
    assert _is_png(out / "map.png")
    # the bar starts at the kept points and ends with the time taken and the time left
    bars = re.findall(r"sweep: +(\d+)%\|[^|]*\| (\d)/9 \[(\d\d:\d\d)<([^,]+),", done.stderr)
    assert bars[0][1] == str(len(kept)) and bars[-1][1:2] == ("9",), done.stderr
    assert bars[-1][3] == "00:00" and bars[-1][0] == "100"


def test_a_killed_worker_loses_no_row(tiny_config, tmp_path):
    out = tmp_path / "map"
    proc = subprocess.Popen(_command(tiny_config, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for_rows(out, 1, proc)
    workers = [p for p in psutil.Process(proc.pid).children(recursive=True)
               if "spawn_main" in " ".join(p.cmdline())]
    assert len(workers) >= 2
    workers[0].kill()
    written = _stats(out)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    rows = read_rows(out)
    assert sorted(rows["point"]) == list(range(9))
    assert {k: v for k, v in _stats(out).items() if k in written} == written  # none rewritten


def test_map_png_and_replay_scene_of_a_sweep_folder(swept, tmp_path, capsys):
    from matplotlib import colormaps
    from test_viz import html_commands, objects_by_path, png_stats

    from viz import map as sweep_map
    from viz import replay

    png = tmp_path / "map.png"
    assert sweep_map.main([str(swept), "--out", str(png)]) == 0
    _, spread, colours = png_stats(png)
    assert spread > 10 and colours > 50
    html = tmp_path / "map.html"
    assert replay.main([str(swept), "--html", str(html)]) == 0
    cloud = objects_by_path(html_commands(html.read_text()))["/meshcat/plan/targets"]
    attributes = cloud["geometries"][0]["data"]["attributes"]
    position, color = (np.frombuffer(attributes[k]["array"].data, np.float32).reshape(-1, 3)
                       for k in ("position", "color"))
    rows = read_rows(swept)
    np.testing.assert_allclose(position, rows[["x", "y", "z"]], atol=1e-6)
    viridis = colormaps["viridis"]
    np.testing.assert_allclose(color[rows["attitude_final_deg"].argmin()], viridis(0.0)[:3],
                               atol=1e-6)
    np.testing.assert_allclose(color[rows["attitude_final_deg"].argmax()], viridis(1.0)[:3],
                               atol=1e-6)


def test_map_of_a_folder_without_a_sweep_is_one_error_line(tmp_path, capsys):
    from viz import map as sweep_map

    assert sweep_map.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a sweep folder" in err[0]
    assert not (tmp_path / "map.png").exists()


def test_unreachable_point_is_a_row_beside_planned_ones(tiny_config, tmp_path):
    from planner.cli.sweep import plan_point
    from planner.config.files import load_settings
    from planner.sweep.rows import SweepStore

    settings = load_settings(tiny_config)
    far = plan_point(settings, 1, (5.0, 5.0, 5.0), 3, 0)
    assert far["reached"] is False and np.isnan(far["F"]) and "reach" in far["error"]
    near = plan_point(settings, 0, (0.6, 1.0, 0.1714), 3, 0)
    assert near["reached"] is True and np.isfinite(near["F"]) and near["worker"] is None
    store = SweepStore(tmp_path)
    store.rows_dir.mkdir()
    store.write(far)
    store.write(near)
    rows = store.read()
    assert list(rows["point"]) == [0, 1] and list(rows["reached"]) == [True, False]
    assert np.isnan(rows["term_attitude"][1]) and rows["term_attitude"][0] > 0
    assert store.finished() == {0, 1}


def test_an_existing_cluster_through_scheduler(tiny_config, tmp_path):
    from distributed import LocalCluster

    out = tmp_path / "map"
    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0") as cluster:
        assert sweep_main(["--config", str(tiny_config), "--grid", "box:0.5,0.7,1.0,1.0,0.2,0.2:2",
                           "--out", str(out), "--generations", "0",
                           "--scheduler", cluster.scheduler_address]) == 0
        worker = next(iter(cluster.scheduler_info["workers"]))
    rows = read_rows(out)
    assert len(rows) == 2 and set(rows["worker"]) == {worker}


def test_unreachable_scheduler_is_one_error_line(tiny_config, tmp_path, capsys):
    with socket.socket() as sock:  # a port nobody listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    out = tmp_path / "map"
    assert sweep_main(["--grid", BOX, "--out", str(out), "--scheduler",
                       f"tcp://127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot connect to the Dask scheduler" in err[0], err
    assert not out.exists()


def test_solve_target_takes_negative_numbers_in_any_notation(tmp_path):
    out = tmp_path / "out"
    assert solve_main(["--target", "-5.551115123125783e-17", "0.8", "-1e-1", "--coefficients",
                       *["0"] * 12, "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / "result.json").read_text())["ee_target"] == [
        -5.551115123125783e-17, 0.8, -0.1]


def test_sigterm_keeps_finished_rows_exit_143(tiny_config, tmp_path):
    out = tmp_path / "map"
    proc = subprocess.Popen(_command(tiny_config, out), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for_rows(out, 1, proc)
    proc.terminate()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1].startswith("interrupted: finished rows are kept")
    assert 1 <= len(read_rows(out)) < 9
