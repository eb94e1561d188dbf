"""Bodies in the environment: rigid bodies fixed in the inertial frame (``[[environment]]``).

A body is a primitive (``box``, ``sphere``, ``cylinder``) or the ``<collision>`` geometry of a
URDF (meshes replaced by their convex hulls, as for the robot), placed by ``position`` and
``quaternion_wxyz``. :meth:`EnvironmentBody.pose` is the one place its pose is known (fixed
now: a moving body changes that method only). Its URDF frames (links and fixed joints' child
frames) give target poses (``[task] target_frame = "BODY/FRAME"``,
:meth:`EnvironmentBody.frame_pose`).

Every arm link keeps the clearance from every body object; the pairs are named like the
robot's, ``(link, "BODY/LINK")`` (``"BODY"`` for a primitive). Two ways to measure them:

- :class:`EnvironmentProxy` for the search: the arm's capsules of the robot's proxy
  (:mod:`planner.collision.proxy`) moved by the base pose, against each object's signed
  distance function (a box or a cylinder exactly, a hull by its oriented bounding box, a
  sphere as a point): a lower bound of the true distance where the objects are apart, as the
  satellite's pairs are (:func:`planner.collision.distances.primitive_distances`);
- :class:`EnvironmentCheck` for the saved plan: coal through Pinocchio, the arm's objects on
  their joints and the bodies' objects on the universe joint.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from planner.collision.distances import primitive_distances, sdf, segment_distances
from planner.collision.geometry import (
    SATELLITE_JOINT,
    CollisionModel,
    convex_hulls,
    link_name,
)
from planner.collision.proxy import bounding_box
from planner.core.errors import ConfigError
from planner.core.lie import IDENTITY_WXYZ, quaternion_wxyz_to_rotation
from planner.model.robot import build_failure_reason, console_output, package_dirs

#: The keys of an ``[[environment]]`` table.
ENVIRONMENT_KEYS = ("name", "urdf", "box", "sphere", "cylinder", "position", "quaternion_wxyz")
#: Capsules whose cheap lower bound (sdf at the midpoint) is farther than this from a body
#: object keep that bound as their proxy distance, not the tangent bound [m].
NEAR = 0.3
#: The shape keys, of which a body has exactly one.
SHAPE_KEYS = ("urdf", "box", "sphere", "cylinder")


class EnvironmentBodyError(ConfigError):
    """An ``[[environment]]`` entry is invalid (its message names the entry and the key)."""


def _positive(where: str, value, size: int | None):
    values = np.atleast_1d(np.asarray(value, dtype=float)) if _numeric(value) else None
    if values is None or values.ndim != 1 or (size is not None and values.size != size) or (
            size is None and np.ndim(value) != 0):
        shape = "a number" if size is None else f"{size} numbers"
        raise EnvironmentBodyError(f"{where} must be {shape} > 0 [m], got {value!r}")
    if not np.all(np.isfinite(values) & (values > 0)):
        raise EnvironmentBodyError(f"{where} must be > 0 and finite [m], got {value!r}")
    return float(values[0]) if size is None else tuple(float(v) for v in values)


def _numeric(value) -> bool:
    """Numbers (not booleans or strings): one, or a list, tuple or array of them."""
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    items = value if isinstance(value, (list, tuple)) else [value]
    return all(isinstance(v, (int, float, np.floating)) and not isinstance(v, bool)
               for v in items)


@dataclass(frozen=True, eq=False)
class EnvironmentBody:
    """A rigid body fixed in the inertial frame.

    Attributes
    ----------
    name : str
        Unique name; pairs name its objects ``NAME`` (a primitive) or ``NAME/LINK`` (a URDF).
    position : ndarray (3,)
        Origin of the body frame in the inertial frame [m].
    quaternion_wxyz : ndarray (4,)
        Attitude of the body frame (body to inertial), unit quaternion, scalar first.
    box : tuple of 3 float or None
        Side lengths [m] of a box centred on the body frame.
    sphere : float or None
        Radius [m] of a sphere about the body origin.
    cylinder : tuple (radius, length) or None
        A cylinder along the body's z axis, centred on its origin [m].
    urdf : str or None
        URDF whose ``<collision>`` geometry is the body (absolute path); its root link is the
        body frame.
    """

    name: str
    position: np.ndarray = (0.0, 0.0, 0.0)
    quaternion_wxyz: np.ndarray = IDENTITY_WXYZ
    box: tuple | None = None
    sphere: float | None = None
    cylinder: tuple | None = None
    urdf: str | None = None

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        where = f"[[environment]] {self.name!r}"
        if not isinstance(self.name, str) or not self.name.strip() or "/" in self.name:
            raise EnvironmentBodyError(f"[[environment]] name must be a non-empty string "
                                       f"without '/', got {self.name!r}")
        given = [k for k in SHAPE_KEYS if getattr(self, k) is not None]
        if len(given) != 1:
            raise EnvironmentBodyError(
                f"{where}: give exactly one of {', '.join(SHAPE_KEYS)}"
                + (f" (it has {' and '.join(given)})" if given else " (it has none)"))
        position = np.asarray(self.position, dtype=float) if _numeric(self.position) else None
        if position is None or position.shape != (3,) or not np.all(np.isfinite(position)):
            raise EnvironmentBodyError(f"{where}: position must be 3 finite numbers [m], got "
                                       f"{self.position!r}")
        quat = (np.asarray(self.quaternion_wxyz, dtype=float)
                if _numeric(self.quaternion_wxyz) else None)
        if quat is None or quat.shape != (4,) or not np.all(np.isfinite(quat)):
            raise EnvironmentBodyError(f"{where}: quaternion_wxyz must be 4 finite numbers, got "
                                       f"{self.quaternion_wxyz!r}")
        if abs(np.linalg.norm(quat) - 1.0) > 1e-6:
            raise EnvironmentBodyError(f"{where}: quaternion_wxyz must be a unit quaternion "
                                       f"[w, x, y, z]; its norm is {np.linalg.norm(quat):.6g}")
        for value in (position, quat):
            value.flags.writeable = False
        set_("position", position)
        set_("quaternion_wxyz", quat)
        if self.box is not None:
            set_("box", _positive(f"{where}: box", self.box, 3))
        if self.sphere is not None:
            set_("sphere", _positive(f"{where}: sphere", self.sphere, None))
        if self.cylinder is not None:
            set_("cylinder", _positive(f"{where}: cylinder [radius, length]", self.cylinder, 2))
        if self.urdf is not None:
            if not isinstance(self.urdf, str):
                raise EnvironmentBodyError(f"{where}: urdf must be a path, got {self.urdf!r}")
            if not Path(self.urdf).is_file():
                raise EnvironmentBodyError(f"{where}: urdf {self.urdf} does not exist")
            self._model  # noqa: B018 - load now, so a bad URDF is an error of the config

    def __getstate__(self):  # the loaded geometry is rebuilt where it is needed
        return {k: v for k, v in self.__dict__.items() if k not in ("_model", "objects")}

    def __setstate__(self, state):
        self.__dict__.update(state)

    def pose(self, t: float = 0.0) -> pin.SE3:
        """Body frame to inertial frame at time ``t`` [s] (fixed bodies: the same at every t)."""
        return pin.SE3(quaternion_wxyz_to_rotation(self.quaternion_wxyz), self.position.copy())

    @functools.cached_property
    def _model(self) -> tuple:
        """``(model, geometry, data)`` of the URDF at its neutral configuration."""
        failure = None
        with console_output() as console:
            try:
                model = pin.buildModelFromUrdf(self.urdf)
                geometry = pin.buildGeomFromUrdf(model, self.urdf, pin.GeometryType.COLLISION,
                                                 package_dirs=package_dirs())
            except (RuntimeError, ValueError) as exc:
                failure = exc
        if failure is not None:
            raise EnvironmentBodyError(f"[[environment]] {self.name!r}: cannot load urdf "
                                       f"{self.urdf}: {build_failure_reason(console, failure)}")
        if geometry.ngeoms == 0:
            raise EnvironmentBodyError(f"[[environment]] {self.name!r}: urdf {self.urdf} has no "
                                       "<collision> element")
        convex_hulls(geometry, EnvironmentBodyError)
        data = model.createData()
        q = pin.neutral(model)
        pin.framesForwardKinematics(model, data, q)
        geometry_data = pin.GeometryData(geometry)
        pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
        return model, geometry, data, geometry_data

    @functools.cached_property
    def objects(self) -> tuple:
        """``(name, coal shape, placement in the body frame)`` of each collision object."""
        if self.urdf is None:
            if self.box is not None:
                shape = coal.Box(*self.box)
            elif self.sphere is not None:
                shape = coal.Sphere(self.sphere)
            else:
                shape = coal.Cylinder(*self.cylinder)
            return ((self.name, shape, pin.SE3.Identity()),)
        _, geometry, _, geometry_data = self._model
        return tuple((f"{self.name}/{link_name(obj)}", obj.geometry, geometry_data.oMg[i].copy())
                     for i, obj in enumerate(geometry.geometryObjects))

    def placed_objects(self, t: float = 0.0) -> list:
        """``(name, coal shape, placement in the inertial frame)`` of each object at ``t``."""
        pose = self.pose(t)
        return [(name, shape, pose * placement) for name, shape, placement in self.objects]

    @property
    def frame_names(self) -> tuple:
        """The URDF's frames (links, joints) a target can name; none for a primitive."""
        if self.urdf is None:
            return ()
        model = self._model[0]
        return tuple(f.name for f in model.frames if f.name != "universe")

    def frame_pose(self, frame: str, t: float = 0.0) -> pin.SE3:
        """The pose of URDF frame ``frame`` in the inertial frame at ``t``."""
        names = self.frame_names
        if frame not in names:
            raise EnvironmentBodyError(
                f"[[environment]] {self.name!r} has no frame {frame!r}"
                + (f"; its frames: {', '.join(names)}" if names else
                   " (a primitive has no frames: give it a urdf)"))
        model, _, data, _ = self._model
        return self.pose(t) * data.oMf[model.getFrameId(frame)]

    def as_dict(self) -> dict:
        """The body as JSON values, with its objects placed in the inertial frame."""
        out = {"name": self.name, "position": self.position.tolist(),
               "quaternion_wxyz": self.quaternion_wxyz.tolist()}
        for key in SHAPE_KEYS:
            value = getattr(self, key)
            if value is not None:
                out[key] = list(value) if isinstance(value, tuple) else value
        out["objects"] = [object_record(name, shape, placement)
                          for name, shape, placement in self.placed_objects()]
        return out


def object_record(name: str, shape, placement: pin.SE3) -> dict:
    """One placed object as JSON values: its shape's sizes (a hull: its points) and pose."""
    quat = pin.Quaternion(placement.rotation)
    record = {"name": name, "position": placement.translation.tolist(),
              "quaternion_wxyz": [quat.w, quat.x, quat.y, quat.z]}
    if isinstance(shape, coal.Box):
        record["box"] = (2 * np.asarray(shape.halfSide)).tolist()
    elif isinstance(shape, coal.Sphere):
        record["sphere"] = float(shape.radius)
    elif isinstance(shape, coal.Cylinder):
        record["cylinder"] = [float(shape.radius), float(2 * shape.halfLength)]
    elif isinstance(shape, coal.Capsule):
        record["capsule"] = [float(shape.radius), float(2 * shape.halfLength)]
    else:
        record["hull"] = np.asarray(shape.points(), dtype=float).tolist()
    return record


def environment_from_tables(tables, folder) -> tuple:
    """The bodies of a config's ``[[environment]]`` tables; a relative urdf is in ``folder``."""
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise EnvironmentBodyError("environment must be [[environment]] tables, one per body")
    bodies, seen = [], set()
    for k, table in enumerate(tables):
        label = table.get("name", f"#{k + 1}")
        unknown = [key for key in table if key not in ENVIRONMENT_KEYS]
        if unknown:
            raise EnvironmentBodyError(f"[[environment]] {label!r}: unknown key '{unknown[0]}'; "
                                       f"valid keys: {', '.join(ENVIRONMENT_KEYS)}")
        if "name" not in table:
            raise EnvironmentBodyError(f"[[environment]] {label}: give it a name")
        values = dict(table)
        if "urdf" in values and isinstance(values["urdf"], str):
            values["urdf"] = str((Path(folder) / values["urdf"]).resolve())
        body = EnvironmentBody(**values)
        if body.name in seen:
            raise EnvironmentBodyError(f"[[environment]] name {body.name!r} is given twice: "
                                       "names must be unique")
        seen.add(body.name)
        bodies.append(body)
    return tuple(bodies)


def frame_target(bodies, target_frame: str) -> pin.SE3:
    """The inertial pose of ``"BODY/FRAME"`` (``[task] target_frame``)."""
    body_name, slash, frame = str(target_frame).partition("/")
    if not slash or not frame:
        raise EnvironmentBodyError(f"[task] target_frame must be \"BODY/FRAME\", got "
                                   f"{target_frame!r}")
    for body in bodies:
        if body.name == body_name:
            return body.frame_pose(frame)
    names = ", ".join(b.name for b in bodies) or "none"
    raise EnvironmentBodyError(f"[task] target_frame {target_frame!r}: no [[environment]] body "
                               f"named {body_name!r} (bodies: {names})")


def _arm_objects(collision: CollisionModel) -> list:
    """Indices of the robot's objects that belong to the arm (not on the satellite body)."""
    return [g for g, obj in enumerate(collision.geometry.geometryObjects)
            if obj.parentJoint != SATELLITE_JOINT]


def placed_objects(bodies) -> list:
    """``(name, coal shape, inertial placement)`` of every object of ``bodies`` (at t = 0)."""
    return [placed for body in bodies for placed in body.placed_objects()]


def objects_from_records(records) -> list:
    """The placed objects of result.json's ``environment`` (:meth:`EnvironmentBody.as_dict`)."""
    out = []
    for body in records:
        for obj in body["objects"]:
            if "box" in obj:
                shape = coal.Box(*obj["box"])
            elif "sphere" in obj:
                shape = coal.Sphere(obj["sphere"])
            elif "cylinder" in obj:
                shape = coal.Cylinder(*obj["cylinder"])
            elif "capsule" in obj:
                shape = coal.Capsule(*obj["capsule"])
            else:
                points = np.asarray(obj["hull"], dtype=float)
                shape = coal.Convex.convexHull(points, False, "Qt")
            out.append((obj["name"], shape,
                        pin.SE3(quaternion_wxyz_to_rotation(np.asarray(obj["quaternion_wxyz"])),
                                np.asarray(obj["position"], dtype=float))))
    return out


def environment_pair_names(collision: CollisionModel, placed) -> tuple:
    """``(link, body object)`` of each environment pair, arm object major."""
    objects = collision.geometry.geometryObjects
    return tuple((link_name(objects[g]), name) for g in _arm_objects(collision)
                 for name, _, _ in placed)


@dataclass(frozen=True, eq=False)
class EnvironmentProxy:
    """The arm's capsules against the bodies' signed distance functions, batched.

    Attributes
    ----------
    capsules : ndarray (C,) of int
        The robot proxy's capsules on the arm, grouped by the object they cover.
    owners : ndarray (C,) of int
        The arm object (its rank among the arm's objects) of each capsule.
    radii : ndarray (C,)
    shapes : tuple
        ``(kind, shape, placement)`` per body object in the inertial frame; kind is ``"sdf"``
        (a box or cylinder; hulls as their bounding box) or ``"point"`` (a sphere, radius in
        ``shape``).
    pair_names : tuple of (str, str)
    """

    capsules: np.ndarray
    owners: np.ndarray
    radii: np.ndarray
    shapes: tuple
    pair_names: tuple

    @property
    def n_pairs(self) -> int:
        """Number of environment pairs (arm objects x body objects)."""
        return len(self.pair_names)

    def distances(self, ends: np.ndarray, rotation: np.ndarray, position: np.ndarray):
        """Proxy distances (N, K) from capsule ends (3, C_all, 2, N) in the base frame.

        ``rotation`` (N, 3, 3), ``position`` (N, 3): the base pose of each state.
        """
        local = ends[:, self.capsules]  # (3, C, 2, N)
        world = np.einsum("nij,jcen->icen", rotation, local) + position.T[:, None, None, :]
        n_objects = len(self.shapes)
        n_arm = int(self.owners.max()) + 1 if self.owners.size else 0
        out = np.empty((n_arm, n_objects, world.shape[-1]))
        starts = np.flatnonzero(np.r_[True, self.owners[1:] != self.owners[:-1]])
        for k, (kind, shape, placement) in enumerate(self.shapes):
            if kind == "point":
                centre = np.broadcast_to(placement.translation[:, None, None],
                                         world[:, :, 0].shape)
                gap = segment_distances(world[:, :, 0], world[:, :, 1], centre, centre) - shape
            else:
                rel = world - placement.translation[:, None, None, None]
                body = np.einsum("ij,i...->j...", placement.rotation, rel)
                # the sdf is 1-Lipschitz: at the segment's midpoint less its half length, a
                # lower bound; the tangent bound only where that one is near the clearance
                half = 0.5 * np.sqrt(((body[:, :, 1] - body[:, :, 0]) ** 2).sum(axis=0))
                gap = sdf(shape, 0.5 * (body[:, :, 0] + body[:, :, 1])) - half
                near = np.nonzero(gap - self.radii[:, None] < NEAR)
                if near[0].size:
                    gap[near] = primitive_distances(shape, body[:, near[0], 0, near[1]],
                                                    body[:, near[0], 1, near[1]])
            gap = gap - self.radii[:, None]
            out[:, k] = np.minimum.reduceat(gap, starts, axis=0)
        return out.reshape(n_arm * n_objects, -1).T


def build_environment_proxy(collision: CollisionModel, proxy, bodies) -> EnvironmentProxy:
    """The environment pairs of ``bodies`` for the robot's capsule ``proxy``."""
    arm = _arm_objects(collision)
    rank = {g: r for r, g in enumerate(arm)}
    caps = [c for c in np.argsort(proxy.owner, kind="stable") if proxy.owner[c] in rank]
    shapes, placed = [], placed_objects(bodies)
    for _, shape, placement in placed:
        if isinstance(shape, coal.Sphere):
            shapes.append(("point", float(shape.radius), placement))
        elif isinstance(shape, (coal.Box, coal.Cylinder)):
            shapes.append(("sdf", shape, placement))
        else:
            box, frame = bounding_box(shape)
            shapes.append(("sdf", box, placement * frame))
    return EnvironmentProxy(capsules=np.asarray(caps, dtype=int),
                            owners=np.asarray([rank[proxy.owner[c]] for c in caps], dtype=int),
                            radii=np.asarray(proxy.radii[caps], dtype=float),
                            shapes=tuple(shapes),
                            pair_names=environment_pair_names(collision, placed))


@dataclass(frozen=True, eq=False)
class EnvironmentCheck:
    """The exact (coal) distances of the environment pairs at states of the whole system.

    Attributes
    ----------
    robot : FreeFlyingRobot
    geometry : pinocchio.GeometryModel
        The arm's objects on their joints and the bodies' objects on the universe joint, with
        one collision pair per environment pair.
    pair_names : tuple of (str, str)
    """

    robot: object
    geometry: pin.GeometryModel
    pair_names: tuple

    def distances(self, theta, base_position, base_quaternion_wxyz) -> np.ndarray:
        """Signed distances (N, K) [m] at joint states (N, n) and base poses (N, 3), (N, 4)."""
        model = self.robot.model
        data, geometry_data = model.createData(), pin.GeometryData(self.geometry)
        theta = np.atleast_2d(theta)
        out = np.empty((theta.shape[0], len(self.pair_names)))
        for row, (joints, p, quat) in enumerate(zip(theta, base_position, base_quaternion_wxyz)):
            q = self.robot.configuration(p, quat, joints)
            pin.computeDistances(model, data, self.geometry, geometry_data, q)
            out[row] = [result.min_distance for result in geometry_data.distanceResults]
        return out

    def closest_pair(self, joints, base_position, base_quaternion_wxyz):
        """``(distance [m], (link, object), points (2, 3))`` of the closest pair at one state."""
        model = self.robot.model
        data, geometry_data = model.createData(), pin.GeometryData(self.geometry)
        q = self.robot.configuration(base_position, base_quaternion_wxyz, joints)
        pin.computeDistances(model, data, self.geometry, geometry_data, q)
        results = geometry_data.distanceResults
        k = int(np.argmin([r.min_distance for r in results]))
        points = np.array([results[k].getNearestPoint1(), results[k].getNearestPoint2()])
        return float(results[k].min_distance), self.pair_names[k], points


def build_environment_check(collision: CollisionModel, bodies=(), placed=None):
    """The coal model of the environment pairs (arm objects x body objects).

    The objects of ``bodies``, or ``placed`` ones (``(name, shape, placement)``, e.g.
    :func:`objects_from_records`).
    """
    placed = placed_objects(bodies) if placed is None else list(placed)
    geometry = pin.GeometryModel()
    arm = []
    for g in _arm_objects(collision):
        arm.append(geometry.addGeometryObject(collision.geometry.geometryObjects[g]))
    indices = []
    for name, shape, placement in placed:
        obj = pin.GeometryObject(f"{name}_0", 0, 0, placement, shape)
        indices.append(geometry.addGeometryObject(obj))
    for a in arm:
        for b in indices:
            geometry.addCollisionPair(pin.CollisionPair(a, b))
    return EnvironmentCheck(robot=collision.robot, geometry=geometry,
                            pair_names=environment_pair_names(collision, placed))
