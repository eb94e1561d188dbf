"""Collision geometry of the robot and the exact clearance check (coal through Pinocchio).

Every body is on the robot (the satellite is the root link), so the distance between two bodies
depends on the joint angles only: the check puts the base at the identity pose. The geometry is
the URDF's ``<collision>`` elements, loaded by ``pin.buildGeomFromUrdf``; meshes are replaced by
their convex hulls (coal's ``buildConvexHull``), so coal's GJK/EPA gives a *signed* distance
(negative: penetration depth) and the check errs on the safe side (a hull contains its mesh).

Which pairs are checked (:func:`collision_pairs`). A *body* is a Pinocchio joint with the links
fixed to it (the satellite body is the free-flyer joint: the satellite and whatever is fixed on
it, e.g. an arm's base link). Pairs of geometry objects are checked unless

- both are on the same body (rigidly fixed to each other), or
- their bodies are adjacent, i.e. one joint connects them (the SRDF "Adjacent" rule): links
  that touch at their common joint by construction, such as the first arm link on its mount;
- the robot's SRDF disables them (``[robot] srdf``: its ``<disable_collisions>`` entries,
  removed by Pinocchio's SRDF reader ``pin.removeCollisionPairs``; the standard arms' shipped
  files are ``robots/<arm>.srdf``), or a caller's ``disabled`` list names them.

So every arm link is checked against the satellite except the first one, mounted on it, and every
pair of arm links is checked except neighbours and what the SRDF disables. The capsule proxy
(:mod:`planner.collision.proxy`) covers exactly :attr:`CollisionModel.pairs`, so the search and
the exact check see the same pairs. ``docs/collision.md`` has the lists per robot.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.core.errors import PlannerError, RobotDescriptionError
from planner.core.io import read_bytes
from planner.core.lie import IDENTITY_WXYZ
from planner.model.robot import FreeFlyingRobot, build_failure_reason, console_output, package_dirs
from planner.model.srdf import read_disabled_pairs

#: Default clearance ``[task] clearance``: pairs closer than this are penalized [m].
DEFAULT_CLEARANCE = 0.02
#: Index of Pinocchio's free-flyer joint: the satellite body.
SATELLITE_JOINT = 1


class CollisionModelError(PlannerError):
    """The collision geometry of a robot cannot be built or used."""


@dataclass(frozen=True)
class ClearanceCheck:
    """The exact clearance of N joint states.

    Attributes
    ----------
    min_distance : ndarray (N,)
        Smallest signed distance over the checked pairs [m]; negative: penetration depth.
    pair_index : ndarray (N,) of int
        Index in :attr:`CollisionModel.pairs` of the closest pair.
    pair_names : tuple of (str, str)
        URDF link names of the closest pair, per state.
    distances : ndarray (N, K)
        Signed distance of every pair [m].
    """

    min_distance: np.ndarray
    pair_index: np.ndarray
    pair_names: tuple
    distances: np.ndarray

    @property
    def worst(self) -> int:
        """Index of the state with the smallest distance."""
        return int(np.argmin(self.min_distance))


def link_name(geometry: pin.GeometryObject) -> str:
    """The URDF link of a geometry object (``buildGeomFromUrdf`` names them ``<link>_<k>``)."""
    return geometry.name.rsplit("_", 1)[0]


def load_geometry(robot: FreeFlyingRobot, urdf_path=None) -> pin.GeometryModel:
    """The URDF's collision geometry for ``robot``, meshes replaced by their convex hulls."""
    path = str(urdf_path if urdf_path is not None else robot.urdf_path)
    composed = urdf_path is None and robot.urdf_text is not None  # its file is gone
    failure = None
    with console_output() as console:  # urdfdom's C++ lines: into the error, not the terminal
        try:
            if composed:
                geometry = pin.buildGeomFromUrdfString(robot.model, robot.urdf_text,
                                                       pin.GeometryType.COLLISION,
                                                       package_dirs=package_dirs())
            else:
                geometry = pin.buildGeomFromUrdf(robot.model, path, pin.GeometryType.COLLISION,
                                                 package_dirs=package_dirs())
        except (RuntimeError, ValueError) as exc:
            failure = exc
    if failure is not None:
        raise RobotDescriptionError(f"cannot load the collision geometry of {path}: "
                                    f"{build_failure_reason(console, failure)}") from None
    _check_all_read(geometry, robot.urdf_text if composed else read_bytes(
        path, "URDF", RobotDescriptionError), path, console)
    if geometry.ngeoms == 0:
        raise CollisionModelError(f"URDF {path} has no <collision> element: add collision "
                                  "geometry to check clearance")
    convex_hulls(geometry)
    return geometry


def convex_hulls(geometry: pin.GeometryModel, error=None) -> None:
    """Replace every mesh of ``geometry`` by its convex hull, in place (scaled meshes refused).

    ``error`` is the exception class of a refusal (:class:`CollisionModelError` by default).
    """
    for obj in geometry.geometryObjects:
        shape = obj.geometry
        if hasattr(shape, "buildConvexHull"):
            scale = np.asarray(obj.meshScale, dtype=float)
            if not np.allclose(scale, 1.0):
                raise (error or CollisionModelError)(
                    f"geometry {obj.name}: scaled meshes are not supported (meshScale "
                    f"{scale.tolist()})")
            shape.buildConvexHull(True, "Qt")
            obj.geometry = shape.convex


def _check_all_read(geometry: pin.GeometryModel, text, path: str, console: list) -> None:
    """Refuse a URDF whose ``<collision>`` elements urdfdom did not all read.

    :mod:`planner.model.validation` refuses the elements urdfdom is known to drop; this compares
    the counts per link, so whatever else urdfdom loses is an error too, not a link left out of
    the check.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"URDF {path} is not valid XML ({exc})") from None
    read = Counter(link_name(obj) for obj in geometry.geometryObjects)
    for link in root.iter("link"):
        name, written = link.get("name"), len(link.findall("collision"))
        if read.get(name, 0) != written:
            reasons = [line.strip()[len("Error:"):].strip() for line in console
                       if line.strip().startswith("Error:")]
            why = f" ({reasons[0]})" if reasons else ""
            raise RobotDescriptionError(
                f"link '{name}' in {path} has {written} <collision> elements but "
                f"{read.get(name, 0)} were read{why}: fix the URDF so that every one is checked")


def _adjacent(model: pin.Model, a: int, b: int) -> bool:
    return a == b or model.parents[a] == b or model.parents[b] == a


def collision_pairs(model: pin.Model, geometry: pin.GeometryModel, disabled=()) -> tuple:
    """Pairs ``(i, j)``, ``i < j``, of geometry objects to check (rule: module docstring).

    The SRDF is applied by :func:`build_collision_model`; ``disabled`` is an iterable of link
    name pairs (either order) also left out.
    """
    off = {frozenset(names) for names in disabled}
    objects = geometry.geometryObjects
    pairs = []
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            a, b = objects[i], objects[j]
            if _adjacent(model, a.parentJoint, b.parentJoint):
                continue
            if frozenset((link_name(a), link_name(b))) in off:
                continue
            pairs.append((i, j))
    return tuple(pairs)


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """Collision geometry and checked pairs of a robot; distances at joint states.

    Build it with :func:`build_collision_model`.

    Attributes
    ----------
    robot : FreeFlyingRobot
    geometry : pinocchio.GeometryModel
        The collision objects (meshes as convex hulls), placed relative to their joints.
    pairs : tuple of (int, int)
        Indices of the checked pairs in ``geometry.geometryObjects``.
    """

    robot: FreeFlyingRobot
    geometry: pin.GeometryModel
    pairs: tuple

    @property
    def pair_names(self) -> tuple:
        """URDF link names of each checked pair."""
        objects = self.geometry.geometryObjects
        return tuple((link_name(objects[i]), link_name(objects[j])) for i, j in self.pairs)

    def distances(self, theta, base_position=None, base_quaternion_wxyz=None) -> np.ndarray:
        """Signed distance of every pair at joint states ``theta`` (N, n): (N, K) [m].

        The base is at the identity pose unless a pose is given (the distances do not depend
        on it: every body is on the robot).
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        if theta.shape[-1] != self.robot.n_joints:
            raise CollisionModelError(f"joint states need {self.robot.n_joints} angles, got "
                                      f"{theta.shape[-1]}")
        model, geometry = self.robot.model, self.geometry
        data, geometry_data = model.createData(), pin.GeometryData(geometry)
        out = np.empty((theta.shape[0], len(self.pairs)))
        for row, joints in enumerate(theta):
            q = self._configuration(joints, base_position, base_quaternion_wxyz)
            pin.computeDistances(model, data, geometry, geometry_data, q)
            out[row] = [result.min_distance for result in geometry_data.distanceResults]
        return out

    @functools.cached_property
    def _work_data(self) -> tuple:
        """Pinocchio's and the geometry's work data of the one-pair calls, made once."""
        return self.robot.model.createData(), pin.GeometryData(self.geometry)

    def pair_distances(self, theta, pair: int) -> np.ndarray:
        """Signed distance of checked pair ``pair`` alone at joint states ``theta`` (N, n) [m].

        What :meth:`distances` gives in its column ``pair``, without the other pairs (the
        dense check's local refinement and the solve's mesh constraints ask for one pair).
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        model, geometry = self.robot.model, self.geometry
        data, geometry_data = self._work_data
        out = np.empty(theta.shape[0])
        for row, joints in enumerate(theta):
            pin.updateGeometryPlacements(model, data, geometry, geometry_data,
                                         self._configuration(joints, None, None))
            out[row] = pin.computeDistance(geometry, geometry_data, int(pair)).min_distance
        return out

    def pair_gradient(self, joints, pair: int) -> tuple:
        """``(d, dd/dtheta (n,))`` of checked pair ``pair`` at one joint state.

        Analytic, from coal's nearest points and normal: ``d`` moves with the relative
        velocity of the two nearest points along the normal, ``dd = n . (J_2 - J_1) dtheta``,
        ``J_i`` the Jacobian of the nearest point of object i held fixed to its joint (the
        distance of two convex bodies is differentiable wherever the nearest points are
        unique). Finite differences of coal's distance carry GJK's rounding (up to 1e-7 m on
        the UR5's hulls), too much for a step of 1e-6 rad.
        """
        model, geometry = self.robot.model, self.geometry
        data, geometry_data = self._work_data
        q = self._configuration(np.asarray(joints, dtype=float), None, None)
        pin.computeJointJacobians(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
        result = pin.computeDistance(geometry, geometry_data, int(pair))
        normal = np.asarray(result.normal, dtype=float)
        first, second = self.pairs[int(pair)]
        objects = geometry.geometryObjects
        slope = np.zeros(model.nv)
        for obj, point, sign in ((objects[first], result.getNearestPoint1(), -1.0),
                                 (objects[second], result.getNearestPoint2(), 1.0)):
            jacobian = pin.getJointJacobian(model, data, obj.parentJoint,
                                            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            arm = np.asarray(point) - data.oMi[obj.parentJoint].translation
            # velocity of the point: v_joint + omega x arm = J_v - [arm]x J_omega
            slope += sign * normal @ (jacobian[:3] - pin.skew(arm) @ jacobian[3:])
        return float(result.min_distance), slope[6:]  # the free flyer's 6 columns first

    def placements(self, joints, base_position=None, base_quaternion_wxyz=None) -> list:
        """``oMg`` (pin.SE3) of every collision object at one state (base identity by default)."""
        q = self._configuration(joints, base_position, base_quaternion_wxyz)
        data, geometry_data = self.robot.model.createData(), pin.GeometryData(self.geometry)
        pin.updateGeometryPlacements(self.robot.model, data, self.geometry, geometry_data, q)
        return [geometry_data.oMg[i].copy() for i in range(self.geometry.ngeoms)]

    def closest_pair(self, joints, base_position=None, base_quaternion_wxyz=None):
        """The closest pair at one state: ``(distance [m], (link, link), points (2, 3))``.

        The points are the nearest (or, when penetrating, the deepest) points of the two
        objects, in the frame of the given base pose.
        """
        q = self._configuration(joints, base_position, base_quaternion_wxyz)
        data, geometry_data = self.robot.model.createData(), pin.GeometryData(self.geometry)
        pin.computeDistances(self.robot.model, data, self.geometry, geometry_data, q)
        results = geometry_data.distanceResults
        k = int(np.argmin([r.min_distance for r in results]))
        points = np.array([results[k].getNearestPoint1(), results[k].getNearestPoint2()])
        return float(results[k].min_distance), self.pair_names[k], points

    def _configuration(self, joints, base_position, base_quaternion_wxyz) -> np.ndarray:
        position = np.zeros(3) if base_position is None else base_position
        attitude = IDENTITY_WXYZ if base_quaternion_wxyz is None else base_quaternion_wxyz
        return self.robot.configuration(position, attitude, joints)

    def check(self, theta) -> ClearanceCheck:
        """The exact clearance of joint states ``theta`` (N, n), with the closest pair."""
        distances = self.distances(theta)
        index = np.argmin(distances, axis=1)
        names = self.pair_names
        return ClearanceCheck(min_distance=distances[np.arange(len(index)), index],
                              pair_index=index, pair_names=tuple(names[k] for k in index),
                              distances=distances)


def build_collision_model(robot: FreeFlyingRobot, urdf_path=None, disabled=(),
                          srdf_path=None) -> CollisionModel:
    """Load the collision geometry of ``robot`` (its URDF by default) and choose the pairs.

    The pairs of :func:`collision_pairs`, less those the SRDF disables (``srdf_path``, by
    default the robot's own ``robot.srdf_path``), through Pinocchio's SRDF reader.
    """
    geometry = load_geometry(robot, urdf_path)
    pairs = collision_pairs(robot.model, geometry, disabled)
    geometry.removeAllCollisionPairs()
    for i, j in pairs:
        geometry.addCollisionPair(pin.CollisionPair(i, j))
    srdf = robot.srdf_path if srdf_path is None else srdf_path
    if srdf is not None:
        if srdf_path is not None:  # the robot's own was checked when it was loaded
            read_disabled_pairs(srdf, robot.model)
        pin.removeCollisionPairs(robot.model, geometry, str(srdf))
        pairs = tuple((pair.first, pair.second) for pair in geometry.collisionPairs)
    if not pairs:
        raise CollisionModelError(f"{robot.urdf_path}: no pair of collision objects to check")
    return CollisionModel(robot=robot, geometry=geometry, pairs=pairs)


def clearance_penalty(distances, clearance: float = DEFAULT_CLEARANCE) -> np.ndarray:
    """Sum over pairs of the peak shortfall below ``clearance`` along each path [m].

    ``sum_k max_t max(clearance - d_k(t), 0)`` for distances of shape (..., T, K): zero when
    every pair is at least ``clearance`` apart at every time, growing linearly with the
    penetration (like the rate term of eq. (4.1)). Returns shape (...,).
    """
    distances = np.asarray(distances, dtype=float)
    if distances.ndim < 2:
        raise CollisionModelError(f"distances need shape (..., T, K), got {distances.shape}")
    if not (np.isfinite(clearance) and clearance >= 0):
        raise CollisionModelError(f"clearance must be a finite number >= 0 m, got {clearance}")
    shortfall = np.maximum(clearance - distances, 0.0)
    return shortfall.max(axis=-2).sum(axis=-1)
