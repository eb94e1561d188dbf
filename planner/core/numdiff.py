"""Numerical differentiation in batches, and the value-at-the-last-point cache of the local stages.

Every finite difference of the planner is here: :func:`central_differences` and
:func:`forward_differences` evaluate a whole Jacobian of a batched function ``(P, D) -> (P, k)``
in one call (the rollout, the swarm's objective and the peak bounds are all batched, so a
Jacobian costs one batch, not D + 1 calls), with the steps of :func:`difference_steps`.
:class:`LastPoint` keeps a function's value and Jacobian at the last point a solver asked for
(SLSQP asks for the objective, the constraints and their Jacobians at one point in separate
calls), so each is computed once. Their users: the local stages :mod:`planner.solve.refine`
(forward differences, SLSQP) and :mod:`planner.solve.attitude` (central differences, SLSQP) and
the optimizers' polish :mod:`planner.optimizers.polish` (forward differences, L-BFGS-B).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Relative central-difference step (of max(|y|, 1)): about the cube root of the rounding.
CENTRAL_STEP = 6e-6
#: Relative forward-difference step (of max(|y|, 1)): about the square root of the rounding.
FORWARD_STEP = 1e-7


@dataclass(frozen=True, eq=False)
class Jacobian:
    """A function's value and Jacobian at one point.

    Attributes
    ----------
    value : ndarray (k,)
        The function at y.
    matrix : ndarray (k, D)
        ``d value / d y``, C-contiguous: each row (a gradient) is a contiguous array, which
        scipy's SLSQP needs (scipy 1.17 reads a strided gradient as if it were contiguous, so a
        row of a transposed matrix handed to it is a wrong gradient).
    rows : int
        Rows the function was evaluated on (one batch).
    """

    value: np.ndarray
    matrix: np.ndarray
    rows: int


def difference_steps(y: np.ndarray, relative: float, floor=1.0, upper=None) -> np.ndarray:
    """The step along each axis: ``relative * max(|y|, floor)``, inwards at ``upper``.

    Parameters
    ----------
    y : ndarray (D,)
        The point.
    relative : float
        The step relative to ``max(|y|, floor)``.
    floor : float or ndarray (D,)
        The least scale of a step (1 for the path variables, the box width in the polish).
    upper : ndarray (D,), optional
        Where given, a step that would end past it is taken inwards (``-h``).
    """
    h = relative * np.maximum(np.abs(y), floor)
    return h if upper is None else np.where(y + h <= upper, h, -h)


def central_differences(function, y, relative_step: float = CENTRAL_STEP, lower=None,
                        upper=None) -> Jacobian:
    """Value and Jacobian of ``function`` ((P, D) -> (P, k)) at y, in one batch of 2D + 1 rows.

    Error O(h^2) in the step h = ``relative_step`` max(|y_i|, 1), plus rounding O(eps / h).
    With ``lower`` / ``upper`` (D,) no row leaves the box: a variable within h of a bound is
    differenced one-sided, inwards, to the same order (``(-3 f(y) + 4 f(y + a) - f(y + 2a))
    / 2a``, a = -h at the upper bound, +h at the lower), in the same 2D + 1 rows. The local
    stages need it: the paper family's Theta_d is ``D2 + D1 sin s`` and has no value past a
    joint limit (NaN), and SLSQP drives Theta_d onto its limit (paper case: the last joint at
    +pi), where a central step would leave the box.
    """
    y = np.asarray(y, dtype=float).reshape(-1)
    h = difference_steps(y, relative_step)
    up = np.zeros(y.size, bool) if upper is None else y + h > np.asarray(upper, float)
    down = np.zeros(y.size, bool) if lower is None else y - h < np.asarray(lower, float)
    down &= ~up
    side = up | down
    first = np.where(up, -h, h)
    second = np.where(up, -2.0 * h, np.where(down, 2.0 * h, -h))
    rows = np.vstack([y[None], y + np.diag(first), y + np.diag(second)])
    values = np.asarray(function(rows), dtype=float).reshape(rows.shape[0], -1)
    d = y.size
    f0, fa, fb = values[0], values[1:d + 1], values[d + 1:]
    slope = (fa - fb) / (2.0 * h[:, None])
    if side.any():
        one_sided = (4.0 * fa[side] - 3.0 * f0[None] - fb[side]) / (2.0 * first[side, None])
        slope[side] = one_sided
    return Jacobian(value=values[0], matrix=np.ascontiguousarray(slope.T), rows=rows.shape[0])


def forward_differences(function, y, relative_step: float = FORWARD_STEP, value=None,
                        steps=None) -> Jacobian:
    """Value and Jacobian of ``function`` at y from D + 1 rows (error O(h) + O(eps / h)).

    ``steps`` (D,) replace :func:`difference_steps` of ``relative_step`` (signed: a negative
    step differences backwards). With ``value`` (the function at y, known) only the D stepped
    rows are evaluated, in one batch, and ``rows`` is D.
    """
    y = np.asarray(y, dtype=float).reshape(-1)
    h = difference_steps(y, relative_step) if steps is None else np.asarray(steps, float)
    if value is None:
        rows = np.vstack([y[None], y + np.diag(h)])
        values = np.asarray(function(rows), dtype=float).reshape(rows.shape[0], -1)
        f0, fa = values[0], values[1:]
    else:
        rows = y + np.diag(h)
        fa = np.asarray(function(rows), dtype=float).reshape(rows.shape[0], -1)
        f0 = np.asarray(value, dtype=float).reshape(-1)
    slope = (fa - f0) / h[:, None]
    return Jacobian(value=f0, matrix=np.ascontiguousarray(slope.T), rows=rows.shape[0])


class LastPoint:
    """A batched function's value and finite-difference Jacobian at the last point asked.

    A solver asks for a function's value and Jacobian at one point in separate calls, and for
    several functions sharing one evaluation (F and the constraints): each is computed once
    per point, and a new point forgets the old one (so the memory stays one point).

    Parameters
    ----------
    function : callable
        ``(P, D) -> (P, k)``, batched: the Jacobian's rows are one call of it.
    method : {"central", "forward"}
        :func:`central_differences` (2D + 1 rows; their first row is the value, which it then
        keeps) or :func:`forward_differences` (D rows beside the value, asked first).
    lower, upper : ndarray (D,), optional
        The box no central-difference row leaves (see :func:`central_differences`).
    single : callable, optional
        Evaluates lone points (a value) instead of ``function``: e.g. in this process while
        ``function`` sends its batches to a worker pool (the values are the same either way).
    relative_step : float, optional
        The relative step (:data:`CENTRAL_STEP` or :data:`FORWARD_STEP` by default).

    Attributes
    ----------
    rows : int
        Rows evaluated so far (values and Jacobians).
    """

    def __init__(self, function, method: str = "central", lower=None, upper=None, single=None,
                 relative_step: float | None = None):
        if method not in ("central", "forward"):
            raise ValueError(f"method must be 'central' or 'forward', got {method!r}")
        self.function, self.method, self.lower, self.upper = function, method, lower, upper
        self.single = function if single is None else single
        self.relative_step = relative_step if relative_step is not None else (
            CENTRAL_STEP if method == "central" else FORWARD_STEP)
        self.rows = 0
        self._value = self._jacobian = (None, None)

    def value(self, y: np.ndarray) -> np.ndarray:
        """The function at y (k,), one row."""
        key = y.tobytes()
        if self._value[0] != key:
            self._value = (key, self.single(y[None])[0])
            self.rows += 1
        return self._value[1]

    def jacobian(self, y: np.ndarray) -> np.ndarray:
        """Its Jacobian at y (k, D), one batch."""
        key = y.tobytes()
        if self._jacobian[0] != key:
            if self.method == "central":
                jac = central_differences(self.function, y, self.relative_step,
                                          lower=self.lower, upper=self.upper)
                self._value = (key, jac.value)
            else:
                jac = forward_differences(self.function, y, self.relative_step,
                                          value=self.value(y))
            self._jacobian = (key, jac.matrix)
            self.rows += jac.rows
        return self._jacobian[1]

