"""Collision geometry of a plan in meshcat: ``python -m viz.replay RESULT --collision``.

The exact check (:mod:`planner.collision.geometry`: coal on the URDF's ``<collision>`` objects,
meshes as convex hulls; with the bodies of result.json ``environment``,
:mod:`planner.collision.environment`) runs over every saved sample of the plan. The collision
objects are drawn, translucent, at the sample where the closest pair is closest (green, the two
objects of that pair red), with a red line between their nearest points (or deepest points, if they
penetrate). It is a still overlay next to the animated visual model, under
``/meshcat/plan/collision``.
"""

from __future__ import annotations

from dataclasses import dataclass

import meshcat.geometry as mg
import numpy as np

from planner.collision.environment import build_environment_check
from planner.collision.geometry import SATELLITE_JOINT, build_collision_model, link_name
from planner.config.files import load_settings
from planner.core.errors import PlannerError
from planner.model.robot import load_robot

from .result import trajectory_array
from .scene import environment_objects, meshcat_geometry

#: Node of the overlay, under the plan's root.
NODE = "plan/collision"
CLEAR, CLOSEST = 0x3AD13A, 0xFF3030
@dataclass(frozen=True)
class ClosestApproach:
    """Where the plan comes closest to a collision.

    Attributes
    ----------
    t : float
        Plan time of the closest sample [s].
    distance : float
        Signed distance of the closest pair there [m]; negative: penetration depth.
    pair : tuple of str
        URDF links of that pair.
    points : ndarray (2, 3)
        Nearest points of the two objects, inertial frame [m].
    """

    t: float
    distance: float
    pair: tuple
    points: np.ndarray

    @property
    def caption(self) -> str:
        """One line for the page caption or the terminal."""
        state = "clear" if self.distance > 0 else "COLLIDING"
        return (f"collision geometry at t = {self.t:.3g} s: closest pair {self.pair[0]} - "
                f"{self.pair[1]}, {1e3 * self.distance:.1f} mm ({state}; red line)")


def closest_approach(collision, result: dict, environment=None) -> ClosestApproach:
    """Run the exact check over the result's samples; the closest pair at its worst sample.

    ``environment``: the :class:`~planner.collision.environment.EnvironmentCheck` of the
    result's bodies, whose pairs count too (None: the robot's pairs only).
    """
    t = trajectory_array(result, "t")
    joints = trajectory_array(result, "joints")
    positions = trajectory_array(result, "base_position")
    quaternions = trajectory_array(result, "base_quaternion_wxyz")
    check = collision.check(joints)
    k = check.worst
    distance, pair, points = collision.closest_pair(joints[k], positions[k], quaternions[k])
    if environment is not None:
        d = environment.distances(joints, positions, quaternions).min(axis=1)
        j = int(np.argmin(d))
        if d[j] < distance:
            k = j
            distance, pair, points = environment.closest_pair(joints[k], positions[k],
                                                              quaternions[k])
    return ClosestApproach(t=float(t[k] - t[0]), distance=distance, pair=pair, points=points)


def plan_srdf(urdf_path):
    """The SRDF a URDF is planned with by its path (its companion config's, a standard arm's).

    A composed arm's URDF in a plan's folder has its companion config beside it, which names
    the shipped SRDF; None when nothing names one (or the config cannot be read).
    """
    try:
        return load_settings(robot=str(urdf_path)).srdf
    except PlannerError:
        return None


def add_collision(vis, result: dict, urdf_path) -> ClosestApproach:
    """Draw the collision objects at the plan's closest approach; return that approach."""
    collision = build_collision_model(load_robot(urdf_path, srdf=plan_srdf(urdf_path)))
    bodies = environment_objects(result)
    environment = build_environment_check(collision, placed=bodies) if bodies else None
    approach = closest_approach(collision, result, environment)
    t = trajectory_array(result, "t")
    k = int(np.argmin(np.abs(t - t[0] - approach.t)))
    placements = collision.placements(
        trajectory_array(result, "joints")[k], trajectory_array(result, "base_position")[k],
        trajectory_array(result, "base_quaternion_wxyz")[k])
    node = vis[NODE]
    for g, obj in enumerate(collision.geometry.geometryObjects):
        geometry, align = meshcat_geometry(obj.geometry)
        if geometry is None:  # pragma: no cover - shapes the URDF loader does not make
            continue
        color = CLOSEST if link_name(obj) in approach.pair else CLEAR
        opacity = 0.15 if obj.parentJoint == SATELLITE_JOINT else 0.4  # the big body: fainter
        material = mg.MeshLambertMaterial(color=color, opacity=opacity, transparent=True)
        child = node[f"{g:02d}_{obj.name}"]
        child.set_object(geometry, material)
        child.set_transform(placements[g].homogeneous @ align)
    for k, (name, shape, placement) in enumerate(bodies):  # the environment, fixed
        geometry, align = meshcat_geometry(shape)
        color = CLOSEST if name in approach.pair else CLEAR
        material = mg.MeshLambertMaterial(color=color, opacity=0.15, transparent=True)
        child = node[f"environment_{k:02d}_{name.replace('/', '_')}"]
        child.set_object(geometry, material)
        child.set_transform(placement.homogeneous @ align)
    line = mg.LineBasicMaterial(color=CLOSEST, linewidth=4, transparent=True, depthTest=False)
    node["closest"].set_object(mg.Line(mg.PointsGeometry(approach.points.T.astype(np.float32)),
                                       line))
    for i, point in enumerate(approach.points):
        marker = node[f"closest_point_{i}"]
        marker.set_object(mg.Sphere(0.02), mg.MeshBasicMaterial(color=CLOSEST))
        transform = np.eye(4)
        transform[:3, 3] = point
        marker.set_transform(transform)
    return approach
