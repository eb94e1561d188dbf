"""Vectorized SO(3)/SE(3) helpers (numpy, batched over leading axes; one compiled loop).

Twists are 6-vectors ``[v, omega]`` (linear first, as in Pinocchio's ``Motion``). Poses are
pairs ``(R, p)``: rotation (..., 3, 3) and translation (..., 3) of a frame in its parent. The
tests check every function against Pinocchio (``pin.exp6``, ``pin.Quaternion``).

Every quaternion conversion of the project is here. The planner's quaternions (the task, the
result.json fields ``*_quaternion_wxyz``, the export) are scalar first, ``[w, x, y, z]``;
Pinocchio's configuration vector stores the free-flyer's quaternion scalar last, ``q[3:7] = [x,
y, z, w]`` (:func:`wxyz_to_xyzw`, :func:`xyzw_to_wxyz`); rotation matrices convert to and from
the scalar-first form (:func:`rotation_to_quaternion_wxyz`, :func:`quaternion_wxyz_to_rotation`,
:func:`quaternion_xyzw_to_rotation` for a configuration's quaternion).
"""

from __future__ import annotations

import numba
import numpy as np

from planner.core.compiled import CACHE


def bracket_components(a, b):
    """Lie bracket of se(3) twists given component-first, (6, ...) each: ``[a, b]``, (6, ...).

    Component-first layout lets every entry be one elementwise operation over contiguous rows
    (the rollout's layout); :func:`twist_bracket` is the same on ``(..., 6)`` arrays.
    """
    va0, va1, va2, wa0, wa1, wa2 = a
    vb0, vb1, vb2, wb0, wb1, wb2 = b
    out = np.empty(np.shape(a))
    out[0] = (wa1 * vb2 - wa2 * vb1) - (wb1 * va2 - wb2 * va1)
    out[1] = (wa2 * vb0 - wa0 * vb2) - (wb2 * va0 - wb0 * va2)
    out[2] = (wa0 * vb1 - wa1 * vb0) - (wb0 * va1 - wb1 * va0)
    out[3] = wa1 * wb2 - wa2 * wb1
    out[4] = wa2 * wb0 - wa0 * wb2
    out[5] = wa0 * wb1 - wa1 * wb0
    return out


def exp_se3_components(xi: np.ndarray):
    """Exponential map of se(3) on component-first twists (6, ...): R (3, 3, ...), p (3, ...).

    Rodrigues' formula written entry by entry, with ``[w]x^2 = w w^T - |w|^2 I`` and the same
    Taylor expansions below ``|w| = 1e-4`` (errors below 1e-17); :func:`exp_se3` is the same on
    ``(..., 6)`` arrays.
    """
    v, w = xi[:3], xi[3:]
    th2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    th = np.sqrt(th2)
    small = th < 1e-4
    any_small = small.any()
    safe = np.where(small, 1.0, th) if any_small else th
    sin, cos = np.sin(safe), np.cos(safe)
    # A = sin/th, B = (1-cos)/th^2, C = (th - sin)/th^3
    a, b, c = sin / safe, (1.0 - cos) / safe ** 2, (safe - sin) / safe ** 3
    if any_small:
        a = np.where(small, 1.0 - th2 / 6.0 + th2 ** 2 / 120.0, a)
        b = np.where(small, 0.5 - th2 / 24.0 + th2 ** 2 / 720.0, b)
        c = np.where(small, 1.0 / 6.0 - th2 / 120.0 + th2 ** 2 / 5040.0, c)
    bw, aw = b * w, a * w
    diag = 1.0 - b * th2
    rot = np.empty((3, 3) + th.shape)
    for i in range(3):
        rot[i, i] = diag + bw[i] * w[i]
    rot[0, 1], rot[1, 0] = bw[0] * w[1] - aw[2], bw[0] * w[1] + aw[2]
    rot[0, 2], rot[2, 0] = bw[0] * w[2] + aw[1], bw[0] * w[2] - aw[1]
    rot[1, 2], rot[2, 1] = bw[1] * w[2] - aw[0], bw[1] * w[2] + aw[0]
    # p = v + B w x v + C (w (w . v) - |w|^2 v)
    wv = c * (w[0] * v[0] + w[1] * v[1] + w[2] * v[2])
    cth2 = 1.0 - c * th2
    pos = np.empty(v.shape)
    pos[0] = cth2 * v[0] + (bw[1] * v[2] - bw[2] * v[1]) + wv * w[0]
    pos[1] = cth2 * v[1] + (bw[2] * v[0] - bw[0] * v[2]) + wv * w[1]
    pos[2] = cth2 * v[2] + (bw[0] * v[1] - bw[1] * v[0]) + wv * w[2]
    return rot, pos


def twist_bracket(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Lie bracket ``[a, b]`` of se(3) twists ``[v, w]`` (the matrix commutator of their hats)."""
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    return np.moveaxis(bracket_components(np.moveaxis(a, -1, 0), np.moveaxis(b, -1, 0)), 0, -1)


def exp_se3(xi: np.ndarray):
    """Exponential map of se(3): twists (..., 6) to poses ``(R (..., 3, 3), p (..., 3))``."""
    rot, pos = exp_se3_components(np.moveaxis(np.asarray(xi, float), -1, 0))
    return np.moveaxis(rot, (0, 1), (-2, -1)), np.moveaxis(pos, 0, -1)


#: The identity rotation as a quaternion, scalar first.
IDENTITY_WXYZ = (1.0, 0.0, 0.0, 0.0)


def wxyz_to_xyzw(q) -> np.ndarray:
    """Quaternions (..., 4) scalar first to scalar last (Pinocchio's configuration order)."""
    return np.asarray(q, dtype=float)[..., [1, 2, 3, 0]]


def xyzw_to_wxyz(q) -> np.ndarray:
    """Quaternions (..., 4) scalar last (Pinocchio's configuration order) to scalar first."""
    return np.asarray(q, dtype=float)[..., [3, 0, 1, 2]]


def rotation_to_quaternion_wxyz(rot: np.ndarray) -> np.ndarray:
    """Convert rotation matrices (..., 3, 3) to unit quaternions (..., 4), scalar first, w >= 0.

    Shepperd's method: the largest of the four squared components is computed directly (one
    compiled loop over the matrices: the swarm converts every plan's final attitude).
    """
    rot = np.asarray(rot, dtype=float)
    flat = np.ascontiguousarray(rot.reshape(-1, 3, 3))
    out = np.empty((flat.shape[0], 4))
    _shepperd(flat, out)
    return out.reshape(rot.shape[:-2] + (4,))


@numba.njit(cache=CACHE)
def _shepperd(rot, out):  # pragma: no cover - compiled
    for n in range(rot.shape[0]):
        m = rot[n]
        diag = (m[0, 0] + m[1, 1] + m[2, 2], m[0, 0] - m[1, 1] - m[2, 2],
                -m[0, 0] + m[1, 1] - m[2, 2], -m[0, 0] - m[1, 1] + m[2, 2])
        pick = 0
        for k in range(1, 4):  # the first largest, as numpy's argmax
            if diag[k] > diag[pick]:
                pick = k
        r = np.sqrt(max(1.0 + diag[pick], 0.0))
        s = 0.5 / r
        d21, d02, d10 = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]
        s21, s02, s10 = m[2, 1] + m[1, 2], m[0, 2] + m[2, 0], m[1, 0] + m[0, 1]
        if pick == 0:
            q = (0.5 * r, d21 * s, d02 * s, d10 * s)
        elif pick == 1:
            q = (d21 * s, 0.5 * r, s10 * s, s02 * s)
        elif pick == 2:
            q = (d02 * s, s10 * s, 0.5 * r, s21 * s)
        else:
            q = (d10 * s, s02 * s, s21 * s, 0.5 * r)
        norm = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        sign = -1.0 if q[0] / norm < 0 else 1.0
        for k in range(4):
            out[n, k] = sign * (q[k] / norm)


def rotation_vector(rot: np.ndarray) -> np.ndarray:
    """The rotation vectors (..., 3) of rotation matrices (..., 3, 3): the log map of SO(3).

    From the unit quaternion ``(w, v)`` with ``w >= 0`` (:func:`rotation_to_quaternion_wxyz`):
    ``phi = 2 atan2(|v|, w) v / |v|`` (angle in [0, pi]), ``2 v`` to first order as ``|v| -> 0``.
    """
    quat = rotation_to_quaternion_wxyz(rot)
    vec = quat[..., 1:]
    half_sin = np.linalg.norm(vec, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(half_sin > 1e-8, 2.0 * np.arctan2(half_sin, quat[..., 0])
                         / half_sin, 2.0 / quat[..., 0])
    return vec * scale[..., None]


def quaternion_wxyz_to_rotation(q: np.ndarray) -> np.ndarray:
    """Convert unit quaternions (..., 4), scalar first, to rotation matrices (..., 3, 3)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quaternion_xyzw_to_rotation(q: np.ndarray) -> np.ndarray:
    """Convert unit quaternions (..., 4), scalar last (e.g. ``q[3:7]`` of a configuration)."""
    return quaternion_wxyz_to_rotation(xyzw_to_wxyz(q))


def rotation_from_first_deg(quat_wxyz) -> tuple[np.ndarray, np.ndarray]:
    """Rotation from the first of unit quaternions (T, 4), scalar first, to each of them.

    Returns the angle (T,) and the rotation vector (T, 3), axis times angle in the first
    frame, both in degrees; ``q`` and ``-q`` give the same rotation.
    """
    q = np.asarray(quat_wxyz, dtype=float)
    w0, v0, w, v = q[0, 0], q[0, 1:], q[:, 0], q[:, 1:]
    # q0^-1 q = (w0 w + v0 . v, w0 v - w v0 - v0 x v)
    rel_w = w0 * w + v @ v0
    rel_v = w0 * v - w[:, None] * v0 - np.cross(v0, v)
    sine = np.linalg.norm(rel_v, axis=1)
    angle = 2.0 * np.arctan2(sine, np.abs(rel_w))
    scale = np.sign(rel_w + (rel_w == 0)) * angle / np.where(sine > 0, sine, 1.0)
    return np.degrees(angle), np.degrees(rel_v * scale[:, None])


def left_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """Inverse left Jacobians (..., 3, 3) of SO(3) at rotation vectors ``phi`` (..., 3).

    ``log(exp(w dt) exp(phi)) = phi + J_l^-1(phi) w dt + O(dt^2)``: how the rotation vector of an
    orientation error expressed in the fixed frame changes when the frame turns at the angular
    velocity ``w`` (fixed frame). ``J_l^-1 = I - [phi]x / 2 + (1 / th^2 - (1 + cos th) / (2 th
    sin th)) [phi]x^2`` with ``th = |phi|``; the coefficient tends to 1/12 as ``th -> 0``.
    """
    phi = np.asarray(phi, dtype=float)
    th = np.linalg.norm(phi, axis=-1)
    small = th < 1e-4
    safe = np.where(small, 1.0, th)
    with np.errstate(invalid="ignore", divide="ignore"):
        coef = 1.0 / safe ** 2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe))
    coef = np.where(small, 1.0 / 12.0 + th ** 2 / 720.0, coef)
    x, y, z = np.moveaxis(phi, -1, 0)
    zero = np.zeros_like(x)
    hat = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                    np.stack([-y, x, zero], -1)], -2)
    return np.eye(3) - 0.5 * hat + coef[..., None, None] * (hat @ hat)
