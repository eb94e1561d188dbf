"""Distances of one pair at a time in compiled code, for :mod:`planner.collision.proxy_kernel`.

The numba counterparts of :mod:`planner.collision.distances` (its batched numpy statement, which
``tests/test_proxy_kernel.py`` compares them with through the proxy): segment to segment
(Ericson, Real-Time Collision Detection 5.1.9), the tangent bound of a segment against a box or
a cylinder, their signed distance with its slope, and a bounding-sphere test.

Reference twins (the convention of :mod:`planner.core.compiled`):

- no entry of their own: :func:`planner.collision.proxy_kernel.proxy_distances` runs them, so
  they are checked through its twin :func:`planner.collision.proxy.reference_distances` (which
  uses their batched statements :func:`planner.collision.distances.segment_distances`,
  :func:`planner.collision.distances.primitive_distances`); ``tests/test_proxy_kernel.py``.
"""

from __future__ import annotations

import numba
import numpy as np

from planner.core.compiled import CACHE

#: Pieces of each capsule's segment in the tangent bound against a primitive
#: (:func:`planner.collision.distances.primitive_distances`' default).
PRIMITIVE_PIECES = 4
#: Primitive kinds: a box (sizes: half sides) or a cylinder (sizes: radius, half length).
BOX, CYLINDER = 0, 1


@numba.njit(cache=CACHE)
def apart(a, i, b, j, distance):  # pragma: no cover - compiled
    """Whether rows ``a[i]`` and ``b[j]`` of (., 3) arrays are ``distance`` apart at least.

    False for a negative ``distance``. Rows by index: a view per call would cost more than this.
    """
    if distance < 0:
        return False
    d0, d1, d2 = a[i, 0] - b[j, 0], a[i, 1] - b[j, 1], a[i, 2] - b[j, 2]
    return d0 * d0 + d1 * d1 + d2 * d2 >= distance * distance


@numba.njit(cache=CACHE)
def segment_distance(p1, q1, p2, q2):  # pragma: no cover - compiled
    """:func:`planner.collision.distances.segment_distances` of one pair (Ericson, 5.1.9)."""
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
def primitive_distance(kinds, sizes, rotations, translations, g, ends, c,
                        skip_at):  # pragma: no cover - compiled
    """:func:`planner.collision.distances.primitive_distances`: segment ``ends[c]``, primitive g.

    ``ends[c]`` (2, 3) is in the satellite frame; the primitive's kind, sizes, rotation and
    translation are rows ``g`` of those arrays (by index: a view per call costs more than the
    arithmetic). First the bound of the two end tangents alone: for a convex sdf the tangents'
    slopes grow along the segment, so on every piece the larger of its two end tangents lies
    above the larger of the segment's two end tangents, and the pieces' bound is at least this
    one. If it is at least ``skip_at`` it is returned (whatever is above it counts the same).
    """
    kind = kinds[g]
    t0, t1, t2 = translations[g, 0], translations[g, 1], translations[g, 2]
    s0, s1, s2 = ends[c, 0, 0] - t0, ends[c, 0, 1] - t1, ends[c, 0, 2] - t2
    e0, e1, e2 = ends[c, 1, 0] - t0, ends[c, 1, 1] - t1, ends[c, 1, 2] - t2
    r = rotations
    # into the primitive's frame: R^T (x - t)
    ax = r[g, 0, 0] * s0 + r[g, 1, 0] * s1 + r[g, 2, 0] * s2
    ay = r[g, 0, 1] * s0 + r[g, 1, 1] * s1 + r[g, 2, 1] * s2
    az = r[g, 0, 2] * s0 + r[g, 1, 2] * s1 + r[g, 2, 2] * s2
    dx = (r[g, 0, 0] * e0 + r[g, 1, 0] * e1 + r[g, 2, 0] * e2) - ax
    dy = (r[g, 0, 1] * e0 + r[g, 1, 1] * e1 + r[g, 2, 1] * e2) - ay
    dz = (r[g, 0, 2] * e0 + r[g, 1, 2] * e1 + r[g, 2, 2] * e2) - az
    size = (sizes[g, 0], sizes[g, 1], sizes[g, 2])
    first, g_first = sdf(kind, size[0], size[1], size[2], ax, ay, az, dx, dy, dz)
    last, g_last = sdf(kind, size[0], size[1], size[2], ax + dx, ay + dy, az + dz,
                        dx, dy, dz)
    whole = min(tangent_bound(first, last, g_first, g_last, 1.0), first, last)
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
            f1, g1 = sdf(kind, size[0], size[1], size[2], ax + u * dx, ay + u * dy,
                          az + u * dz, dx, dy, dz)
        lowest = min(lowest, f1)
        bound = min(bound, tangent_bound(f0, f1, g0, g1, width))
        f0, g0 = f1, g1
    return min(bound, lowest)


@numba.njit(cache=CACHE)
def tangent_bound(f0, f1, g0, g1, width):  # pragma: no cover - compiled
    """Least value over a piece of the larger of its end tangents f0 + g0 v, f1 + g1 (v - w)."""
    if g0 >= 0:
        return f0
    if g1 <= 0:
        return f1
    denom = g0 - g1
    cross = min(max((f1 - f0 - g1 * width) / (denom if denom < 0 else -1.0), 0.0), width)
    return max(f0 + g0 * cross, f1 + g1 * (cross - width))


@numba.njit(cache=CACHE)
def sdf(kind, s0, s1, s2, x, y, z, dx, dy, dz):  # pragma: no cover - compiled
    """:func:`planner.collision.distances.sdf` and its slope along d at one point (sizes s0-s2)."""
    if kind == BOX:  # half sides s0, s1, s2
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
