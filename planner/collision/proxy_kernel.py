"""The capsule proxy's distances as one compiled loop per joint state (numba).

:class:`planner.collision.proxy.CapsuleProxy` states the proxy in vectorized numpy: forward
kinematics of the whole batch, then every capsule pair, then every capsule against the
satellite's primitive, each a pass over arrays of the batch: ~100 numpy calls and as many
temporaries per batch. This module computes the same numbers state by state in one
``numba.njit`` loop (:func:`proxy_distances`), with the same formulas in the same order of
operations, so it agrees with the numpy version to rounding (``tests/test_proxy_kernel.py``),
and :func:`proxy_shortfall` reduces them to the clearance term's per-pair shortfall without
finishing a check whose cheap lower bound already keeps the threshold (exact skips: two capsules
are at least as far apart as their bounding spheres, and a capsule's tangent bound against the
satellite is at least that of its segment's two end tangents).
``python -m bench.collision`` measures both against the numpy version.

The proxy's geometry is flattened into :class:`ProxyArrays` once per proxy; its kinematic chain
is the robot's :class:`planner.model.chain.Chain`.

Reference twins (the convention of :mod:`planner.core.compiled`):

- :meth:`planner.collision.proxy.CapsuleProxy.distances` runs :func:`proxy_distances`; twin
  :func:`planner.collision.proxy.reference_distances`; ``tests/test_proxy_kernel.py``.
- :meth:`planner.collision.proxy.CapsuleProxy.shortfall` runs :func:`proxy_shortfall`; twin
  :func:`planner.collision.proxy.reference_shortfall`; ``tests/test_proxy_kernel.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numba
import numpy as np

from planner.collision.distance_kernels import (
    BOX,
    CYLINDER,
    apart,
    primitive_distance,
    segment_distance,
)
from planner.core.compiled import CACHE, kernel_array
from planner.model.chain import Chain
from planner.model.kinematics_kernel import BLOCK, block_placements


@dataclass(frozen=True, eq=False)
class ProxyArrays:
    """A :class:`~planner.collision.proxy.CapsuleProxy` as flat arrays for the compiled loop.

    The arm's ``chain`` (:class:`planner.model.chain.Chain`); capsules: ``capsule_joint``,
    ``capsule_ends`` (C, 2, 3), ``radii``, ``reach``
    (radius of the sphere about the segment's midpoint that holds the capsule); capsule pairs
    ``(pair, a, b)``; primitive checks ``(kind, size, rotation, translation, reach)`` per
    primitive (reach: the radius of its circumscribed sphere about its centre, the placement's
    origin) and ``(primitive, pair, capsule)`` per capsule checked against one.
    """

    chain: Chain
    capsule_joint: np.ndarray
    capsule_ends: np.ndarray
    radii: np.ndarray
    reach: np.ndarray
    capsule_pairs: np.ndarray
    primitive_kind: np.ndarray
    primitive_size: np.ndarray
    primitive_rotation: np.ndarray
    primitive_translation: np.ndarray
    primitive_reach: np.ndarray
    primitive_checks: np.ndarray
    n_pairs: int

    def arguments(self) -> tuple:
        """The arrays in the order the compiled functions take them."""
        chain = self.chain
        return (chain.parents, chain.q_index, chain.prismatic, chain.aligned,
                chain.fixed_rotation, chain.fixed_translation, chain.axes, self.reach,
                self.primitive_reach, self.capsule_joint, self.capsule_ends, self.radii,
                self.capsule_pairs, self.primitive_kind, self.primitive_size,
                self.primitive_rotation, self.primitive_translation, self.primitive_checks)


def proxy_arrays(proxy, chain: Chain) -> ProxyArrays:
    """Flatten ``proxy`` (a CapsuleProxy) on its model's ``chain``."""
    kinds, sizes, rotations, translations, checks, reaches = [], [], [], [], [], []
    for g, (shape, placement, pairs, caps) in enumerate(proxy.primitive_pairs):
        if isinstance(shape, coal.Box):
            kinds.append(BOX)
            sizes.append(np.asarray(shape.halfSide, dtype=float))
            reaches.append(float(np.linalg.norm(sizes[-1])))
        else:
            kinds.append(CYLINDER)
            sizes.append(np.array([shape.radius, shape.halfLength, 0.0]))
            reaches.append(float(np.hypot(shape.radius, shape.halfLength)))
        rotations.append(placement.rotation)
        translations.append(placement.translation)
        checks.extend((g, k, c) for k, c in zip(pairs, caps))
    pair, a, b = proxy.capsule_pairs
    return ProxyArrays(
        chain=chain, capsule_joint=np.asarray(proxy.joint, np.int64),
        capsule_ends=np.ascontiguousarray(proxy.ends, dtype=float),
        radii=np.asarray(proxy.radii, dtype=float),
        reach=(0.5 * np.linalg.norm(proxy.ends[:, 1] - proxy.ends[:, 0], axis=1) + proxy.radii)
        * (1 + 1e-12) + 1e-12,
        capsule_pairs=np.array([pair, a, b], dtype=np.int64).reshape(3, -1),
        primitive_kind=np.array(kinds, dtype=np.int64),
        primitive_size=np.array(sizes, dtype=float).reshape(-1, 3),
        primitive_rotation=np.array(rotations, dtype=float).reshape(-1, 3, 3),
        primitive_translation=np.array(translations, dtype=float).reshape(-1, 3),
        primitive_reach=np.array(reaches, dtype=float) * (1 + 1e-12) + 1e-12,
        primitive_checks=np.array(checks, dtype=np.int64).reshape(-1, 3),
        n_pairs=int(proxy.n_pairs))


def _workspace(arrays: ProxyArrays) -> tuple:
    """Scratch arrays of :func:`_distances` for one call.

    The placements of a block of states, the capsules' midpoints (and their ends, placed when a
    check needs them) and the midpoints in the joint frames.
    """
    joints, caps, block = arrays.chain.n_joints, arrays.radii.size, BLOCK
    rot = np.zeros((joints, 3, 3, block))  # states innermost: the block's loops vectorize
    rot[:2] = np.eye(3)[None, :, :, None]  # the universe and the satellite: identity
    local_mids = np.ascontiguousarray(arrays.capsule_ends.mean(axis=1))
    return (rot, np.zeros((joints, 3, block)), np.empty((3, 3, block)), np.empty(block),
            np.empty(block), np.empty((caps, 3, block)), np.empty((caps, 2, 3)),
            np.empty((caps, 3)), np.zeros(caps, dtype=np.bool_), local_mids)


def proxy_distances(arrays: ProxyArrays, theta: np.ndarray) -> np.ndarray:
    """Proxy distance of every pair at joint states theta (B, n): shape (B, K) [m]."""
    theta = kernel_array(theta)
    out = np.empty((theta.shape[0], arrays.n_pairs))
    _distances(theta, *arrays.arguments(), np.full(arrays.n_pairs, np.inf), _workspace(arrays),
               out)
    return out


def proxy_shortfall(arrays: ProxyArrays, theta: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """``max(thresholds - d, 0)`` (P, K) of the proxy distances d over the T states of each path.

    ``theta`` (P, T, n); ``thresholds`` (K,) [m]. Capsule pairs whose bounding spheres keep the
    threshold are not computed (their shortfall is 0 either way).
    """
    theta = kernel_array(theta)
    n_paths, n_times, n = theta.shape
    if n_paths * n_times == 0:
        return np.zeros((n_paths, arrays.n_pairs))
    distances = np.empty((n_paths * n_times, arrays.n_pairs))
    _distances(theta.reshape(-1, n), *arrays.arguments(),
               kernel_array(thresholds), _workspace(arrays), distances)
    shortfall = np.maximum(thresholds - distances.reshape(n_paths, n_times, -1), 0.0)
    return shortfall.max(axis=1)


@numba.njit(cache=CACHE)
def _distances(theta, parents, q_index, prismatic, aligned, fixed_rotation, fixed_translation,
               axes, reach, primitive_reach,
               capsule_joint, capsule_ends, radii, capsule_pairs, primitive_kind,
               primitive_size, primitive_rotation, primitive_translation, primitive_checks,
               skip_at, work, out):  # pragma: no cover - compiled
    """Fill ``out`` (B, K); ``work``: the scratch arrays of :func:`_workspace`.

    A check whose cheap lower bound (bounding spheres; the segment's end tangents) is at least
    ``skip_at[k]`` gets that bound instead of its distance (inf: every distance computed).
    """
    rot, pos, scratch, sines, cosines, mids, ends, mid, placed, local_mids = work
    block = sines.size
    n_caps = radii.size
    for first in range(0, theta.shape[0], block):
        count = min(block, theta.shape[0] - first)
        block_placements(theta, first, count, parents, q_index, prismatic, aligned,
                            fixed_rotation, fixed_translation, axes, rot, pos, scratch, sines,
                            cosines)
        _midpoints(rot, pos, capsule_joint, local_mids, count, mids)
        for s in range(count):
            for c in range(n_caps):
                for i in range(3):
                    mid[c, i] = mids[c, i, s]
                placed[c] = False
            row = out[first + s]
            finite = True
            for column in range(theta.shape[1]):
                finite = finite and np.isfinite(theta[first + s, column])
            if not finite:
                row[:] = np.nan  # as the numpy statement says: no distance
                continue
            row[:] = np.inf
            for m in range(capsule_pairs.shape[1]):
                k, a, b = capsule_pairs[0, m], capsule_pairs[1, m], capsule_pairs[2, m]
                if apart(mid, a, mid, b, skip_at[k] + reach[a] + reach[b]):
                    gap = skip_at[k]  # the bounding spheres keep the threshold
                else:
                    for c in (a, b):
                        if not placed[c]:
                            _place(rot, pos, capsule_joint[c], s, capsule_ends[c], ends[c])
                            placed[c] = True
                    gap = segment_distance(ends[a, 0], ends[a, 1], ends[b, 0], ends[b, 1]) \
                        - (radii[a] + radii[b])
                if gap < row[k]:
                    row[k] = gap
            for m in range(primitive_checks.shape[0]):
                g, k, c = primitive_checks[m, 0], primitive_checks[m, 1], primitive_checks[m, 2]
                if apart(mid, c, primitive_translation, g,
                          skip_at[k] + reach[c] + primitive_reach[g]):
                    gap = skip_at[k]  # the capsule's sphere keeps it from the primitive's
                else:
                    if not placed[c]:
                        _place(rot, pos, capsule_joint[c], s, capsule_ends[c], ends[c])
                        placed[c] = True
                    gap = primitive_distance(primitive_kind, primitive_size,
                                             primitive_rotation, primitive_translation, g,
                                             ends, c, skip_at[k] + radii[c]) - radii[c]
                if gap < row[k]:
                    row[k] = gap


@numba.njit(cache=CACHE)
def _midpoints(rot, pos, capsule_joint, local_mids, count, mids):  # pragma: no cover
    """The capsules' midpoints at the block's states (segment ends: when a check needs them)."""
    for c in range(local_mids.shape[0]):
        j = capsule_joint[c]
        m0, m1, m2 = local_mids[c, 0], local_mids[c, 1], local_mids[c, 2]
        for i in range(3):
            for s in range(count):
                mids[c, i, s] = (rot[j, i, 0, s] * m0 + rot[j, i, 1, s] * m1
                                 + rot[j, i, 2, s] * m2) + pos[j, i, s]


@numba.njit(cache=CACHE)
def _place(rot, pos, j, s, local, out):  # pragma: no cover - compiled
    """Both ends of a capsule of joint j at state s of the block: ``rot @ local + pos``."""
    for e in range(2):
        for i in range(3):
            out[e, i] = (rot[j, i, 0, s] * local[e, 0] + rot[j, i, 1, s] * local[e, 1]
                         + rot[j, i, 2, s] * local[e, 2]) + pos[j, i, s]
