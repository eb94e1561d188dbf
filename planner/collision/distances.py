"""Distances between simple shapes, batched in numpy, for the collision proxy.

- :func:`segment_distances`: segment to segment (Ericson, Real-Time Collision Detection 5.1.9);
  capsule to capsule is that minus the radii;
- :func:`sdf`: signed distance from points to a box or a cylinder (exact), with its derivative
  along a direction;
- :func:`primitive_distances`: a lower bound of the smallest sdf along segments (tangent lines of
  a convex function), for capsules against the satellite.

Arrays are coordinates first, (3, ...), so every operation runs over contiguous rows.
"""

from __future__ import annotations

import functools

import coal
import numpy as np


def sdf(shape, points: np.ndarray, direction: np.ndarray | None = None):
    """Signed distance [m] from points (3, ...) in the shape frame to a box or cylinder.

    Coordinates first. With a ``direction`` (3, ...) also returns the derivative of the sdf
    along it through a subgradient (the sdf of a convex set is convex).
    """
    x, y, z = points
    if isinstance(shape, coal.Box):
        qs = [np.abs(c) - h for c, h in zip(points, shape.halfSide)]
        slopes = None if direction is None else [np.sign(c) * d
                                                 for c, d in zip(points, direction)]
    else:
        rho = np.sqrt(x * x + y * y)
        qs = [rho - shape.radius, np.abs(z) - shape.halfLength]
        slopes = None if direction is None else [
            (x * direction[0] + y * direction[1]) / np.where(rho > 0, rho, np.inf),
            np.sign(z) * direction[2]]
    positive = [np.maximum(q, 0.0) for q in qs]
    outside = np.sqrt(sum(q * q for q in positive))
    inner = functools.reduce(np.maximum, qs)
    value = outside + np.minimum(inner, 0.0)
    if direction is None:
        return value
    inside_slope, largest = slopes[0], qs[0]
    for q, slope in zip(qs[1:], slopes[1:]):  # the slope of the largest q (first on ties)
        inside_slope = np.where(q > largest, slope, inside_slope)
        largest = np.maximum(largest, q)
    outside_slope = sum(q * g for q, g in zip(positive, slopes)) / np.where(outside > 0,
                                                                             outside, 1.0)
    return value, np.where(outside > 0, outside_slope, inside_slope)


def segment_distances(p1, q1, p2, q2) -> np.ndarray:
    """Distance between segments [p1, q1] and [p2, q2]; arrays (3, ...) (Ericson, 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.maximum(np.einsum("i...,i...->...", d1, d1), 1e-300)
    e = np.maximum(np.einsum("i...,i...->...", d2, d2), 1e-300)
    b = np.einsum("i...,i...->...", d1, d2)
    c = np.einsum("i...,i...->...", d1, r)
    f = np.einsum("i...,i...->...", d2, r)
    denom = a * e - b * b
    s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / np.where(denom > 0, denom, 1),
                                                0.0, 1.0), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0.0, 1.0)
    gap = (p1 + d1 * s) - (p2 + d2 * t)
    return np.sqrt(np.einsum("i...,i...->...", gap, gap))


def primitive_distances(shape, start: np.ndarray, end: np.ndarray, pieces: int = 4):
    """Lower bound of ``min_u sdf(start + u (end - start))``; ends (3, ...) in the shape frame.

    The sdf of a convex set is convex, so along the segment it lies above its tangent lines.
    The segment is cut into ``pieces``; on each, the larger of the tangents at its two ends is
    a lower bound whose minimum (where they cross) is closed form. It is exact where the sdf is
    piecewise linear along the segment (over the satellite's flat faces and across an edge)
    and close elsewhere (``tests/test_collision.py``).
    """
    d = end - start
    u = np.linspace(0.0, 1.0, pieces + 1).reshape((-1,) + (1,) * (start.ndim - 1))
    value, slope = sdf(shape, start[:, None] + u * d[:, None], d[:, None])
    f0, f1, g0, g1 = value[:-1], value[1:], slope[:-1], slope[1:]
    width = 1.0 / pieces
    # tangents f0 + g0 v and f1 + g1 (v - width), v in [0, width], cross at v*
    denom = g0 - g1  # < 0 where they cross inside the piece (g0 < 0 < g1)
    cross = np.clip((f1 - f0 - g1 * width) / np.where(denom < 0, denom, -1.0), 0.0, width)
    crossing = np.maximum(f0 + g0 * cross, f1 + g1 * (cross - width))
    bound = np.where(g0 >= 0, f0, np.where(g1 <= 0, f1, crossing))
    return np.minimum(bound.min(axis=0), value.min(axis=0))
