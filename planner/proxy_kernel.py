"""The capsule proxy's distances as one compiled loop per joint state (numba).

:class:`planner.proxy.CapsuleProxy` states the proxy in vectorized numpy: forward kinematics of
the whole batch, then every capsule pair, then every capsule against the satellite's primitive,
each a pass over arrays of the batch. That is ~100 numpy calls and as many temporaries per
batch, about 3.5 us per joint state on the paper's arm (15 pairs). This module computes the same
numbers state by state in one ``numba.njit`` loop (:func:`proxy_distances`), with the same
formulas in the same order of operations, so it agrees with the numpy version to rounding
(``tests/test_proxy_kernel.py``), and :func:`proxy_shortfall` reduces them to the clearance
term's per-pair shortfall without finishing a check whose cheap lower bound already keeps the
threshold (exact skips: two capsules are at least as far apart as their bounding spheres, and a
capsule's tangent bound against the satellite is at least that of its segment's two end
tangents).
``python -m bench.collision`` measures both against the numpy version.

The proxy's geometry is flattened into :class:`ProxyArrays` once per proxy.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numba
import numpy as np

from .compiled import CACHE, kernel_array

#: Pieces of each capsule's segment in the tangent bound against a primitive
#: (:func:`planner.distances.primitive_distances`' default).
PRIMITIVE_PIECES = 4
_BOX, _CYLINDER = 0, 1
#: Joint states whose forward kinematics run together (one trajectory's samples).
_BLOCK = 32


@dataclass(frozen=True, eq=False)
class ProxyArrays:
    """A :class:`~planner.proxy.CapsuleProxy` as flat arrays for the compiled loop.

    Joints ``2 .. J - 1`` (the arm): ``parents``, ``q_index`` (column of the joint state),
    ``prismatic`` (0 or 1), ``aligned`` (a in 0-2 for an axis +-e_a, else -1),
    ``fixed_rotation``/``fixed_translation`` (joint placement),
    ``axes``; capsules: ``capsule_joint``, ``capsule_ends`` (C, 2, 3), ``radii``, ``reach``
    (radius of the sphere about the segment's midpoint that holds the capsule); capsule pairs
    ``(pair, a, b)``; primitive checks ``(kind, size, rotation, translation, reach)`` per
    primitive (reach: the radius of its circumscribed sphere about its centre, the placement's
    origin) and ``(primitive, pair, capsule)`` per capsule checked against one.
    """

    n_joints: int
    parents: np.ndarray
    q_index: np.ndarray
    prismatic: np.ndarray
    aligned: np.ndarray
    fixed_rotation: np.ndarray
    fixed_translation: np.ndarray
    axes: np.ndarray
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
        return (self.parents, self.q_index, self.prismatic, self.aligned, self.fixed_rotation,
                self.fixed_translation, self.axes, self.reach, self.primitive_reach,
                self.capsule_joint, self.capsule_ends,
                self.radii, self.capsule_pairs, self.primitive_kind, self.primitive_size,
                self.primitive_rotation, self.primitive_translation, self.primitive_checks)


def proxy_arrays(proxy, joint_axis) -> ProxyArrays:
    """Flatten ``proxy`` (a CapsuleProxy); ``joint_axis(joint) -> (kind, axis)``."""
    model = proxy.model
    joints = range(model.njoints)
    axes = np.zeros((model.njoints, 3))
    prismatic = np.zeros(model.njoints, dtype=np.int64)
    q_index = np.zeros(model.njoints, dtype=np.int64)
    for j in range(2, model.njoints):
        kind, axes[j] = joint_axis(model.joints[j])
        prismatic[j] = kind == "P"
        q_index[j] = model.joints[j].idx_q - 7
    aligned = np.array([int(np.argmax(np.abs(a))) if np.count_nonzero(a) == 1 else -1
                        for a in axes], dtype=np.int64)
    kinds, sizes, rotations, translations, checks, reaches = [], [], [], [], [], []
    for g, (shape, placement, pairs, caps) in enumerate(proxy.primitive_pairs):
        if isinstance(shape, coal.Box):
            kinds.append(_BOX)
            sizes.append(np.asarray(shape.halfSide, dtype=float))
            reaches.append(float(np.linalg.norm(sizes[-1])))
        else:
            kinds.append(_CYLINDER)
            sizes.append(np.array([shape.radius, shape.halfLength, 0.0]))
            reaches.append(float(np.hypot(shape.radius, shape.halfLength)))
        rotations.append(placement.rotation)
        translations.append(placement.translation)
        checks.extend((g, k, c) for k, c in zip(pairs, caps))
    pair, a, b = proxy.capsule_pairs
    return ProxyArrays(
        n_joints=model.njoints, parents=np.array([model.parents[j] for j in joints], np.int64),
        q_index=q_index, prismatic=prismatic, aligned=aligned,
        fixed_rotation=np.array([model.jointPlacements[j].rotation for j in joints]),
        fixed_translation=np.array([model.jointPlacements[j].translation for j in joints]),
        axes=axes, capsule_joint=np.asarray(proxy.joint, np.int64),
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


def proxy_distances(arrays: ProxyArrays, theta: np.ndarray) -> np.ndarray:
    """Proxy distance of every pair at joint states theta (B, n): shape (B, K) [m]."""
    theta = kernel_array(theta)
    out = np.empty((theta.shape[0], arrays.n_pairs))
    _distances(theta, *arrays.arguments(), np.full(arrays.n_pairs, np.inf), out)
    return out


def proxy_shortfall(arrays: ProxyArrays, theta: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """``max(thresholds - d, 0)`` (P, K) of the proxy distances d over the T states of each path.

    ``theta`` (P, T, n); ``thresholds`` (K,) [m]. Capsule pairs whose bounding spheres keep the
    threshold are not computed (their shortfall is 0 either way).
    """
    theta = kernel_array(theta)
    n_paths, n_times, n = theta.shape
    distances = np.empty((n_paths * n_times, arrays.n_pairs))
    _distances(theta.reshape(-1, n), *arrays.arguments(),
               kernel_array(thresholds), distances)
    shortfall = np.maximum(thresholds - distances.reshape(n_paths, n_times, -1), 0.0)
    return shortfall.max(axis=1)


@numba.njit(cache=CACHE)
def _distances(theta, parents, q_index, prismatic, aligned, fixed_rotation, fixed_translation,
               axes, reach, primitive_reach,
               capsule_joint, capsule_ends, radii, capsule_pairs, primitive_kind,
               primitive_size, primitive_rotation, primitive_translation, primitive_checks,
               skip_at, out):  # pragma: no cover - compiled
    """Fill ``out`` (B, K).

    A check whose cheap lower bound (bounding spheres; the segment's end tangents) is at least
    ``skip_at[k]`` gets that bound instead of its distance (inf: every distance computed).
    """
    n_joints = parents.size
    n_caps = radii.size
    block = _BLOCK
    rot = np.zeros((n_joints, 3, 3, block))  # states innermost: the block's loops vectorize
    pos = np.zeros((n_joints, 3, block))
    scratch = np.empty((3, 3, block))
    sines, cosines = np.empty(block), np.empty(block)
    mids = np.empty((n_caps, 3, block))
    ends = np.empty((n_caps, 2, 3))
    mid = np.empty((n_caps, 3))
    placed = np.zeros(n_caps, dtype=np.bool_)
    local_mids = np.empty((n_caps, 3))
    for c in range(n_caps):
        for i in range(3):
            local_mids[c, i] = 0.5 * (capsule_ends[c, 0, i] + capsule_ends[c, 1, i])
    for i in range(3):
        rot[0, i, i, :] = 1.0
        rot[1, i, i, :] = 1.0
    for first in range(0, theta.shape[0], block):
        count = min(block, theta.shape[0] - first)
        _forward_kinematics(theta, first, count, parents, q_index, prismatic, aligned,
                            fixed_rotation, fixed_translation, axes, rot, pos, scratch, sines,
                            cosines)
        for c in range(n_caps):  # midpoints now, segment ends when a check needs them
            j = capsule_joint[c]
            for i in range(3):
                m0, m1, m2 = local_mids[c, 0], local_mids[c, 1], local_mids[c, 2]
                for s in range(count):
                    mids[c, i, s] = (rot[j, i, 0, s] * m0 + rot[j, i, 1, s] * m1
                                     + rot[j, i, 2, s] * m2) + pos[j, i, s]
        for s in range(count):
            for c in range(n_caps):
                for i in range(3):
                    mid[c, i] = mids[c, i, s]
                placed[c] = False
            row = out[first + s]
            row[:] = np.inf
            for m in range(capsule_pairs.shape[1]):
                k, a, b = capsule_pairs[0, m], capsule_pairs[1, m], capsule_pairs[2, m]
                if _apart(mid[a], mid[b], skip_at[k] + reach[a] + reach[b]):
                    gap = skip_at[k]  # the bounding spheres keep the threshold
                else:
                    for c in (a, b):
                        if not placed[c]:
                            _place(rot, pos, capsule_joint[c], s, capsule_ends[c], ends[c])
                            placed[c] = True
                    gap = _segment_distance(ends[a, 0], ends[a, 1], ends[b, 0], ends[b, 1]) \
                        - (radii[a] + radii[b])
                if gap < row[k]:
                    row[k] = gap
            for m in range(primitive_checks.shape[0]):
                g, k, c = primitive_checks[m, 0], primitive_checks[m, 1], primitive_checks[m, 2]
                if _apart(mid[c], primitive_translation[g],
                          skip_at[k] + reach[c] + primitive_reach[g]):
                    gap = skip_at[k]  # the capsule's sphere keeps it from the primitive's
                else:
                    if not placed[c]:
                        _place(rot, pos, capsule_joint[c], s, capsule_ends[c], ends[c])
                        placed[c] = True
                    gap = _primitive_distance(primitive_kind[g], primitive_size[g],
                                              primitive_rotation[g], primitive_translation[g],
                                              ends[c, 0], ends[c, 1], skip_at[k] + radii[c]) \
                        - radii[c]
                if gap < row[k]:
                    row[k] = gap


@numba.njit(cache=CACHE)
def _forward_kinematics(theta, first, count, parents, q_index, prismatic, aligned,
                        fixed_rotation, fixed_translation, axes, rot, pos, r_fixed, sines,
                        cosines):  # pragma: no cover - compiled
    """Joint placements of states ``first .. first + count`` at the identity base.

    ``oMi[j] = oMi[parent] M_j exp(axis q_j)``, with the block's states along the last axis of
    ``rot`` (J, 3, 3, block) and ``pos`` (J, 3, block); ``r_fixed``, ``sines``, ``cosines`` are
    scratch space.
    """
    for j in range(2, parents.size):
        p = parents[j]
        for i in range(3):
            t0, t1, t2 = fixed_translation[j, 0], fixed_translation[j, 1], fixed_translation[j, 2]
            for s in range(count):
                pos[j, i, s] = pos[p, i, s] + (rot[p, i, 0, s] * t0 + rot[p, i, 1, s] * t1
                                               + rot[p, i, 2, s] * t2)
            for k in range(3):
                f0, f1, f2 = fixed_rotation[j, 0, k], fixed_rotation[j, 1, k], \
                    fixed_rotation[j, 2, k]
                for s in range(count):
                    r_fixed[i, k, s] = (rot[p, i, 0, s] * f0 + rot[p, i, 1, s] * f1
                                        + rot[p, i, 2, s] * f2)
        column = q_index[j]
        x, y, z = axes[j, 0], axes[j, 1], axes[j, 2]
        if prismatic[j]:
            for i in range(3):
                for s in range(count):
                    for k in range(3):
                        rot[j, i, k, s] = r_fixed[i, k, s]
                    pos[j, i, s] += (r_fixed[i, 0, s] * x + r_fixed[i, 1, s] * y
                                     + r_fixed[i, 2, s] * z) * theta[first + s, column]
            continue
        a = aligned[j]
        if a >= 0:  # the axis is +-e_a: exp(K angle) mixes two columns only
            u, v = (a + 1) % 3, (a + 2) % 3
            sign = x + y + z
            for s in range(count):
                sines[s] = np.sin(theta[first + s, column]) * sign
                cosines[s] = np.cos(theta[first + s, column])
            for i in range(3):
                for s in range(count):
                    fu, fv = r_fixed[i, u, s], r_fixed[i, v, s]
                    rot[j, i, a, s] = r_fixed[i, a, s]
                    rot[j, i, u, s] = cosines[s] * fu + sines[s] * fv
                    rot[j, i, v, s] = cosines[s] * fv - sines[s] * fu
            continue
        for s in range(count):
            angle = theta[first + s, column]
            sn, vc = np.sin(angle), 1.0 - np.cos(angle)
            # Rodrigues: exp(K angle) = I + sin K + (1 - cos) K^2 for the unit axis's K
            e00, e11, e22 = 1.0 - vc * (y * y + z * z), 1.0 - vc * (x * x + z * z), \
                1.0 - vc * (x * x + y * y)
            e01, e10 = vc * x * y - sn * z, vc * x * y + sn * z
            e02, e20 = vc * x * z + sn * y, vc * x * z - sn * y
            e12, e21 = vc * y * z - sn * x, vc * y * z + sn * x
            for i in range(3):
                a0, a1, a2 = r_fixed[i, 0, s], r_fixed[i, 1, s], r_fixed[i, 2, s]
                rot[j, i, 0, s] = a0 * e00 + a1 * e10 + a2 * e20
                rot[j, i, 1, s] = a0 * e01 + a1 * e11 + a2 * e21
                rot[j, i, 2, s] = a0 * e02 + a1 * e12 + a2 * e22


@numba.njit(cache=CACHE)
def _place(rot, pos, j, s, local, out):  # pragma: no cover - compiled
    """Both ends of a capsule of joint j at state s of the block: ``rot @ local + pos``."""
    for e in range(2):
        for i in range(3):
            out[e, i] = (rot[j, i, 0, s] * local[e, 0] + rot[j, i, 1, s] * local[e, 1]
                         + rot[j, i, 2, s] * local[e, 2]) + pos[j, i, s]


@numba.njit(cache=CACHE)
def _apart(a, b, distance):  # pragma: no cover - compiled
    """Whether points a, b (3,) are at least ``distance`` apart (false for a negative one)."""
    if distance < 0:
        return False
    d0, d1, d2 = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return d0 * d0 + d1 * d1 + d2 * d2 >= distance * distance


@numba.njit(cache=CACHE)
def _segment_distance(p1, q1, p2, q2):  # pragma: no cover - compiled
    """:func:`planner.distances.segment_distances` for one pair (Ericson, 5.1.9); ends (3,)."""
    a = e = b = c = f = 0.0
    for i in range(3):
        d1, d2, r = q1[i] - p1[i], q2[i] - p2[i], p1[i] - p2[i]
        a += d1 * d1
        e += d2 * d2
        b += d1 * d2
        c += d1 * r
        f += d2 * r
    a, e = max(a, 1e-300), max(e, 1e-300)
    denom = a * e - b * b
    s = 0.0
    if denom > 1e-12 * a * e:
        s = min(max((b * f - c * e) / denom, 0.0), 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / a, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    gap2 = 0.0
    for i in range(3):
        g = (p1[i] + (q1[i] - p1[i]) * s) - (p2[i] + (q2[i] - p2[i]) * t)
        gap2 += g * g
    return np.sqrt(gap2)


@numba.njit(cache=CACHE)
def _primitive_distance(kind, size, rotation, translation, start, end,
                        skip_at):  # pragma: no cover - compiled
    """:func:`planner.distances.primitive_distances` for one segment (world ends).

    First the bound of the two end tangents alone: for a convex sdf the tangents' slopes grow
    along the segment, so on every piece the larger of its two end tangents lies above the
    larger of the segment's two end tangents, and the pieces' bound is at least this one. If it
    is at least ``skip_at`` it is returned (whatever is above ``skip_at`` counts the same).
    """
    s0, s1, s2 = start[0] - translation[0], start[1] - translation[1], start[2] - translation[2]
    e0, e1, e2 = end[0] - translation[0], end[1] - translation[1], end[2] - translation[2]
    # into the primitive's frame: R^T (x - t)
    ax = rotation[0, 0] * s0 + rotation[1, 0] * s1 + rotation[2, 0] * s2
    ay = rotation[0, 1] * s0 + rotation[1, 1] * s1 + rotation[2, 1] * s2
    az = rotation[0, 2] * s0 + rotation[1, 2] * s1 + rotation[2, 2] * s2
    dx = (rotation[0, 0] * e0 + rotation[1, 0] * e1 + rotation[2, 0] * e2) - ax
    dy = (rotation[0, 1] * e0 + rotation[1, 1] * e1 + rotation[2, 1] * e2) - ay
    dz = (rotation[0, 2] * e0 + rotation[1, 2] * e1 + rotation[2, 2] * e2) - az
    first, g_first = _sdf(kind, size[0], size[1], size[2], ax, ay, az, dx, dy, dz)
    last, g_last = _sdf(kind, size[0], size[1], size[2], ax + dx, ay + dy, az + dz,
                        dx, dy, dz)
    whole = min(_tangent_bound(first, last, g_first, g_last, 1.0), first, last)
    if whole - 1e-12 * (1.0 + abs(whole)) >= skip_at:
        return whole
    pieces = PRIMITIVE_PIECES
    width = 1.0 / pieces
    f0, g0 = first, g_first
    lowest = f0
    bound = np.inf
    for piece in range(1, pieces + 1):
        if piece == pieces:
            f1, g1 = last, g_last
        else:
            u = piece / pieces
            f1, g1 = _sdf(kind, size[0], size[1], size[2], ax + u * dx, ay + u * dy,
                          az + u * dz, dx, dy, dz)
        lowest = min(lowest, f1)
        bound = min(bound, _tangent_bound(f0, f1, g0, g1, width))
        f0, g0 = f1, g1
    return min(bound, lowest)


@numba.njit(cache=CACHE)
def _tangent_bound(f0, f1, g0, g1, width):  # pragma: no cover - compiled
    """Least value over a piece of the larger of its end tangents f0 + g0 v, f1 + g1 (v - w)."""
    if g0 >= 0:
        return f0
    if g1 <= 0:
        return f1
    denom = g0 - g1
    cross = min(max((f1 - f0 - g1 * width) / (denom if denom < 0 else -1.0), 0.0), width)
    return max(f0 + g0 * cross, f1 + g1 * (cross - width))


@numba.njit(cache=CACHE)
def _sdf(kind, s0, s1, s2, x, y, z, dx, dy, dz):  # pragma: no cover - compiled
    """:func:`planner.distances.sdf` with its slope along d for one point (sizes s0-s2)."""
    if kind == 0:  # box of half sides s0, s1, s2
        qa, qb, qc = abs(x) - s0, abs(y) - s1, abs(z) - s2
        ga, gb, gc = np.sign(x) * dx, np.sign(y) * dy, np.sign(z) * dz
    else:  # cylinder of radius s0, half length s1
        rho = np.sqrt(x * x + y * y)
        qa, qb = rho - s0, abs(z) - s1
        ga = (x * dx + y * dy) / rho if rho > 0 else 0.0
        gb = np.sign(z) * dz
        qc, gc = -np.inf, 0.0
    pa, pb, pc = max(qa, 0.0), max(qb, 0.0), max(qc, 0.0)
    outside = np.sqrt(pa * pa + pb * pb + pc * pc)
    inner, inside_slope = qa, ga
    if qb > inner:  # the slope of the largest q (first on ties)
        inner, inside_slope = qb, gb
    if qc > inner:
        inner, inside_slope = qc, gc
    value = outside + min(inner, 0.0)
    if outside > 0:
        return value, (pa * ga + pb * gb + pc * gc) / outside
    return value, inside_slope
