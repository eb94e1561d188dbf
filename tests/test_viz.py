"""Tests of the figures (viz.plots, viz.figures) and the replay's static HTML (viz.replay)."""

import ast
import json
import re
import signal
import socket
import subprocess
import sys
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from planner.model.mount import mount_arm
from planner.model.robot import example_robot_data_dir, package_dirs
from viz import figures, plots, replay
from viz.static_html import unpack_commands

ROOT = Path(__file__).resolve().parents[1]
PAPER_URDF = ROOT / "robots" / "paper_6dof.urdf"


def ur5_urdf() -> Path:
    return example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"


def make_result(tmp_path, urdf) -> Path:
    """Write a synthetic ``result.json`` for ``urdf`` into ``tmp_path`` and return its path.

    The joints move smoothly (a cosine blend) well inside their limits, the base drifts by
    millimetres and turns by a small angle, and the end effector and centre of mass are computed
    with Pinocchio from those poses, so the replay and the figures see a consistent plan. Has every
    pinned field of ``planner.cli.solve``'s result; replace it with a real solve when one is cheap.
    """
    tmp_path = Path(tmp_path)
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    data = model.createData()
    names = [model.names[i] for i in range(2, model.njoints)]
    n = len(names)
    lower = np.maximum(model.lowerPositionLimit[7:], -np.pi)
    upper = np.minimum(model.upperPositionLimit[7:], np.pi)
    frame = "end_effector" if model.existFrame("end_effector") else model.frames[-1].name
    frame_id = model.getFrameId(frame)

    duration, samples = 6.0, 121
    t = np.linspace(0.0, duration, samples)
    s = 0.5 * (1.0 - np.cos(np.pi * t / duration))
    ds = 0.5 * np.pi / duration * np.sin(np.pi * t / duration)
    dds = 0.5 * (np.pi / duration) ** 2 * np.cos(np.pi * t / duration)
    mid, span = 0.5 * (lower + upper), upper - lower
    start = mid + 0.1 * span * np.cos(np.arange(n))
    stroke = 0.15 * span * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    joints = start + np.outer(s, stroke)
    rates = np.outer(ds, stroke)
    accelerations = np.outer(dds, stroke)

    base0 = np.array([0.0, -0.3333, -3.0966])
    base_position = base0 + np.outer(s, [0.004, -0.006, 0.002])
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    angle = 0.03 * s
    base_quaternion = np.column_stack([np.cos(angle / 2), np.outer(np.sin(angle / 2), axis)])

    ee, com = [], []
    for k in range(samples):
        w, x, y, z = base_quaternion[k]
        q = np.concatenate([base_position[k], [x, y, z, w], joints[k]])
        pin.framesForwardKinematics(model, data, q)
        ee.append(data.oMf[frame_id].translation.copy())
        com.append(pin.centerOfMass(model, data, q).copy())
    ee, com = np.array(ee), np.array(com)
    target = ee[-1] + np.array([0.01, -0.008, 0.005])

    generations, swarms = 30, 6
    g = np.arange(generations)[:, None]
    history = 5.0 + 80.0 * np.exp(-0.15 * g) * (1.0 + 0.3 * np.arange(swarms)[None, :])
    result = {
        "robot": str(Path(urdf).resolve()),
        "optimizer": "multi_swarm",
        "seed": 1,
        "duration": duration,
        "joint_names": names,
        "joint_lower": lower.tolist(),
        "joint_upper": upper.tolist(),
        "joint_initial": joints[0].tolist(),
        "joint_final": joints[-1].tolist(),
        "coefficients": (0.01 * np.arange(2 * n)).tolist(),
        "fitness": float(history[-1].min()),
        "terms": {"attitude": 1.0, "position": 2.0, "rate": 0.0, "acceleration": 0.0},
        "weights": {"attitude": 1.0, "position": 1.0, "rate": 1.0, "acceleration": 1.0},
        "base_initial": {"position": base0.tolist(), "quaternion_wxyz": [1.0, 0.0, 0.0, 0.0]},
        "base_final": {"position": base_position[-1].tolist(),
                       "quaternion_wxyz": base_quaternion[-1].tolist()},
        "base_error": (base_position[-1] - base0).tolist() + [0.0, 0.0, 0.0],
        "ee_target": target.tolist(),
        "ee_final": ee[-1].tolist(),
        "ee_corrected": (0.5 * (ee[-1] + target)).tolist(),
        "evaluations": generations * swarms * 40,
        "wall_time_s": 12.5,
        "history": history.tolist(),
        "swarm_names": ["elite"] + [f"child{i}" for i in range(1, swarms)],
        "interrupted": False,
        "rate_limit": float(1.2 * np.abs(rates).max()),
        "acceleration_limit": float(1.2 * np.abs(accelerations).max()),
        "trajectory": {
            "t": t.tolist(),
            "joints": joints.tolist(),
            "joint_rates": rates.tolist(),
            "joint_accelerations": accelerations.tolist(),
            "base_position": base_position.tolist(),
            "base_quaternion_wxyz": base_quaternion.tolist(),
            "ee_position": ee.tolist(),
            "com_position": com.tolist(),
        },
    }
    path = tmp_path / "result.json"
    path.write_text(json.dumps(result))
    return path


# ---------------------------------------------------------------------------------------------
# Fixtures and helpers


@pytest.fixture(scope="module")
def paper_result(tmp_path_factory):
    return make_result(tmp_path_factory.mktemp("paper"), PAPER_URDF)


@pytest.fixture(scope="module")
def ur5_result(tmp_path_factory):
    return make_result(tmp_path_factory.mktemp("ur5"), ur5_urdf())


def load(path) -> dict:
    return json.loads(Path(path).read_text())


def html_commands(html: str) -> list:
    """Decode the meshcat commands embedded in a static replay page."""
    match = re.search(r'var scene = "([A-Za-z0-9+/=]*)";', html)
    assert match, "no embedded scene in the page"
    return unpack_commands(match.group(1))


def objects_by_path(commands) -> dict:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


def animation_tracks(commands) -> dict:
    """Return {path: {track name: (times, values)}} of the page's single animation."""
    animations = [c for c in commands if c["type"] == "set_animation"]
    assert len(animations) == 1
    tracks = {}
    for clip in animations[0]["animations"]:
        tracks[clip["path"]] = {
            track["name"]: (np.array([k["time"] for k in track["keys"]]),
                            np.array([k["value"] for k in track["keys"]]))
            for track in clip["clip"]["tracks"]}
    return tracks


def _visual_model(urdf):
    return pin.buildModelsFromUrdf(str(urdf), package_dirs=package_dirs(),
                                   root_joint=pin.JointModelFreeFlyer(),
                                   geometry_types=pin.GeometryType.VISUAL)


def png_stats(path):
    """Return the RGB image, its pixel standard deviation and its number of distinct colours."""
    image = np.asarray(Image.open(path).convert("RGB"))
    packed = image.astype(np.uint32) @ np.array([1 << 16, 1 << 8, 1], dtype=np.uint32)
    return image, float(image.std()), len(np.unique(packed))


# ---------------------------------------------------------------------------------------------
# Architecture


def test_planner_never_imports_viz_or_meshcat():
    offenders = []
    for path in (ROOT / "planner").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            offenders += [f"{path.name}: {n}" for n in names
                          if n.split(".")[0] in ("viz", "meshcat")]
    assert offenders == []


# ---------------------------------------------------------------------------------------------
# Figures

PER_RESULT = ["fitness-per-swarm", "base-position", "base-attitude", "joint-angles",
              "joint-rates", "joint-accelerations", "ee-path"]


def test_figures_of_one_result_are_nonblank_pngs(paper_result, tmp_path, capsys):
    assert figures.main([str(paper_result), "--out", str(tmp_path / "figs")]) == 0
    written = [Path(p) for p in capsys.readouterr().out.split()]
    assert [p.name for p in written] == [f"{n}.png" for n in PER_RESULT]
    for path in written:
        image, spread, colors = png_stats(path)
        assert image.shape[0] > 400 and image.shape[1] > 500, path.name
        assert path.stat().st_size > 20_000, path.name
        assert spread > 20 and colors > 200, f"{path.name} looks blank"
    assert not list((tmp_path / "figs").glob(".*")), "temporary files left behind"


@pytest.mark.slow
def test_figures_of_several_results_add_the_comparison(paper_result, tmp_path):
    first, second = load(paper_result), load(paper_result)
    second.update(optimizer="simu apso", seed=7, swarm_names=None,
                  history=[[2.0 * row[0]] for row in first["history"]])
    written = plots.write_figures([first, second], tmp_path)
    names = {p.name for p in written}
    assert names == ({f"r1-multi_swarm-{n}.png" for n in PER_RESULT}
                     | {f"r2-simu-apso-{n}.png" for n in PER_RESULT}
                     | {"optimizer-comparison.png"})
    _, spread, colors = png_stats(tmp_path / "optimizer-comparison.png")
    assert spread > 20 and colors > 200


def test_figures_without_history_skip_the_fitness_figures(paper_result, tmp_path):
    result = load(paper_result)
    result["history"] = []
    result.pop("swarm_names")
    written = plots.write_figures([result], tmp_path)
    assert [p.name for p in written] == [f"{n}.png" for n in PER_RESULT[1:]]
    assert plots.comparison_figure([result, result]) is None


def test_failed_evaluations_in_the_history_are_gaps_not_errors(paper_result, tmp_path,
                                                               capsys):
    result = load(paper_result)
    result["history"][0] = [None] * len(result["history"][0])  # NaN is written as null
    result["history"][3][1] = None
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(result))
    assert figures.main([str(path), "--out", str(tmp_path / "out")]) == 0
    best = plots.fitness_figure(result).axes[0].get_lines()[-1].get_ydata()
    assert np.isnan(best[0]) and np.all(np.isfinite(best[1:]))
    assert np.all(np.diff(best[1:]) <= 0)


def _drop(result, field):
    head, _, tail = field.partition(".")
    if tail:
        del result[head][tail]
    else:
        del result[head]


def bad_inputs(tmp_path, good):
    """Yield (description, path) of result files the command lines must refuse."""
    yield "missing file", tmp_path / "absent.json"
    (tmp_path / "truncated.json").write_text(Path(good).read_text()[:100])
    yield "not JSON", tmp_path / "truncated.json"
    (tmp_path / "list.json").write_text("[1, 2]")
    yield "a JSON list", tmp_path / "list.json"
    for field in ("trajectory", "joint_names", "trajectory.joints", "trajectory.t"):
        result = load(good)
        _drop(result, field)
        path = tmp_path / f"no-{field}.json"
        path.write_text(json.dumps(result))
        yield f"no {field}", path
    result = load(good)
    result["trajectory"]["joints"] = [row[:-1] for row in result["trajectory"]["joints"]]
    (tmp_path / "short-rows.json").write_text(json.dumps(result))
    yield "joints rows too short", tmp_path / "short-rows.json"


@pytest.mark.parametrize("cli", ["figures", "replay"])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(cli, paper_result, tmp_path,
                                                            capsys):
    for what, path in bad_inputs(tmp_path, paper_result):
        out = tmp_path / f"out-{cli}"
        if cli == "figures":
            code = figures.main([str(path), "--out", str(out)])
        else:
            code = replay.main([str(path), "--html", str(out)])
        captured = capsys.readouterr()
        assert code == 2, what
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and "error" in lines[0], (what, captured.err)
        assert "Traceback" not in captured.err
        assert not out.exists(), what


def test_unwritable_outputs_exit_2_with_one_line(paper_result, tmp_path, capsys):
    (tmp_path / "a-file").write_text("")
    (tmp_path / "a-folder").mkdir()
    for main, argv in ((figures.main, ["--out", str(tmp_path / "a-file")]),
                       (replay.main, ["--html", str(tmp_path / "a-folder")]),
                       (replay.main, ["--html", str(tmp_path / "no" / "x.html")])):
        code = main([str(paper_result), *argv])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and "cannot" in err
    assert list((tmp_path / "a-folder").iterdir()) == []


def test_replay_refuses_a_robot_that_does_not_match(paper_result, tmp_path, capsys):
    result = load(paper_result)
    result["robot"] = str(tmp_path / "gone.urdf")
    (tmp_path / "gone.json").write_text(json.dumps(result))
    result["robot"] = str(ur5_urdf())  # joint names of the paper robot are not in the UR5
    (tmp_path / "other.json").write_text(json.dumps(result))
    for name, message in (("gone.json", "robot URDF not found"),
                          ("other.json", "not a one-DoF joint")):
        code = replay.main([str(tmp_path / name), "--html", str(tmp_path / "x.html")])
        err = capsys.readouterr().err
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "x.html").exists()


# ---------------------------------------------------------------------------------------------
# Replay: static HTML


def write_page(result_path, tmp_path, *options) -> str:
    out = tmp_path / "replay.html"
    assert replay.main([str(result_path), "--html", str(out), *options]) == 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temp file left"
    return out.read_text()


def test_paper_page_holds_geometry_and_an_animation_that_follows_the_plan(paper_result,
                                                                           tmp_path):
    html = write_page(paper_result, tmp_path)
    result = load(paper_result)
    commands = html_commands(html)
    objects = objects_by_path(commands)
    visuals = "/meshcat/plan/robot/visuals/"
    assert objects[visuals + "base_0"]["geometries"][0]["type"] == "CylinderGeometry"
    assert objects[visuals + "end_effector_0"]["geometries"][0]["type"] == "SphereGeometry"
    names = [g.name for g in _visual_model(PAPER_URDF)[1].geometryObjects]
    tracks = animation_tracks(commands)
    assert set(tracks) >= {visuals + n for n in names}

    trajectory = result["trajectory"]
    t = np.array(trajectory["t"])
    times, base = tracks[visuals + "base_0"][".position"]
    np.testing.assert_allclose(times, t - t[0])  # 121 samples < MAX_FRAMES: every sample
    # The base body moves with the computed base pose (its visual sits at the base frame) ...
    np.testing.assert_allclose(base, trajectory["base_position"], atol=1e-9)
    _, quat_xyzw = tracks[visuals + "base_0"][".quaternion"]
    wxyz = np.array(trajectory["base_quaternion_wxyz"])
    np.testing.assert_allclose(np.abs(np.sum(quat_xyzw[:, [3, 0, 1, 2]] * wxyz, axis=1)), 1.0,
                               atol=1e-9)
    # ... and the arm's tip sphere runs along the result's end-effector path.
    _, tip = tracks[visuals + "end_effector_0"][".position"]
    np.testing.assert_allclose(tip, trajectory["ee_position"], atol=1e-9)

    path = objects["/meshcat/plan/ee_path"]["geometries"][0]["data"]["attributes"]["position"]
    assert path["itemSize"] == 3
    transforms = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T
                  for c in commands if c["type"] == "set_transform"}
    np.testing.assert_allclose(transforms["/meshcat/plan/target"][:3, 3], result["ee_target"])
    assert "/meshcat/plan/corrected" in objects and "/meshcat/plan/com_path" in objects

    animation = next(c for c in commands if c["type"] == "set_animation")
    assert animation["options"]["repetitions"] == float("inf")
    assert animation["animations"][0]["clip"]["fps"] == 1.0
    assert "paper_6dof" in html and "F = " in html


def test_page_is_self_contained(paper_result, tmp_path):
    html = write_page(paper_result, tmp_path)
    references = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)""", html)
    assert all(r.startswith("data:") for r in references), references
    assert not re.search(r"""<script[^>]+src""", html)
    assert "MeshCat.Viewer" in html and len(html) > 800_000  # meshcat's viewer is inlined


def test_time_scale_and_no_loop(paper_result, tmp_path):
    commands = html_commands(write_page(paper_result, tmp_path, "--time-scale", "2.5",
                                        "--no-loop"))
    animation = next(c for c in commands if c["type"] == "set_animation")
    assert animation["options"]["repetitions"] == 1
    assert {clip["clip"]["fps"] for clip in animation["animations"]} == {2.5}


@pytest.mark.parametrize("mounted", [False, True], ids=["ur5", "ur5-on-satellite"])
def test_ur5_page_embeds_its_dae_meshes(mounted, ur5_result, tmp_path):
    if mounted:  # the URDF planner.cli.solve --robot ur5 writes: package:// meshes on the base
        urdf = mount_arm("ur5", tmp_path)
        ur5_result = make_result(tmp_path, urdf)
    else:
        urdf = ur5_urdf()
    html = write_page(ur5_result, tmp_path)
    objects = objects_by_path(html_commands(html))
    meshes = [g for g in _visual_model(urdf)[1].geometryObjects if g.meshPath.endswith(".dae")]
    assert len(meshes) == 7
    for geometry in meshes:
        mesh = objects[f"/meshcat/plan/robot/visuals/{geometry.name}"]["object"]
        assert mesh["type"] == "_meshfile_object" and mesh["format"] == "dae"
        assert mesh["data"] == Path(geometry.meshPath).read_text(), geometry.name
    assert len(html) < 6_000_000  # meshes are compressed (7 MB of .dae)


# ---------------------------------------------------------------------------------------------
# Replay: live server


@pytest.mark.slow
def test_live_replay_prints_the_url_and_exits_130_on_ctrl_c(paper_result):
    process = subprocess.Popen([sys.executable, "-m", "viz.replay", str(paper_result)],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    try:
        first = process.stdout.readline()
        assert first.startswith("meshcat viewer: http://127.0.0.1:"), first
        url = urlparse(first.split()[-1])
        while "Ctrl-C" not in process.stdout.readline():  # scene sent, now waiting
            assert process.poll() is None
        with socket.create_connection((url.hostname, url.port), timeout=5):
            pass  # the viewer's web server is up
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130
    assert "Traceback" not in err
    with pytest.raises(OSError):  # and the server went down with it
        socket.create_connection((url.hostname, url.port), timeout=2).close()


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_the_live_server_dies_with_a_sigkilled_replay(paper_result):
    import psutil

    process = subprocess.Popen([sys.executable, "-m", "viz.replay", str(paper_result)],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                               text=True)
    try:
        first = process.stdout.readline()
        assert first.startswith("meshcat viewer: http://127.0.0.1:"), first
        servers = psutil.Process(process.pid).children(recursive=True)
        assert servers  # meshcat's server
        process.kill()  # no cleanup runs in the replay
        process.wait()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    gone, alive = psutil.wait_procs(servers, timeout=10)
    for proc in alive:  # do not leave it running if the test fails
        proc.kill()
    assert not alive, "the meshcat server outlived its SIGKILLed replay"


def test_the_polish_is_drawn_after_the_swarms(paper_result):
    result = load(paper_result)
    swarm_evaluations = result["evaluations"]
    final = float(np.min(result["history"][-1]))
    result["polish"] = {"evaluations": 91, "start_fitness": final, "fitness": final - 1.0,
                        "iterations": 6, "status": "converged", "message": "converged"}
    result["evaluations"] = swarm_evaluations + 91
    result["fitness"] = final - 1.0  # the plan's F is the polished one
    ax = plots.fitness_figure(result).axes[0]
    star = [line for line in ax.get_lines() if line.get_marker() == "*"]
    assert len(star) == 1
    assert star[0].get_xdata()[0] == ax.get_lines()[0].get_xdata()[-1]  # the last generation
    assert star[0].get_ydata()[0] == final - 1.0
    assert "+91" in star[0].get_label()
    _, by_evaluation = plots.comparison_figure([result]).axes
    swarm, step, plan = by_evaluation.get_lines()
    assert swarm.get_xdata()[-1] == pytest.approx(swarm_evaluations)  # not spread over the polish
    np.testing.assert_allclose(step.get_xdata(), [swarm_evaluations, swarm_evaluations + 91])
    np.testing.assert_allclose(step.get_ydata(), [final, final - 1.0])
    assert plan.get_marker() == "*"  # the star after the polish
    np.testing.assert_allclose(plan.get_xydata(), [[swarm_evaluations + 91, final - 1.0]])
    result["polish"] = {"fitness": None}  # an unusable record is ignored, not an error
    assert not [line for line in plots.fitness_figure(result).axes[0].get_lines()
                if line.get_marker() == "*"]


# ---------------------------------------------------------------------------------------------
# Figures: units, labels, nothing cut off


def _inside_figure(fig):
    """Every artist's box (in pixels) lies within the figure's: nothing is cut off."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    texts = [t for ax in fig.axes for t in (ax.title, ax.xaxis.label, ax.yaxis.label)]
    for legend in fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]:
        texts += [*legend.get_texts(), legend.get_title()]
    texts = [t for t in texts if t.get_visible() and t.get_text()]
    assert len(texts) >= 3
    for text in texts:
        box = text.get_window_extent(renderer)
        assert box.x0 >= -1 and box.y0 >= -1 and box.x1 <= width + 1 and box.y1 <= height + 1, \
            f"'{text.get_text()}' is cut off: {box} outside {width} x {height}"
    tight = fig.get_tightbbox(renderer)  # inches
    assert tight.x0 >= -0.01 and tight.y0 >= -0.01
    assert tight.x1 <= fig.get_figwidth() + 0.01 and tight.y1 <= fig.get_figheight() + 0.01


def test_no_figure_is_cut_off(paper_result, ur5_result):
    first, second = load(paper_result), load(ur5_result)
    for _, draw in plots._PER_RESULT:
        fig = draw(first)
        if fig is not None:
            _inside_figure(fig)
    comparison = plots.comparison_figure([first, second])
    _inside_figure(comparison)
    labels = [ax.get_xlabel() for ax in comparison.axes]
    assert all(labels) and "evaluations" in labels[1]


def test_base_attitude_is_in_degrees_from_the_initial_attitude(paper_result):
    # make_result turns the base by 0.03 s(t) rad about a fixed axis
    result = load(paper_result)
    top, bottom = plots.base_attitude_figure(result).axes
    angle = top.get_lines()[0].get_ydata()
    assert "°" in top.get_ylabel() and "°" in bottom.get_ylabel()
    assert angle[0] == pytest.approx(0.0, abs=1e-12)
    assert angle[-1] == pytest.approx(np.degrees(0.03), rel=1e-9)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    vector = np.column_stack([line.get_ydata() for line in bottom.get_lines()])
    np.testing.assert_allclose(vector[-1], np.degrees(0.03) * axis, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(vector, axis=1), angle, atol=1e-9)


def test_rotation_from_first_matches_pinocchio(rng):
    from planner.core.lie import rotation_from_first_deg
    quats = rng.normal(size=(20, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    angle, vector = rotation_from_first_deg(quats)
    first = pin.Quaternion(quats[0, 0], *quats[0, 1:]).toRotationMatrix()
    for k in range(20):
        rot = pin.Quaternion(quats[k, 0], *quats[k, 1:]).toRotationMatrix()
        expected = pin.log3(first.T @ rot)
        np.testing.assert_allclose(np.radians(vector[k]), expected, atol=1e-9)
        assert np.radians(angle[k]) == pytest.approx(np.linalg.norm(expected), abs=1e-9)
    # q and -q are the same attitude
    np.testing.assert_allclose(rotation_from_first_deg(-quats)[1], vector, atol=1e-9)


def test_labels_name_the_robot_and_the_mode(paper_result, ur5_result):
    first, second = load(paper_result), load(ur5_result)
    second["optimizer"], second["polish"] = "sapso", None
    legend = plots.comparison_figure([first, second]).axes[0].get_legend()
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[0].startswith("paper_6dof, multi_swarm (seed 1)")
    assert texts[1].startswith("ur5_robot, sapso (seed 1), swarm only")
    refined = dict(second, refine={"fitness": 1.0})  # exact reach: the refine, no polish
    assert "swarm only" not in plots.base_position_figure(refined).axes[0].get_title()
    given = dict(first, optimizer=None, seed=None)
    assert "paper_6dof, given coefficients" in plots.joint_angles_figure(given).axes[0].get_title()
