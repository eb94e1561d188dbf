"""The rollout after Pinocchio, fused: base twists, Magnus steps and poses in one compiled loop.

:func:`planner.dynamics.rollout.rollout` states the integration in vectorized numpy: gather the
base blocks of the centroidal maps, solve every node's twist
(:func:`planner.dynamics.grouped.grouped_twists`), form every step's Magnus exponent
(:func:`planner.dynamics.rollout.magnus_components`), its exponential
(:func:`planner.core.lie.exp_se3_components`) and compose the steps. Each is a pass over arrays of
all nodes with its own temporaries; at the swarm's batch sizes those passes cost more than the
Pinocchio calls they follow. :func:`integrate` does the same arithmetic, in the same order, node by
node in one ``numba.njit`` loop straight from the bytes Pinocchio returned;
``python -m bench.rollout`` measures both.

Reference twins (the convention of :mod:`planner.core.compiled`):

- :func:`planner.dynamics.rollout.rollout` runs :func:`integrate` (at rest) and
  :func:`integrate_momentum` (a system with momentum); twin
  :func:`planner.dynamics.rollout.reference_rollout`; ``tests/test_rollout_kernel.py``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from planner.core.compiled import CACHE, kernel_array
from planner.model.coupling import solve_symmetric3_rows

#: The numpy engine's adjugate solve, compiled for scalars (one formula for both).
_solve_symmetric3 = numba.njit(cache=CACHE)(solve_symmetric3_rows)

_SQRT3_12 = math.sqrt(3.0) / 12.0
_SQRT15 = math.sqrt(15.0)


def integrate(maps: np.ndarray, rates: np.ndarray, padded: int, mass: float, steps: int,
              order: int, h: float, pose: np.ndarray, record: bool) -> np.ndarray:
    """Base poses of P trajectories from their centroidal maps: (P, K + 1 or 1, 3, 4).

    Parameters
    ----------
    maps : ndarray (G, 6, g, nv)
        The grouped ``computeCentroidalMap`` results
        (:func:`planner.dynamics.grouped.grouped_maps`):
        joint state ``i`` of the flattened (trajectory, node) list is slot ``i % g`` of group
        ``i // g``, the nodes of trajectory p starting at ``p * padded``.
    rates : ndarray (G g, n)
        Joint rates at the same states [rad/s].
    padded : int
        Joint states per trajectory in ``maps`` (its node count, padded to whole groups).
    mass : float
        Total mass [kg].
    steps, order, h
        Magnus steps, order (4: two nodes per step, 6: three) and step length [s].
    pose : ndarray (3, 4)
        Initial base pose ``[R | p]``.
    record : bool
        Keep the pose at every step boundary (else the final one only).
    """
    n_traj = rates.shape[0] // padded
    out = np.empty((n_traj, steps + 1 if record else 1, 3, 4))
    _integrate(kernel_array(maps), kernel_array(rates), float(mass), int(padded), int(steps),
               int(order), float(h), kernel_array(pose), bool(record), out)
    return out


@numba.njit(cache=CACHE)
def _integrate(maps, rates, mass, padded, steps, order, h, pose0, record,
               out):  # pragma: no cover - compiled
    g = maps.shape[2]
    m = 2 if order == 4 else 3
    xi = np.empty((m, 6))
    work = np.empty((7, 6))
    omega = np.empty(6)
    rot = np.empty((3, 3))
    pos = np.empty(3)
    pose = np.empty((3, 4))
    for p in range(out.shape[0]):
        _copy_2d(pose0, pose)
        if record:
            _copy_2d(pose, out[p, 0])
        for k in range(steps):
            for j in range(m):
                node = p * padded + k * m + j
                _twist(maps, node // g, node % g, rates, node, mass, work, xi, j)
            if m == 2:
                _magnus4(xi, h, work, omega)
            else:
                _magnus6(xi, h, work, omega)
            _exp_se3(omega, rot, pos)
            _compose(pose, rot, pos)
            if record:
                _copy_2d(pose, out[p, k + 1])
        if not record:
            _copy_2d(pose, out[p, 0])


def integrate_momentum(maps: np.ndarray, rates: np.ndarray, padded: int, mass: float,
                       steps: int, order: int, h: float, pose: np.ndarray, momentum: np.ndarray,
                       record: bool) -> np.ndarray:
    """:func:`integrate` for a system of non-zero momentum: Gauss collocation on SE(3).

    The base twist now depends on the attitude as well (``A_b xi = R^T h_sys - A_m theta_dot``:
    the momentum is fixed in the inertial frame, the map in the base frame), so ``g' = g xi``
    is no longer linear and the Magnus formula does not apply. Each step solves the s-stage
    Gauss-Legendre collocation in the Lie algebra (Munthe-Kaas) on the same nodes, s = 2 or 3
    for order 4 or 6: stage exponents ``Theta_i = h sum_j a_ij dexpinv(Theta_j, xi_j)``, each
    ``xi_j`` at the attitude ``R_k exp(Theta_j)``, by fixed-point iteration to
    :data:`COLLOCATION_TOLERANCE`; then ``g_{k+1} = g_k exp(h sum_j b_j dexpinv(Theta_j,
    xi_j))``. Its order is 2s, that of the Magnus step. Parameters as for :func:`integrate`,
    and ``momentum`` (6,): ``[P; L]`` in the inertial frame [kg m/s], [kg m^2/s] (L about the
    system centre of mass). Twin: :func:`planner.dynamics.rollout.reference_rollout`.
    """
    n_traj = rates.shape[0] // padded
    out = np.empty((n_traj, steps + 1 if record else 1, 3, 4))
    _integrate_momentum(kernel_array(maps), kernel_array(rates), float(mass), int(padded),
                        int(steps), int(order), float(h), kernel_array(pose),
                        kernel_array(np.asarray(momentum, dtype=float)), bool(record), out)
    return out


#: Fixed-point iterations of one collocation step end when no stage exponent moves by more than
#: this times max(1, its largest entry) [rad, m] (each iteration is a pass over the step's nodes,
#: no Pinocchio call).
COLLOCATION_TOLERANCE = 1e-15
#: Fixed-point iterations per step at most (the contraction factor is about h |omega| / 2).
COLLOCATION_ITERATIONS = 100
#: A step whose last iteration still moved a stage exponent by more than this (relative, as
#: :data:`COLLOCATION_TOLERANCE`) did not converge: its row's pose is NaN from there on (a plan
#: the search scores +inf and the resolution check flags), never a silently wrong one. Only steps
#: far too long for the base's rotation rate (h |omega| of order 1) get there.
COLLOCATION_FAILED = 1e-9
_S3 = math.sqrt(3.0)
_S15 = math.sqrt(15.0)
#: Gauss-Legendre tableaus (a_ij, b_j) of 2 and 3 stages: the nodes of the Magnus steps.
GAUSS_TABLEAU = {
    4: (np.array([[0.25, 0.25 - _S3 / 6.0], [0.25 + _S3 / 6.0, 0.25]]), np.array([0.5, 0.5])),
    6: (np.array([[5.0 / 36.0, 2.0 / 9.0 - _S15 / 15.0, 5.0 / 36.0 - _S15 / 30.0],
                  [5.0 / 36.0 + _S15 / 24.0, 2.0 / 9.0, 5.0 / 36.0 - _S15 / 24.0],
                  [5.0 / 36.0 + _S15 / 30.0, 2.0 / 9.0 + _S15 / 15.0, 5.0 / 36.0]]),
        np.array([5.0 / 18.0, 4.0 / 9.0, 5.0 / 18.0])),
}
_A4, _B4 = GAUSS_TABLEAU[4]
_A6, _B6 = GAUSS_TABLEAU[6]


@numba.njit(cache=CACHE)
def _integrate_momentum(maps, rates, mass, padded, steps, order, h, pose0, momentum, record,
                        out):  # pragma: no cover - compiled
    g = maps.shape[2]
    m = 2 if order == 4 else 3
    a = _A4 if m == 2 else _A6
    b = _B4 if m == 2 else _B6
    xi = np.empty((m, 6))
    stage = np.zeros((m, 6))
    last = np.zeros((m, 6))
    before = np.zeros((m, 6))
    derivative = np.empty((m, 6))
    work = np.empty((7, 6))
    omega = np.empty(6)
    rot = np.empty((3, 3))
    pos = np.empty(3)
    stage_rot = np.empty((3, 3))
    body = np.empty(6)
    pose = np.empty((3, 4))
    for p in range(out.shape[0]):
        _copy_2d(pose0, pose)
        if record:
            _copy_2d(pose, out[p, 0])
        for k in range(steps):
            # the start: the previous steps' stages, extrapolated linearly (an O(h^3) guess)
            for j in range(m):
                for c in range(6):
                    if k == 0:
                        stage[j, c] = 0.0
                    elif k == 1:
                        stage[j, c] = last[j, c]
                    else:
                        stage[j, c] = 2.0 * last[j, c] - before[j, c]
            change, scale = np.inf, 1.0
            for _ in range(COLLOCATION_ITERATIONS):
                for j in range(m):
                    node = p * padded + k * m + j
                    _exp_se3(stage[j], rot, pos)
                    for r in range(3):
                        for c in range(3):
                            stage_rot[r, c] = (pose[r, 0] * rot[0, c] + pose[r, 1] * rot[1, c]
                                               + pose[r, 2] * rot[2, c])
                    for r in range(3):  # R^T P, R^T L: the momentum in the stage's base axes
                        body[r] = (stage_rot[0, r] * momentum[0] + stage_rot[1, r] * momentum[1]
                                   + stage_rot[2, r] * momentum[2])
                        body[3 + r] = (stage_rot[0, r] * momentum[3]
                                       + stage_rot[1, r] * momentum[4]
                                       + stage_rot[2, r] * momentum[5])
                    _twist_momentum(maps, node // g, node % g, rates, node, mass, work, xi, j,
                                    body)
                    _dexpinv(stage[j], xi[j], work, derivative[j])
                change, scale = 0.0, 1.0
                for i in range(m):
                    for c in range(6):
                        acc = 0.0
                        for j in range(m):
                            acc += a[i, j] * derivative[j, c]
                        value = h * acc
                        change = max(change, abs(value - stage[i, c]))
                        scale = max(scale, abs(value))
                        stage[i, c] = value
                if change <= COLLOCATION_TOLERANCE * scale:
                    break
            for c in range(6):
                acc = 0.0
                for j in range(m):
                    acc += b[j] * derivative[j, c]
                omega[c] = h * acc
            if change > COLLOCATION_FAILED * scale:  # the iteration diverged: no pose
                omega[:] = np.nan
            _copy_2d(last, before)
            _copy_2d(stage, last)
            _exp_se3(omega, rot, pos)
            _compose(pose, rot, pos)
            if record:
                _copy_2d(pose, out[p, k + 1])
        if not record:
            _copy_2d(pose, out[p, 0])


@numba.njit(cache=CACHE)
def _dexpinv(theta, x, work, out):  # pragma: no cover - compiled
    """``x + [theta, x] / 2 + [theta, [theta, x]] / 12 - ad_theta^4 x / 720``, to ``out``.

    The inverse derivative of the exponential for ``g' = g x`` with ``g = g_k exp(theta)``
    (:func:`planner.dynamics.rollout.dexpinv_components`), to the order of the 3-stage method.
    """
    ad1, ad2, ad3, ad4 = work[1], work[2], work[3], work[4]
    _bracket(theta, x, ad1)
    _bracket(theta, ad1, ad2)
    _bracket(theta, ad2, ad3)
    _bracket(theta, ad3, ad4)
    for i in range(6):
        out[i] = x[i] + 0.5 * ad1[i] + ad2[i] / 12.0 - ad4[i] / 720.0


@numba.njit(cache=CACHE)
def _twist(maps, group, slot, rates, node, mass, work, xi, j):  # pragma: no cover - compiled
    """:func:`planner.dynamics.grouped.grouped_twists` for one state of a grouped map.

    Joint state ``node`` is slot ``slot`` of group ``group``; the twist goes to ``xi[j]``;
    ``work[0]`` is scratch space for ``A_m theta_dot``.
    """
    h = work[0]
    _joint_momentum(maps, group, slot, rates, node, h)
    _solve_twist(maps, group, slot, mass, h, xi, j)


@numba.njit(cache=CACHE)
def _joint_momentum(maps, group, slot, rates, node, h):  # pragma: no cover - compiled
    """``h = A_m theta_dot`` (6,) of one state of a grouped map."""
    for i in range(6):
        acc = 0.0
        for c in range(rates.shape[1]):
            acc += maps[group, i, slot, 6 + c] * rates[node, c]
        h[i] = acc


@numba.njit(cache=CACHE)
def _twist_momentum(maps, group, slot, rates, node, mass, work, xi, j,
                    body_momentum):  # pragma: no cover - compiled
    """:func:`_twist` with the system momentum ``[P; L]`` (base axes, L about the system CoM).

    As :func:`planner.dynamics.grouped.grouped_twists` with ``momentum``: ``A_g v = h_sys``, so
    ``h <- A_m theta_dot - [P; L + (M / m) P]`` (the map is about the group's CoM).
    """
    h = work[0]
    _joint_momentum(maps, group, slot, rates, node, h)
    p0, p1, p2 = body_momentum[0], body_momentum[1], body_momentum[2]
    for i in range(3):
        h[i] -= body_momentum[i]
        h[3 + i] -= body_momentum[3 + i] + (maps[group, 3 + i, slot, 0] * p0
                                           + maps[group, 3 + i, slot, 1] * p1
                                           + maps[group, 3 + i, slot, 2] * p2) / mass
    _solve_twist(maps, group, slot, mass, h, xi, j)


@numba.njit(cache=CACHE)
def _solve_twist(maps, group, slot, mass, h, xi, j):  # pragma: no cover - compiled
    """Solve ``A_b xi[j] = -h`` for one state of a grouped map (``h`` (6,) is read only)."""
    # the Schur complement S = I' - (M / m) L and the right-hand side h_ang - (M / m) h_lin
    m00 = maps[group, 3, slot, 0] / mass
    m01 = maps[group, 3, slot, 1] / mass
    m02 = maps[group, 3, slot, 2] / mass
    m10 = maps[group, 4, slot, 0] / mass
    m11 = maps[group, 4, slot, 1] / mass
    m12 = maps[group, 4, slot, 2] / mass
    m20 = maps[group, 5, slot, 0] / mass
    m21 = maps[group, 5, slot, 1] / mass
    m22 = maps[group, 5, slot, 2] / mass
    l00, l01, l02 = maps[group, 0, slot, 3], maps[group, 0, slot, 4], maps[group, 0, slot, 5]
    l10, l11, l12 = maps[group, 1, slot, 3], maps[group, 1, slot, 4], maps[group, 1, slot, 5]
    l20, l21, l22 = maps[group, 2, slot, 3], maps[group, 2, slot, 4], maps[group, 2, slot, 5]
    a00 = maps[group, 3, slot, 3] - (m00 * l00 + m01 * l10 + m02 * l20)
    a01 = maps[group, 3, slot, 4] - (m00 * l01 + m01 * l11 + m02 * l21)
    a02 = maps[group, 3, slot, 5] - (m00 * l02 + m01 * l12 + m02 * l22)
    a11 = maps[group, 4, slot, 4] - (m10 * l01 + m11 * l11 + m12 * l21)
    a12 = maps[group, 4, slot, 5] - (m10 * l02 + m11 * l12 + m12 * l22)
    a22 = maps[group, 5, slot, 5] - (m20 * l02 + m21 * l12 + m22 * l22)
    b0 = -(h[3] - (m00 * h[0] + m01 * h[1] + m02 * h[2]))
    b1 = -(h[4] - (m10 * h[0] + m11 * h[1] + m12 * h[2]))
    b2 = -(h[5] - (m20 * h[0] + m21 * h[1] + m22 * h[2]))
    w0, w1, w2 = _solve_symmetric3(a00, a01, a02, a11, a12, a22, b0, b1, b2)
    xi[j, 3], xi[j, 4], xi[j, 5] = w0, w1, w2
    xi[j, 0] = -(h[0] + (l00 * w0 + l01 * w1 + l02 * w2)) / mass
    xi[j, 1] = -(h[1] + (l10 * w0 + l11 * w1 + l12 * w2)) / mass
    xi[j, 2] = -(h[2] + (l20 * w0 + l21 * w1 + l22 * w2)) / mass


@numba.njit(cache=CACHE)
def _bracket(a, b, out):  # pragma: no cover - compiled
    """:func:`planner.core.lie.bracket_components` of two twists (6,)."""
    out[0] = (a[4] * b[2] - a[5] * b[1]) - (b[4] * a[2] - b[5] * a[1])
    out[1] = (a[5] * b[0] - a[3] * b[2]) - (b[5] * a[0] - b[3] * a[2])
    out[2] = (a[3] * b[1] - a[4] * b[0]) - (b[3] * a[1] - b[4] * a[0])
    out[3] = a[4] * b[5] - a[5] * b[4]
    out[4] = a[5] * b[3] - a[3] * b[5]
    out[5] = a[3] * b[4] - a[4] * b[3]


@numba.njit(cache=CACHE)
def _magnus4(xi, h, work, out):  # pragma: no cover - compiled
    """Order-4 Magnus exponent of one step (:func:`planner.dynamics.rollout.magnus_components`)."""
    c = work[0]
    _bracket(xi[0], xi[1], c)
    for i in range(6):
        out[i] = (0.5 * h) * (xi[0, i] + xi[1, i]) + (_SQRT3_12 * h * h) * c[i]


@numba.njit(cache=CACHE)
def _magnus6(xi, h, work, out):  # pragma: no cover - compiled
    """Order-6 Magnus exponent of one step (Blanes, Casas & Ros, 2000), as in the numpy one.

    ``work`` (7, 6) is scratch space.
    """
    b1, b2, b3, c1, c2, tmp, tmp2 = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    for i in range(6):  # the formula for Y' = A Y applied to -A, negated
        a1, a2, a3 = -xi[0, i], -xi[1, i], -xi[2, i]
        b1[i] = h * a2
        b2[i] = (_SQRT15 * h / 3.0) * (a3 - a1)
        b3[i] = (10.0 * h / 3.0) * (a3 - 2.0 * a2 + a1)
    _bracket(b1, b2, c1)
    for i in range(6):
        tmp[i] = 2.0 * b3[i] + c1[i]
    _bracket(b1, tmp, c2)
    for i in range(6):
        c2[i] = -(1.0 / 60.0) * c2[i]
        tmp[i] = -20.0 * b1[i] - b3[i] + c1[i]
        tmp2[i] = b2[i] + c2[i]
    _bracket(tmp, tmp2, c1)
    for i in range(6):
        out[i] = -(b1[i] + b3[i] / 12.0 + (1.0 / 240.0) * c1[i])


@numba.njit(cache=CACHE)
def _exp_se3(xi, rot, pos):  # pragma: no cover - compiled
    """:func:`planner.core.lie.exp_se3_components` of one twist (Rodrigues, Taylor below 1e-4)."""
    v0, v1, v2, w0, w1, w2 = xi[0], xi[1], xi[2], xi[3], xi[4], xi[5]
    th2 = w0 * w0 + w1 * w1 + w2 * w2
    th = np.sqrt(th2)
    if th < 1e-4:
        a = 1.0 - th2 / 6.0 + th2 ** 2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 ** 2 / 720.0
        c = 1.0 / 6.0 - th2 / 120.0 + th2 ** 2 / 5040.0
    else:
        sin, cos = np.sin(th), np.cos(th)
        a, b, c = sin / th, (1.0 - cos) / th ** 2, (th - sin) / th ** 3
    bw0, bw1, bw2 = b * w0, b * w1, b * w2
    aw0, aw1, aw2 = a * w0, a * w1, a * w2
    diag = 1.0 - b * th2
    rot[0, 0], rot[1, 1], rot[2, 2] = diag + bw0 * w0, diag + bw1 * w1, diag + bw2 * w2
    rot[0, 1], rot[1, 0] = bw0 * w1 - aw2, bw0 * w1 + aw2
    rot[0, 2], rot[2, 0] = bw0 * w2 + aw1, bw0 * w2 - aw1
    rot[1, 2], rot[2, 1] = bw1 * w2 - aw0, bw1 * w2 + aw0
    wv = c * (w0 * v0 + w1 * v1 + w2 * v2)
    cth2 = 1.0 - c * th2
    pos[0] = cth2 * v0 + (bw1 * v2 - bw2 * v1) + wv * w0
    pos[1] = cth2 * v1 + (bw2 * v0 - bw0 * v2) + wv * w1
    pos[2] = cth2 * v2 + (bw0 * v1 - bw1 * v0) + wv * w2


@numba.njit(cache=CACHE)
def _copy_2d(source, target):  # pragma: no cover - compiled
    """``target[:] = source`` for two 2-D arrays of one shape, as a loop.

    numba compiles an array-to-array assignment with its shape check, whose error message
    brings in the whole of numba's string formatting: about as long to compile as the rest of
    the kernel. A loop has no such check.
    """
    for i in range(source.shape[0]):
        for j in range(source.shape[1]):
            target[i, j] = source[i, j]


@numba.njit(cache=CACHE)
def _compose(pose, rot, pos):  # pragma: no cover - compiled
    """``[R | p] <- [R dR | p + R dp]`` in place."""
    for i in range(3):
        r0, r1, r2 = pose[i, 0], pose[i, 1], pose[i, 2]
        pose[i, 3] = r0 * pos[0] + r1 * pos[1] + r2 * pos[2] + pose[i, 3]
        for col in range(3):
            pose[i, col] = r0 * rot[0, col] + r1 * rot[1, col] + r2 * rot[2, col]
