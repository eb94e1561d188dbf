"""A clamped B-spline per joint: ``[trajectory] kind = "bspline"``, K free control points each.

Joint i follows ``theta_i(t) = sum_j c_ij N_j(t / t_f)`` with the N = K + 6 B-spline basis
functions ``N_j`` of degree 5 on the clamped uniform knot vector of [0, 1] (K interior knots),
so the acceleration is continuous (the spline is C^4 across knots). Rest to rest is built in:
the first three control points are ``theta_initial`` and the last three ``theta_final`` (a
clamped spline's first and second derivatives at an end depend only on the three control points
there, so rate and acceleration vanish at t = 0 and t = t_f). The shape is the K interior control
points of every joint, ``x = [c_1,3 .. c_1,K+2, c_2,3, ...]`` [rad], joint angles rather than
offsets from a line: the curve lies in the convex hull of its control points, so the box
``shape_box`` = the joint limits keeps every member within the limits whatever Theta_d (exact
reach moves only the three end points of each joint), and ``neutral_shape`` is the straight line
(all interior points on the segment from theta_initial to theta_final).

Peak bounds come from the same hull: the derivative of a B-spline is a B-spline of one degree
less whose control points are differences of the c_j (:func:`derivative_matrix`), so
``max_j |d_j| / t_f`` bounds ``|theta_dot|`` at every t (and ``t_f^-2`` the second differences
``|theta_ddot|``). Knot insertion (:func:`peak_matrix`, each span split in
:data:`PEAK_SPLIT`) brings those control points within a few percent of the curve: the bounds are
one matrix product per order, linear in the shape.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from planner.core.errors import TaskError
from planner.paths.family import TrajectoryFamily, register_family

#: Degree of the splines (5: continuous acceleration and jerk).
DEGREE = 5
#: Control points fixed at each end (value, rate and acceleration of rest-to-rest motion).
FIXED = 3
#: Default free control points per joint (docs/attitude.md: attitude vs K).
DEFAULT_CONTROL_POINTS = 4
#: Each knot span split in this many for the peak bounds (the hull tightens as its square).
PEAK_SPLIT = 8


@functools.lru_cache(maxsize=16)
def knot_vector(control_points: int) -> np.ndarray:
    """Clamped uniform knots on [0, 1] for ``control_points`` free (K + 6 in all) points."""
    interior = np.linspace(0.0, 1.0, control_points + 2)[1:-1]
    knots = np.concatenate([np.zeros(DEGREE + 1), interior, np.ones(DEGREE + 1)])
    knots.flags.writeable = False
    return knots


@functools.lru_cache(maxsize=16)
def derivative_matrix(control_points: int, order: int) -> np.ndarray:
    """``D`` (N - order, N): control points of the ``order``-th tau-derivative = ``D @ c``.

    One derivative of a degree-p spline on knots u has control points
    ``p (c_{j+1} - c_j) / (u_{j+p+1} - u_{j+1})`` on the knots ``u[1:-1]``.
    """
    knots = knot_vector(control_points)
    n_points = control_points + 2 * FIXED
    matrix = np.eye(n_points)
    for level in range(order):
        p = DEGREE - level
        u = knots[level:len(knots) - level]
        rows = matrix.shape[0] - 1
        span = u[p + 1:p + 1 + rows] - u[1:1 + rows]
        step = (matrix[1:] - matrix[:-1]) * (p / span)[:, None]
        matrix = step
    matrix.flags.writeable = False
    return matrix


@functools.lru_cache(maxsize=16)
def peak_matrix(control_points: int, order: int, split: int = PEAK_SPLIT) -> np.ndarray:
    """``R D`` (M, N): control points of the ``order``-th derivative on refined knots.

    :func:`derivative_matrix` gives the derivative's control points on its own knots; every
    knot span split into ``split`` equal pieces (knot insertion) gives the same spline with
    more control points, closer to the curve (O(1/split^2)): their largest magnitude still
    bounds the peak, more tightly. ``R`` is found by interpolation at the refined Greville
    abscissae, exact since the refined space contains the coarse one.
    """
    p = DEGREE - order
    coarse = knot_vector(control_points)[order:len(knot_vector(control_points)) - order]
    breaks = np.unique(coarse)
    fine_breaks = np.unique(np.concatenate(
        [np.linspace(a, b, split + 1) for a, b in zip(breaks[:-1], breaks[1:])]))
    fine = np.concatenate([np.zeros(p), fine_breaks, np.ones(p)])
    n_fine = len(fine) - p - 1
    greville = np.array([fine[j + 1:j + p + 1].mean() for j in range(n_fine)])
    collocation = BSpline(fine, np.eye(n_fine), p)(greville)  # (G, n_fine)
    values = BSpline(coarse, np.eye(len(coarse) - p - 1), p)(greville)  # (G, n_coarse)
    refine = np.linalg.solve(collocation, values)
    matrix = refine @ derivative_matrix(control_points, order)
    matrix.flags.writeable = False
    return matrix


@functools.lru_cache(maxsize=32)
def _tables_cached(t_bytes: bytes, duration: float, derivatives: int,
                   control_points: int) -> tuple:
    tau = np.clip(np.frombuffer(t_bytes, dtype=float) / duration, 0.0, 1.0)
    n_points = control_points + 2 * FIXED
    spline = BSpline(knot_vector(control_points), np.eye(n_points), DEGREE, extrapolate=False)
    tables = []
    for order in range(derivatives + 1):
        basis = (spline if order == 0 else spline.derivative(order))(tau).T / duration ** order
        basis = np.nan_to_num(basis)  # (N, T)
        table = np.stack([basis[:FIXED].sum(axis=0), basis[-FIXED:].sum(axis=0)])
        tables.append((table, np.ascontiguousarray(basis[FIXED:-FIXED])))
        table.flags.writeable = False
        tables[-1][1].flags.writeable = False
    return tuple(tables)


def basis_tables(t, duration: float, derivatives: int, control_points: int) -> tuple:
    """Per derivative order: ``(ends (2, T), free (K, T))`` basis tables at times ``t`` [s].

    ``ends`` are the summed basis functions of the three start and three end control points,
    ``free`` those of the K interior ones; entry k is the k-th derivative in t [1/s^k]. Cached
    by time grid, as the optimizer evaluates the same times over and over.
    """
    t = np.ascontiguousarray(np.asarray(t, dtype=float).reshape(-1))
    return _tables_cached(t.tobytes(), float(duration), int(derivatives), int(control_points))


@register_family
@dataclass(frozen=True, eq=False)
class BSplineFamily(TrajectoryFamily):
    """Clamped degree-5 B-splines with ``control_points`` free control points per joint.

    Attributes
    ----------
    control_points : int
        K, the free (interior) control points of each joint; the shape has n K values [rad].
    """

    kind = "bspline"

    control_points: int = DEFAULT_CONTROL_POINTS

    def __post_init__(self):
        super().__post_init__()
        k = self.control_points
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= 64:
            raise TaskError(f"control_points must be an integer between 1 and 64, got {k!r}")
        object.__setattr__(self, "control_points", int(k))

    @property
    def dimension(self) -> int:
        """Size n K of the shape."""
        return self.n_joints * self.control_points

    def _ends(self, rows: int, theta_final) -> tuple:
        """Start and end joint angles, each broadcast to (rows, n)."""
        end = self.theta_final if theta_final is None else np.asarray(theta_final, float)
        shape = (rows, self.n_joints)
        return np.broadcast_to(self.theta_initial, shape), np.broadcast_to(end, shape)

    def control_polygon(self, x, theta_final=None) -> np.ndarray:
        """All N = K + 6 control points (P, n, N) of shapes ``x`` [rad]."""
        x = self.checked(x)
        start, end = self._ends(x.shape[0], theta_final)
        free = x.reshape(x.shape[0], self.n_joints, self.control_points)
        fixed = (x.shape[0], self.n_joints, FIXED)
        return np.concatenate([np.broadcast_to(start[..., None], fixed), free,
                               np.broadcast_to(end[..., None], fixed)], axis=-1)

    def evaluate_by_joint(self, x, t, derivatives: int = 2, theta_final=None) -> tuple:
        """Angles, rates, accelerations (P, n, T): the control points times tabulated bases."""
        x = self.checked(x)
        start, end = self._ends(x.shape[0], theta_final)
        free = x.reshape(x.shape[0], self.n_joints, self.control_points)
        out = []
        for ends, basis in basis_tables(t, self.duration, derivatives, self.control_points):
            value = start[..., None] * ends[0] + end[..., None] * ends[1] + free @ basis
            out.append(np.ascontiguousarray(value))
        return tuple(out)

    def peak_derivative_bounds(self, x, theta_final=None) -> tuple:
        """``max |derivative control point|`` / t_f^k (refined): >= the peak rate, acceleration.

        Returns two arrays (P, n) [rad/s], [rad/s^2], inflated by a relative 1e-12 so that
        they also bound what :meth:`evaluate` computes, rounding included.
        """
        c = self.control_polygon(x, theta_final)
        inflate = 1.0 + 1e-12
        bounds = []
        for order in (1, 2):
            d = c @ peak_matrix(self.control_points, order).T
            bounds.append(np.abs(d).max(axis=-1) * inflate / self.duration ** order)
        return tuple(bounds)

    def shape_box(self, search_bound: float) -> tuple:
        """The joint limits for every control point (``[search] bound`` does not apply).

        Within it the whole path stays within the limits (convex hull of the control points).
        """
        k = self.control_points
        return np.repeat(self.lower, k), np.repeat(self.upper, k)

    def neutral_shape(self) -> np.ndarray:
        """The straight line: interior points evenly on [theta_initial, theta_final]."""
        fraction = np.linspace(0.0, 1.0, self.control_points + 2)[1:-1]
        line = self.theta_initial[:, None] + np.outer(self.theta_final - self.theta_initial,
                                                      fraction)
        return line.reshape(-1)

    def from_coefficients(self, coefficients) -> np.ndarray:
        """The shape from control-point angles [rad], checked to be finite, of the right size."""
        return self.checked_coefficients(coefficients, "control points",
                                         str(self.control_points))
