"""A cheap, conservative, batched stand-in for the collision check: capsules on every link.

As cuRobo covers links with spheres, each collision object is covered here by one to three
capsules fixed to its joint (a capsule fits the paper's cylinder links and the arms' elongated
links far better than a row of spheres, and needs far fewer pair distances); the satellite's own
primitive (a cylinder or box on the free-flyer joint) keeps its exact signed distance function,
and a mesh fixed on the satellite (an arm's base link) is replaced by its oriented bounding box.
The proxy distance of a pair is the smallest of

- ``|segment_a - segment_b| - r_a - r_b`` over the capsules of the two objects, or
- ``min_u sdf(c(u)) - r`` along the capsules of the other object, for the satellite primitive
  (the signed distance of a convex set is convex, so tangent lines along the segment bound
  it from below: :func:`planner.collision.distances.primitive_distances`).

Covering: an object (a convex polytope: a mesh hull, a box, or a cylinder replaced by the prism
of a circumscribed polygon) is cut into slabs along its principal axis; the part in each slab is
the convex hull of the vertices in the slab and of the points where edges cross the slab's
planes, and the capsule (convex) around those points contains it. So the proxy distance is <= the
true one whenever the true one is >= 0, and <= 0 when the objects intersect
(``tests/test_collision.py`` checks both against coal on random states).

Link placements for a whole batch come from the robot's one forward-kinematics kernel
(:func:`planner.model.kinematics_kernel.joint_placements`, on the model's
:class:`planner.model.chain.Chain`).
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin
import scipy.spatial

from planner.collision.distances import primitive_distances, segment_distances
from planner.collision.geometry import SATELLITE_JOINT, CollisionModel, CollisionModelError
from planner.collision.proxy_kernel import (
    ProxyArrays,
    proxy_arrays,
    proxy_distances,
    proxy_shortfall,
)
from planner.model.chain import Chain, chain_arrays, unsupported_joint
from planner.model.kinematics_kernel import joint_placements

#: Sides of the polygon circumscribing a cylinder's circle.
_POLYGON_SIDES = 24


def _polytope(shape) -> np.ndarray:
    """Vertices of a convex polytope that contains ``shape`` (its local frame)."""
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), dtype=float)
    if isinstance(shape, coal.Box):
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * np.asarray(shape.halfSide)
    if isinstance(shape, (coal.Cylinder, coal.Capsule)):
        angle = np.arange(_POLYGON_SIDES) * 2 * np.pi / _POLYGON_SIDES
        radius = shape.radius / np.cos(np.pi / _POLYGON_SIDES)
        half = shape.halfLength + (shape.radius if isinstance(shape, coal.Capsule) else 0.0)
        ring = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
        return np.concatenate([np.column_stack([ring, np.full(len(ring), z)])
                               for z in (-half, half)])
    raise CollisionModelError(f"collision shape {type(shape).__name__} is not supported by "
                              "the proxy (use a mesh, box, cylinder, capsule or sphere)")


def _point_segment_distance(points, a, b) -> np.ndarray:
    d = b - a
    u = np.clip((points - a) @ d / max(d @ d, 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - (a + u[:, None] * d), axis=1)


def _slab_pieces(vertices: np.ndarray, slabs: int):
    """Principal axis, line centre and the points spanning each slab's piece of the hull."""
    hull = scipy.spatial.ConvexHull(vertices)
    points = vertices[hull.vertices]
    edges = np.unique(np.sort(np.concatenate([hull.simplices[:, [0, 1]],
                                              hull.simplices[:, [1, 2]],
                                              hull.simplices[:, [0, 2]]]), axis=1), axis=0)
    frame = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2]
    local = points @ frame.T
    centre = 0.5 * (local.min(axis=0) + local.max(axis=0))
    axis = frame[0]
    levels = np.linspace(local[:, 0].min(), local[:, 0].max(), slabs + 1)
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    pa, pb = a @ axis, b @ axis
    pieces = []
    for lo, hi in zip(levels[:-1], levels[1:]):
        chosen = [points[(local[:, 0] >= lo) & (local[:, 0] <= hi)]]
        for level in (lo, hi):
            crossing = (np.minimum(pa, pb) <= level) & (np.maximum(pa, pb) >= level) & (pa != pb)
            u = (level - pa[crossing]) / (pb[crossing] - pa[crossing])
            chosen.append(a[crossing] + u[:, None] * (b[crossing] - a[crossing]))
        pieces.append((lo, hi, np.concatenate(chosen)))
    return frame, centre, pieces


def cover_with_capsules(vertices: np.ndarray, slabs: int):
    """Capsules (ends (k, 2, 3), radii (k,)) whose union contains the hull of ``vertices``.

    One capsule per slab, parallel to the principal axis, centred on the slab's piece, its
    ends set in from the slab's planes by whichever of nine insets gives the smallest volume
    (a longer segment means a thinner capsule, a shorter one less overhang at the ends).
    """
    frame, _, pieces = _slab_pieces(vertices, slabs)
    ends, radii = [], []
    for lo, hi, chosen in pieces:
        local = chosen @ frame.T
        centre = 0.5 * (local[:, 1:].min(axis=0) + local[:, 1:].max(axis=0))
        perpendicular = np.linalg.norm(local[:, 1:] - centre, axis=1).max()
        best = None
        for inset in np.linspace(0.0, min(perpendicular, 0.5 * (hi - lo)), 9):
            a = frame.T @ np.r_[lo + inset, centre]
            b = frame.T @ np.r_[hi - inset, centre]
            radius = _point_segment_distance(chosen, a, b).max()
            volume = _volume(np.array([[a, b]]), np.array([radius]))
            if best is None or volume < best[3]:
                best = (a, b, radius, volume)
        ends.append(best[:2])
        radii.append(best[2] * (1 + 1e-9) + 1e-12)
    return np.array(ends), np.array(radii)


def _volume(ends: np.ndarray, radii: np.ndarray) -> float:
    """Sum of the capsules' volumes: how much the cover adds to the object, roughly."""
    length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    return float(np.sum(np.pi * radii ** 2 * length + 4.0 / 3.0 * np.pi * radii ** 3))


@dataclass(frozen=True, eq=False)
class CapsuleProxy:
    """Capsules fixed to the joints and the satellite's primitive; batched pair distances.

    Build it with :func:`build_proxy`; pair ``k`` is pair ``k`` of the collision model.

    Attributes
    ----------
    model : pinocchio.Model
    ends : ndarray (C, 2, 3)
        Segment ends of each capsule in its joint frame [m].
    radii : ndarray (C,)
        Capsule radii [m].
    joint : ndarray (C,) of int
        The joint each capsule is fixed to.
    owner : ndarray (C,) of int
        The geometry object each capsule covers.
    capsule_pairs : tuple of ndarray
        ``(pair, a, b)``: for every capsule couple, its pair index and the two capsules,
        sorted by pair.
    primitive_pairs : tuple
        ``(shape, placement, pair, capsules)`` per satellite primitive: the capsules checked
        against it and the pair index of each, sorted by pair.
    n_pairs : int
    """

    model: pin.Model
    ends: np.ndarray
    radii: np.ndarray
    joint: np.ndarray
    owner: np.ndarray
    capsule_pairs: tuple
    primitive_pairs: tuple
    n_pairs: int

    def capsule_ends(self, theta: np.ndarray) -> np.ndarray:
        """Segment ends (3, C, 2, B) in the satellite frame at states theta (B, n)."""
        rot, pos = joint_placements(self.chain, theta)
        batch = theta.shape[0]
        out = np.empty((3, self.radii.size, 2, batch))
        for j in np.unique(self.joint):
            caps = np.flatnonzero(self.joint == j)
            local = self.ends[caps].reshape(-1, 3).T  # (3, 2c)
            world = (rot[:, j].reshape(-1, 3) @ local).reshape(batch, 3, -1)
            world += pos[:, j, :, None]
            out[:, caps] = world.transpose(1, 2, 0).reshape(3, caps.size, 2, batch)
        return out

    @property
    def chain(self) -> Chain:
        """The model's :class:`~planner.model.chain.Chain` (as of :attr:`arrays`)."""
        return self.arrays.chain

    @property
    def arrays(self) -> ProxyArrays:
        """The proxy flattened for :mod:`planner.collision.proxy_kernel` (redone on a change).

        :meth:`numpy_distances` reads the same chain; the model is compared with a copy of it
        at each call.
        """
        held = self.__dict__.get("_arrays")
        if held is None or held[0] != self.model:
            chain = chain_arrays(self.model)
            if chain is None:
                raise CollisionModelError(f"{unsupported_joint(self.model)} is not supported by "
                                          "the collision proxy")
            held = self.__dict__["_arrays"] = (pin.Model(self.model), proxy_arrays(self, chain))
        return held[1]

    def distances(self, theta) -> np.ndarray:
        """Proxy distance of every pair at joint states theta (..., n): shape (..., K) [m].

        Compiled (:func:`planner.collision.proxy_kernel.proxy_distances`); equal to
        :func:`reference_distances` to rounding.
        """
        theta = np.asarray(theta, dtype=float)
        flat = theta.reshape(-1, theta.shape[-1])
        return proxy_distances(self.arrays, flat).reshape(theta.shape[:-1] + (self.n_pairs,))

    def shortfall(self, theta, thresholds) -> np.ndarray:
        """Per path and pair, the peak of ``max(thresholds - d, 0)``: theta (P, T, n) -> (P, K).

        Compiled (:func:`planner.collision.proxy_kernel.proxy_shortfall`); equal to
        :func:`reference_shortfall` to rounding.
        """
        return proxy_shortfall(self.arrays, np.asarray(theta, dtype=float),
                               np.asarray(thresholds, dtype=float))

    def numpy_distances(self, theta, chunk: int = 1024) -> np.ndarray:
        """:meth:`distances` in vectorized numpy: the batched statement of the same formulas."""
        theta = np.asarray(theta, dtype=float)
        flat = theta.reshape(-1, theta.shape[-1])
        out = np.empty((self.n_pairs, flat.shape[0]))
        for start in range(0, flat.shape[0], chunk):
            self._distances(flat[start:start + chunk], out[:, start:start + chunk])
        return out.T.reshape(theta.shape[:-1] + (self.n_pairs,))

    def _distances(self, theta: np.ndarray, out: np.ndarray) -> None:
        ends = self.capsule_ends(theta)
        pair, a, b = self.capsule_pairs
        if pair.size:
            gap = segment_distances(ends[:, a, 0], ends[:, a, 1], ends[:, b, 0], ends[:, b, 1])
            gap -= (self.radii[a] + self.radii[b])[:, None]
            starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])
            out[pair[starts]] = np.minimum.reduceat(gap, starts, axis=0)
        for shape, placement, pair, caps in self.primitive_pairs:
            world = ends[:, caps] - placement.translation[:, None, None, None]
            local = np.einsum("ij,i...->j...", placement.rotation, world)  # (3, c, 2, B)
            gap = (primitive_distances(shape, local[:, :, 0], local[:, :, 1])
                   - self.radii[caps][:, None])
            starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]])
            out[pair[starts]] = np.minimum.reduceat(gap, starts, axis=0)


def reference_distances(proxy: CapsuleProxy, theta) -> np.ndarray:
    """:meth:`CapsuleProxy.distances` in vectorized numpy: the reference twin of its kernel.

    :meth:`CapsuleProxy.numpy_distances`, the batched statement of the same formulas
    (:func:`joint_placements`, then :mod:`planner.collision.distances` on every pair).
    """
    return proxy.numpy_distances(theta)


def reference_shortfall(proxy: CapsuleProxy, theta, thresholds) -> np.ndarray:
    """:meth:`CapsuleProxy.shortfall` in numpy: the peak of ``max(thresholds - d, 0)`` (P, K)."""
    theta = np.asarray(theta, dtype=float)
    if theta.shape[1] == 0:
        return np.zeros((theta.shape[0], proxy.n_pairs))
    gap = np.asarray(thresholds, dtype=float) - reference_distances(proxy, theta)
    return np.maximum(gap, 0.0).max(axis=1)


def _is_primitive(obj) -> bool:
    """Objects on the satellite body keep a signed distance function instead of capsules."""
    return obj.parentJoint == SATELLITE_JOINT and isinstance(
        obj.geometry, (coal.Box, coal.Cylinder, coal.ConvexBase))


def _primitive(obj):
    """Return ``(shape, placement)`` of a satellite-body object for its sdf.

    A box or cylinder as it is; a hull by its oriented bounding box, which contains it (so its
    sdf is a lower bound of the hull's).
    """
    if not isinstance(obj.geometry, coal.ConvexBase):
        return obj.geometry, obj.placement
    box, frame = bounding_box(obj.geometry)
    return box, obj.placement * frame


def bounding_box(shape) -> tuple:
    """An oriented box containing a hull (or a capsule) and its frame in the shape's frame.

    A hull's box is along the principal axes of its points; its sdf is a lower bound of the
    hull's.
    """
    if isinstance(shape, coal.Capsule):
        r, h = shape.radius, shape.halfLength
        return coal.Box(2 * r, 2 * r, 2 * (h + r)), pin.SE3.Identity()
    points = np.asarray(shape.points(), dtype=float)
    axes = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2]
    axes[2] = np.cross(axes[0], axes[1])  # right-handed
    local = points @ axes.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    return coal.Box(*(hi - lo + 1e-9)), pin.SE3(axes.T, axes.T @ (0.5 * (lo + hi)))


def _cover(obj, max_capsules: int):
    """Capsules in the joint frame covering geometry object ``obj``."""
    placement = obj.placement
    if isinstance(obj.geometry, coal.Sphere):
        centre = placement.translation
        return np.array([[centre, centre]]), np.array([obj.geometry.radius])
    vertices = _polytope(obj.geometry) @ placement.rotation.T + placement.translation
    best = None
    for count in range(1, max_capsules + 1):  # more capsules only if 10 % less volume
        ends, radii = cover_with_capsules(vertices, count)
        if best is None or _volume(ends, radii) < 0.9 * _volume(*best):
            best = (ends, radii)
    return best


def build_proxy(collision: CollisionModel, max_capsules: int = 3) -> CapsuleProxy:
    """Cover every collision object of ``collision`` with capsules (see the module docstring).

    Parameters
    ----------
    collision : CollisionModel
    max_capsules : int
        Most capsules per object; one more is used only where it cuts the summed capsule
        volume by 10 %.
    """
    objects = collision.geometry.geometryObjects
    ends, radii, joint, owner, first = [], [], [], [], {}
    for g, obj in enumerate(objects):
        if _is_primitive(obj):
            continue
        e, r = _cover(obj, max_capsules)
        first[g] = np.arange(len(radii), len(radii) + len(r))
        ends.extend(e)
        radii.extend(r)
        joint.extend([obj.parentJoint] * len(r))
        owner.extend([g] * len(r))
    pair_index, a_index, b_index, primitive = [], [], [], {}
    for k, (i, j) in enumerate(collision.pairs):
        if _is_primitive(objects[i]) or _is_primitive(objects[j]):
            shape, other = (i, j) if _is_primitive(objects[i]) else (j, i)
            primitive.setdefault(shape, []).extend((k, c) for c in first[other])
            continue
        a, b = np.meshgrid(first[i], first[j], indexing="ij")
        pair_index.extend([k] * a.size)
        a_index.extend(a.ravel())
        b_index.extend(b.ravel())
    arrays = [np.asarray(v, dtype=int) for v in (pair_index, a_index, b_index)]
    return CapsuleProxy(model=collision.robot.model, ends=np.asarray(ends, dtype=float),
                        radii=np.asarray(radii, dtype=float), joint=np.asarray(joint, int),
                        owner=np.asarray(owner, int), capsule_pairs=tuple(arrays),
                        primitive_pairs=tuple(
                            (*_primitive(objects[g]), np.array([k for k, _ in couples]),
                             np.array([c for _, c in couples]))
                            for g, couples in primitive.items()),
                        n_pairs=len(collision.pairs))
