"""Meshcat scene of a sweep: the robot at its start and the targets coloured by disturbance.

``python -m viz.replay OUT`` (OUT a folder written by ``python -m planner.sweep``) draws the
robot at the sweep's initial base pose and joint angles, and every planned target as a point
coloured by the final base attitude change of its plan (viridis: dark purple least, yellow
most), unreachable targets dark grey, and the least disturbed target inside a white wire
sphere. ``--html FILE`` writes one self-contained page instead of starting a server.
"""

from __future__ import annotations

import webbrowser
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from pinocchio.visualize import MeshcatVisualizer

from planner.core.errors import OutputError
from planner.core.io import atomic_write_bytes, check_output_file

from .live import live_visualizer, wait_for_ctrl_c
from .result import ResultFileError, _array
from .scene import ROOT, RobotVisuals, _bounds, _set_look, _sphere, _translation
from .static_html import RecordingWindow
from .sweep_map import LABEL, VALUE, load_sweep

#: Colour of unreachable targets (0xRRGGBB) and of the marker around the least disturbed one.
UNREACHABLE, BEST = 0x404040, 0xFFFFFF


def is_sweep(path) -> bool:
    """Whether ``path`` is a folder holding a sweep (``manifest.json``)."""
    path = Path(path)
    return path.is_dir() and (path / "manifest.json").is_file()


def _colors(values: np.ndarray) -> np.ndarray:
    """Viridis colours (N, 3) of ``values`` on their own range."""
    from matplotlib import colormaps

    lo, hi = float(np.min(values)), float(np.max(values))
    scaled = (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values)
    return colormaps["viridis"](scaled)[:, :3]


def _points(node, positions, colors, size):
    node.set_object(mg.PointCloud(np.asarray(positions, np.float32).T,
                                  np.asarray(colors, np.float32).T, size=float(size)))


def scene_fields(manifest: dict, source="manifest.json") -> tuple:
    """``(urdf, joint_names, base_position, base_quaternion_wxyz, joint_initial)`` of a manifest.

    Raises
    ------
    ResultFileError
        Naming the first field that is missing or of the wrong type or size.
    """
    urdf, names = manifest.get("urdf"), manifest.get("joint_names")
    if not isinstance(urdf, str) or not urdf:
        raise ResultFileError(f"{source}: field urdf must be the path of a URDF")
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ResultFileError(f"{source}: field joint_names must be a list of joint names")
    settings = manifest.get("settings")
    task = settings.get("task") if isinstance(settings, dict) else None
    if not isinstance(task, dict):
        raise ResultFileError(f"{source}: field settings.task must be an object")
    fields = [_array(task.get(key), shape, f"{source}: field settings.task.{key}")
              for key, shape in (("base_position", (3,)), ("base_quaternion_wxyz", (4,)),
                                 ("joint_initial", (len(names),)))]
    if not np.linalg.norm(fields[1]) > 0:
        raise ResultFileError(f"{source}: field settings.task.base_quaternion_wxyz is zero")
    return (urdf, names, *fields)


def add_sweep(vis, manifest: dict, rows, source="manifest.json") -> str:
    """Draw the sweep into a meshcat visualizer; return the legend text.

    Raises
    ------
    PlannerError
        If the manifest lacks a field the scene needs (:func:`scene_fields`) or its URDF cannot
        be read (a bounded read: a device or FIFO is refused) or built.
    """
    urdf, names, base_position, base_quaternion, joints = scene_fields(manifest, source)
    robot = RobotVisuals(urdf, names)
    q = robot.configuration(base_position, base_quaternion, joints)
    poses = robot.placements(q)
    targets = rows[["x", "y", "z"]].to_numpy(dtype=float)
    boxes = [b for b, on_arm in zip(robot.local_boxes(), robot.on_arm) if on_arm]
    arm = [p for p, on_arm in zip(poses, robot.on_arm) if on_arm]
    center, radius = _bounds(boxes, [arm], [targets])
    vis[ROOT].set_transform(_translation(-center))
    _set_look(vis, radius)

    viewer = MeshcatVisualizer(robot.model, None, robot.visual_model)
    viewer.initViewer(viewer=vis)
    viewer.loadViewerModel(rootNodeName=f"{ROOT}/robot")
    for geometry, placement in zip(robot.visual_model.geometryObjects, poses):
        name = viewer.getViewerNodeName(geometry, pin.GeometryType.VISUAL)
        scale = np.append(np.asarray(geometry.meshScale, float), 1.0)
        vis[name].set_transform(placement.homogeneous @ np.diag(scale))

    size = float(np.clip(0.05 * radius, 0.02, 0.1))
    reached = rows[rows["reached"]]
    legend = [f"{len(rows)} of {manifest.get('points')} targets, grid {manifest.get('grid')}"]
    if len(reached):
        values = reached[VALUE].to_numpy(dtype=float)
        _points(vis[ROOT]["targets"], reached[["x", "y", "z"]], _colors(values), size)
        best = reached.loc[reached[VALUE].idxmin()]
        _sphere(vis[ROOT]["best"], best[["x", "y", "z"]].to_numpy(float), size, BEST,
                wireframe=True)
        legend.append(f"points: {LABEL}, dark purple {values.min():.3g} to yellow "
                      f"{values.max():.3g}")
        legend.append(f"white wire sphere: least, {best[VALUE]:.3g} deg at ({_m(best['x'])}, "
                      f"{_m(best['y'])}, {_m(best['z'])}) m")
    lost = rows[~rows["reached"]]
    if len(lost):
        _points(vis[ROOT]["unreachable"], lost[["x", "y", "z"]],
                np.tile([[0.25, 0.25, 0.25]], (len(lost), 1)), size)
        legend.append(f"dark grey: {len(lost)} unreachable")
    legend.append("robot at its start pose")
    return "\n".join(legend)


def write_sweep_html(out_dir, html: Path) -> int:
    """Write the sweep's scene as one self-contained HTML file; return its size."""
    check_output_file(html)  # only a regular file is replaced (not a FIFO, symlink, device)
    manifest, rows = load_sweep(out_dir)
    folder = html.resolve().parent
    if not folder.is_dir():
        raise OutputError(f"cannot write {html}: folder {folder} does not exist")
    if html.is_dir():
        raise OutputError(f"cannot write {html}: it is a folder; give a file name")
    window = RecordingWindow(title=f"{Path(out_dir).name}: disturbance map")
    vis = meshcat.Visualizer(window=window)
    window.info = add_sweep(vis, manifest, rows, Path(out_dir) / "manifest.json")
    page = vis.static_html().encode("utf-8")
    atomic_write_bytes(html, page)
    return len(page)


def serve_sweep(out_dir, open_browser: bool = False) -> None:
    """Start a meshcat server, draw the sweep, print the URL and wait (until Ctrl-C)."""
    manifest, rows = load_sweep(out_dir)
    with live_visualizer() as vis:
        print(add_sweep(vis, manifest, rows, Path(out_dir) / "manifest.json"), flush=True)
        wait_for_ctrl_c(vis, open_browser)


def replay_sweep(args) -> int:
    """``viz.replay`` on a sweep folder (its parsed ``args``): write the page or serve it."""
    if args.html is None:
        serve_sweep(args.result, args.open)
        return 0
    size = write_sweep_html(args.result, args.html)
    print(f"wrote {args.html} ({size / 1e6:.1f} MB): open it in a web browser, no server or "
          "network needed")
    if args.open:
        webbrowser.open(args.html.resolve().as_uri())
    return 0


def _m(value) -> str:
    """A coordinate [m] for a message (a linspace's -5.6e-17 is 0)."""
    return f"{round(float(value), 9) + 0.0:.4g}"
