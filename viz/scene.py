"""Meshcat scene of a plan: the robot animated along its trajectory, paths, markers, camera.

:func:`add_plan` draws one ``result.json`` into a ``meshcat.Visualizer`` (a live server or a
:class:`viz.static_html.RecordingWindow`). The robot's visual geometry (primitives, ``.dae``,
``.stl`` or ``.obj`` meshes through ``package://`` URIs) is loaded by Pinocchio's meshcat
visualizer; its motion is a meshcat animation, played in the browser, so the live viewer and the
static page show the same thing and both can be paused and scrubbed from meshcat's controls.

Everything is drawn under one node, ``/meshcat/plan``, shifted so that the scene sits where the
camera looks (below the caption's band). Inertial-frame positions [m] are kept inside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import coal
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import scipy.spatial
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from planner.collision.environment import objects_from_records
from planner.collision.proxy import bounding_box
from planner.core.errors import RobotDescriptionError
from planner.core.io import read_bytes
from planner.core.lie import wxyz_to_xyzw
from planner.model.robot import build_failure_reason, console_output, package_dirs

from .result import ResultFileError, trajectory_array

#: Root node of everything the plan draws.
ROOT = "plan"

#: At most this many key frames per animated node (Three.js interpolates between them).
MAX_FRAMES = 400

#: Colours (0xRRGGBB) of the paths and markers; the page legend uses the same names:
#: cyan, orange, white; red, green, pink.
COLORS = {"ee_path": 0x33D6FF, "base_path": 0xFF9A3C, "com": 0xF5F5F5,
          "target": 0xFF3030, "start": 0x3AD13A, "corrected": 0xFF77CC,
          "environment": 0xDDE3EA}

#: Background gradient (RGB in [0, 1]): dark blue-grey, light enough for dark meshes.
BACKGROUND_TOP = [0.36, 0.40, 0.47]
BACKGROUND_BOTTOM = [0.10, 0.12, 0.16]

#: Fraction of the view's half-height kept free at the top for the page's caption.
CAPTION_BAND = 0.14

# Meshcat's camera node is rotated so that three.js' y-up becomes z-up.
_CAMERA = "/Cameras/default/rotated/<object>"
_CAMERA_DIRECTION = np.array([1.0, -1.3, 0.7]) / np.linalg.norm([1.0, -1.3, 0.7])
_CAMERA_VERTICAL_FOV = np.deg2rad(75.0)


@dataclass(frozen=True)
class PlanScene:
    """What :func:`add_plan` drew.

    Attributes
    ----------
    geometry_paths : tuple of str
        Meshcat paths of the robot's visual geometries (each one animated).
    frame_times : ndarray
        Plan times of the animation's key frames [s].
    center : ndarray, shape (3,)
        Inertial-frame point shown at the origin of the viewer [m].
    radius : float
        Radius of a sphere around ``center`` that holds the whole motion [m].
    base_magnification : float
        Factor by which the base path is drawn magnified about its start.
    com_magnification : float or None
        The same for the system centre of mass (None: the result has no CoM path).
    legend : str
        What each colour shows, one line per group, for the page caption or the terminal.
    """

    geometry_paths: tuple
    frame_times: np.ndarray
    center: np.ndarray
    radius: float
    base_magnification: float
    com_magnification: float | None
    legend: str


class RobotVisuals:
    """The visual model of a URDF on a free-flyer root, posed from a result's samples.

    Parameters
    ----------
    urdf_path : str or Path
        URDF of the robot; ``package://`` mesh URIs are resolved with
        :func:`planner.model.robot.package_dirs`.
    joint_names : sequence of str
        Joint order of the result's ``joints`` columns. Joints of the URDF not listed stay at 0
        (clipped to their limits).

    Raises
    ------
    RobotDescriptionError
        If the URDF cannot be read (missing, not a regular file, over
        :data:`planner.core.io.MAX_INPUT_BYTES`) or Pinocchio cannot build the models.
    ResultFileError
        If a joint of ``joint_names`` is not a one-DoF joint of the URDF.
    """

    def __init__(self, urdf_path, joint_names):
        self.urdf_path = Path(urdf_path)
        read_bytes(self.urdf_path, "URDF", RobotDescriptionError)  # a device or FIFO refused
        failure = None
        with console_output() as console:  # urdfdom's C++ messages must not leak
            try:
                self.model, self.visual_model = pin.buildModelsFromUrdf(
                    str(self.urdf_path), package_dirs=package_dirs(),
                    root_joint=pin.JointModelFreeFlyer(),
                    geometry_types=pin.GeometryType.VISUAL)
            except (RuntimeError, ValueError) as exc:
                failure = exc
        if failure is not None:
            raise RobotDescriptionError(
                f"Pinocchio cannot build the visual model of {self.urdf_path}: "
                f"{build_failure_reason(console, failure)}") from None
        self.data = self.model.createData()
        self.visual_data = self.visual_model.createData()
        model_joints = [self.model.names[i] for i in range(2, self.model.njoints)]
        self._idx_q = []
        for name in joint_names:
            if name not in model_joints or self.model.joints[self.model.getJointId(name)].nq != 1:
                raise ResultFileError(
                    f"result joint '{name}' is not a one-DoF joint of {self.urdf_path}; its "
                    f"joints are: {', '.join(model_joints)}")
            self._idx_q.append(self.model.joints[self.model.getJointId(name)].idx_q)
        self._q_rest = np.clip(pin.neutral(self.model), self.model.lowerPositionLimit,
                               self.model.upperPositionLimit)

    def configuration(self, base_position, base_quaternion_wxyz, joints) -> np.ndarray:
        """Return the Pinocchio configuration of one sample (the quaternion is normalised)."""
        quat = np.asarray(base_quaternion_wxyz, float)
        q = self._q_rest.copy()
        q[:3] = base_position
        q[3:7] = wxyz_to_xyzw(quat / np.linalg.norm(quat))
        q[self._idx_q] = joints
        return q

    @property
    def on_arm(self) -> list:
        """Return, for each visual geometry, whether it moves relative to the base body."""
        return [g.parentJoint > 1 for g in self.visual_model.geometryObjects]

    def placements(self, q) -> list:
        """Return ``oMg`` (pin.SE3, inertial frame) of every visual geometry at ``q``."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)
        return [self.visual_data.oMg[i].copy() for i in range(self.visual_model.ngeoms)]

    def local_boxes(self) -> list:
        """Return the corners (8, 3) of each geometry's local bounding box, scale applied [m]."""
        boxes = []
        for geometry in self.visual_model.geometryObjects:
            try:
                geometry.geometry.computeLocalAABB()
                lo = np.array(geometry.geometry.aabb_local.min_)
                hi = np.array(geometry.geometry.aabb_local.max_)
            except (AttributeError, RuntimeError):  # pragma: no cover - exotic geometry
                lo = hi = np.zeros(3)
            corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                                for c in (lo[2], hi[2])])
            boxes.append(corners * np.asarray(geometry.meshScale))
        return boxes


def frame_indices(n_samples: int, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Return evenly spread sample indices (first and last included), at most ``max_frames``."""
    count = min(n_samples, max(2, max_frames))
    return np.unique(np.linspace(0, n_samples - 1, count).round().astype(int))


def add_plan(vis, result: dict, urdf_path, time_scale: float = 1.0, loop: bool = True,
             max_frames: int = MAX_FRAMES) -> PlanScene:
    """Draw a plan into a meshcat visualizer and start its animation.

    Parameters
    ----------
    vis : meshcat.Visualizer
        Live (server) or recording visualizer.
    result : dict
        A checked result (:func:`viz.result.load_result`).
    urdf_path : str or Path
        The robot's URDF.
    time_scale : float
        Playback speed: plan seconds per wall-clock second (2 plays twice as fast).
    loop : bool
        Repeat the animation forever; otherwise play once and hold the final pose.
    max_frames : int
        Largest number of animation key frames.
    """
    robot = RobotVisuals(urdf_path, result["joint_names"])
    t = trajectory_array(result, "t")
    joints = trajectory_array(result, "joints")
    base_position = trajectory_array(result, "base_position")
    base_quaternion = trajectory_array(result, "base_quaternion_wxyz")
    ee_position = trajectory_array(result, "ee_position")
    trajectory = result["trajectory"]
    com_position = (trajectory_array(result, "com_position")
                    if "com_position" in trajectory else None)

    frames = frame_indices(t.size, max_frames)
    poses = [robot.placements(robot.configuration(base_position[k], base_quaternion[k],
                                                   joints[k])) for k in frames]
    points = [ee_position] + [np.reshape(result[k], (1, 3)) for k in ("ee_target", "ee_corrected")
                              if result.get(k) is not None]
    environment = environment_objects(result)
    points += [_corners(shape, placement) for _, shape, placement in environment]
    gauges = {"base": (base_position, COLORS["base_path"])}
    if com_position is not None:
        gauges["com"] = (com_position, COLORS["com"])
    center, radius, magnified, magnification = _framing(robot, poses, points, gauges)
    root = vis[ROOT]
    root.set_transform(_translation(-center + _set_look(vis, radius)))

    names = _load_robot(vis, robot, poses[0])
    _draw_environment(root, environment)

    _markers(root, result, ee_position, gauges, magnified, radius)
    animation = Animation(default_framerate=time_scale)
    for k, frame_poses in zip(frames, poses):
        with animation.at_frame(vis, float(t[k] - t[0])) as frame:
            for name, placement in zip(names, frame_poses):
                frame[name].set_transform(placement.homogeneous)
            for name, path in magnified.items():
                frame[f"{ROOT}/{name}"].set_transform(_translation(path[k]))
    vis.set_animation(animation, play=True, repetitions=float("inf") if loop else 1)
    legend = _legend(result.get("ee_corrected") is not None, magnification)
    if environment:  # on the first line, the shorter one
        first, rest = legend.split("\n", 1)
        legend = f"{first}   silver: environment\n{rest}"
    return PlanScene(geometry_paths=tuple(names), frame_times=t[frames] - t[0],
                     center=center, radius=radius,
                     base_magnification=magnification["base"],
                     com_magnification=magnification.get("com"), legend=legend)


def _load_robot(vis, robot, first_poses) -> list:
    """Load the robot's meshes under ``ROOT/robot`` at its pose at t = 0; their node names."""
    viewer = MeshcatVisualizer(robot.model, None, robot.visual_model)
    viewer.initViewer(viewer=vis)
    viewer.loadViewerModel(rootNodeName=f"{ROOT}/robot")
    names = [viewer.getViewerNodeName(g, pin.GeometryType.VISUAL)
             for g in robot.visual_model.geometryObjects]
    scales = [np.asarray(g.meshScale, float) for g in robot.visual_model.geometryObjects]
    # the static pose carries the mesh scale; the animation then sets position + quaternion
    for name, placement, scale in zip(names, first_poses, scales):
        vis[name].set_transform(placement.homogeneous @ np.diag(np.append(scale, 1.0)))
    return names


def environment_objects(result: dict) -> list:
    """``(name, coal shape, inertial placement)`` of the bodies in result.json ``environment``."""
    try:
        return objects_from_records(result.get("environment") or [])
    except (KeyError, TypeError, ValueError, IndexError, RuntimeError) as exc:
        raise ResultFileError(f"result field environment is malformed ({exc})") from None


def _corners(shape, placement) -> np.ndarray:
    """Points (8, 3) of a box around ``shape`` in the inertial frame (for the framing)."""
    box, frame = (shape, pin.SE3.Identity()) if isinstance(shape, coal.Box) else (
        (coal.Box(*([2 * shape.radius] * 3)), pin.SE3.Identity())
        if isinstance(shape, coal.Sphere) else
        (coal.Box(2 * shape.radius, 2 * shape.radius, 2 * shape.halfLength), pin.SE3.Identity())
        if isinstance(shape, coal.Cylinder) else bounding_box(shape))
    placement = placement * frame
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    return (corners * np.asarray(box.halfSide)) @ placement.rotation.T + placement.translation


def _draw_environment(root, objects) -> None:
    """The bodies of the environment, still, under ``ROOT/environment``."""
    material = mg.MeshLambertMaterial(color=COLORS["environment"], opacity=0.85,
                                      transparent=True)
    for k, (name, shape, placement) in enumerate(objects):
        geometry, align = meshcat_geometry(shape)
        node = root[f"environment/{k:02d}_{name.replace('/', '_')}"]
        node.set_object(geometry, material)
        node.set_transform(placement.homogeneous @ align)


def _framing(robot, poses, points, gauges):
    """View centre and radius (arm, paths, markers); base and CoM paths magnified (mm moves)."""
    boxes = [box for box, on_arm in zip(robot.local_boxes(), robot.on_arm) if on_arm]
    arm_poses = [[pose for pose, on_arm in zip(frame, robot.on_arm) if on_arm] for frame in poses]
    _, radius = _bounds(boxes, arm_poses, points)
    magnified, magnification = {}, {}
    for name, (path, _) in gauges.items():
        magnification[name] = magnification_for(path, 0.15 * radius)
        magnified[name] = path[0] + magnification[name] * (path - path[0])
    center, radius = _bounds(boxes, arm_poses, points + list(magnified.values()))
    return center, radius, magnified, magnification


def _markers(root, result, ee_position, gauges, magnified, radius):
    """The end-effector path, start, target, corrected end, and the magnified gauges."""
    marker = float(np.clip(0.024 * radius, 0.01, 0.1))
    _line(root["ee_path"], ee_position, COLORS["ee_path"])
    _sphere(root["start"], ee_position[0], 0.8 * marker, COLORS["start"])
    # the target on top of everything: the arm (or the corrected end) never hides it
    _sphere(root["target"], result["ee_target"], 1.2 * marker, COLORS["target"], on_top=True)
    if result.get("ee_corrected") is not None:
        _sphere(root["corrected"], result["ee_corrected"], 0.8 * marker, COLORS["corrected"])
    for name, (_, color) in gauges.items():
        _line(root[f"{name}_path"], magnified[name], color, on_top=True)
        _sphere(root[name], magnified[name][0], 0.6 * marker, color, on_top=True)


def _legend(corrected: bool, magnification: dict) -> str:
    """What each colour shows, as :func:`_markers` draws it."""
    return ("cyan line: end-effector path   red ball: target (on top)   green ball: start"
            + ("   pink ball: corrected end" if corrected else "")
            + f"\norange line and ball: base path{_times(magnification['base'])}"
            + (f"   white line and ball: system CoM{_times(magnification['com'])}"
               if "com" in magnification else ""))


def _times(factor: float) -> str:
    return "" if factor == 1.0 else f" (magnified {factor:g}x about its start)"


def magnification_for(path, size: float, largest: float = 1000.0) -> float:
    """Return the power of ten (1 to ``largest``) that makes ``path`` about ``size`` long.

    ``path`` (T, 3) is magnified about its first point; a path about ``size`` long or longer
    (or that does not move) is drawn as is.
    """
    extent = float(np.max(np.linalg.norm(np.asarray(path) - path[0], axis=1)))
    if extent <= 0.0:
        return 1.0
    return float(np.clip(10.0 ** np.round(np.log10(size / extent)), 1.0, largest))


def _bounds(local_boxes, poses, point_sets):
    """Return the centre and radius of a sphere holding every geometry and point [m]."""
    points = [np.asarray(p, float).reshape(-1, 3) for p in point_sets]
    for frame_poses in (poses[0], poses[len(poses) // 2], poses[-1]):
        for corners, placement in zip(local_boxes, frame_poses):
            points.append(corners @ placement.rotation.T + placement.translation)
    points = np.vstack(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.1)
    return center, radius


def _set_look(vis, radius) -> np.ndarray:
    """Background, no grid, a camera framing a sphere of ``radius`` below the caption's band.

    Returns the shift [m] (down the screen) to apply to the scene (:data:`CAPTION_BAND`).
    """
    vis["/Background"].set_property("top_color", BACKGROUND_TOP)
    vis["/Background"].set_property("bottom_color", BACKGROUND_BOTTOM)
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    distance = 0.95 * radius / np.sin(0.5 * _CAMERA_VERTICAL_FOV) / (1.0 - CAPTION_BAND)
    x, y, z = distance * _CAMERA_DIRECTION
    vis[_CAMERA].set_property("position", [float(x), float(z), float(-y)])  # three.js y-up
    vis[_CAMERA].set_property("far", float(max(100.0, 20.0 * distance)))
    up = np.array([0.0, 0.0, 1.0]) - _CAMERA_DIRECTION[2] * _CAMERA_DIRECTION
    half_height = distance * np.tan(0.5 * _CAMERA_VERTICAL_FOV)
    return -CAPTION_BAND * half_height * up / np.linalg.norm(up)


#: Meshcat cylinders run along y; URDF/coal cylinders along z.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def meshcat_geometry(shape):
    """The meshcat geometry of a coal shape and the transform that aligns it (or None, None)."""
    if isinstance(shape, coal.Cylinder):
        return mg.Cylinder(2 * shape.halfLength, shape.radius), _Y_TO_Z
    if isinstance(shape, coal.Box):
        return mg.Box(list(2 * np.asarray(shape.halfSide))), np.eye(4)
    if isinstance(shape, coal.Sphere):
        return mg.Sphere(shape.radius), np.eye(4)
    if isinstance(shape, coal.ConvexBase):
        points = np.asarray(shape.points(), dtype=float)
        hull = scipy.spatial.ConvexHull(points)
        return mg.TriangularMeshGeometry(points, hull.simplices), np.eye(4)
    return None, None


def _translation(p) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = p
    return matrix


def _on_top(on_top: bool) -> dict:
    # Transparent objects are drawn after opaque ones; without depth test they stay visible.
    return {"transparent": True, "depthTest": False} if on_top else {}


def _line(node, points, color, on_top=False):
    positions = np.asarray(points, dtype=np.float32).T
    material = mg.LineBasicMaterial(color=color, linewidth=2, **_on_top(on_top))
    node.set_object(mg.Line(mg.PointsGeometry(positions), material))


def _sphere(node, position, radius, color, on_top=False, wireframe=False):
    material = mg.MeshLambertMaterial(color=color, wireframe=wireframe, **_on_top(on_top))
    node.set_object(mg.Sphere(float(radius)), material)
    node.set_transform(_translation(np.asarray(position, float)))
