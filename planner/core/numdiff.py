"""Gradients of the final base pose and of F by batched finite differences through the rollout.

The variables are the path variables ``y = [shape (m), Theta_d (n)]`` of the local stages
(:mod:`planner.solve.refine`, :mod:`planner.solve.attitude`): with Theta_d given, the final base pose and F
are smooth functions of y (the reach iteration that maps the swarm's seed to Theta_d is left
out). The rollout is batched, so a whole Jacobian is one call of
:meth:`planner.problem.problem.PlanningProblem.evaluate_path` with 2D + 1 rows (central differences)
or D + 1 (forward): measured by ``python -m bench.gradients``, a central-difference gradient
costs a few evaluations' time, not 2D + 1, which is why no forward sensitivity through the
Magnus steps is written here (docs/attitude.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Relative central-difference step (of max(|y|, 1)): about the cube root of the rounding.
CENTRAL_STEP = 6e-6
#: Relative forward-difference step (of max(|y|, 1)): about the square root of the rounding.
FORWARD_STEP = 1e-7
#: Columns of :func:`path_outputs`.
OUTPUTS = ("F", "dq_x", "dq_y", "dq_z", "base_x", "base_y", "base_z", "ee_x", "ee_y", "ee_z")


@dataclass(frozen=True, eq=False)
class Jacobian:
    """A function's value and Jacobian at one point.

    Attributes
    ----------
    value : ndarray (k,)
        The function at y.
    matrix : ndarray (k, D)
        ``d value / d y``.
    rows : int
        Rows the function was evaluated on (one batch).
    """

    value: np.ndarray
    matrix: np.ndarray
    rows: int


def _steps(y: np.ndarray, relative: float) -> np.ndarray:
    return relative * np.maximum(np.abs(y), 1.0)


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
    h = _steps(y, relative_step)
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
    return Jacobian(value=values[0], matrix=slope.T, rows=rows.shape[0])


def forward_differences(function, y, relative_step: float = FORWARD_STEP) -> Jacobian:
    """Value and Jacobian of ``function`` at y from D + 1 rows (error O(h) + O(eps / h))."""
    y = np.asarray(y, dtype=float).reshape(-1)
    h = _steps(y, relative_step)
    rows = np.vstack([y[None], y + np.diag(h)])
    values = np.asarray(function(rows), dtype=float).reshape(rows.shape[0], -1)
    slope = (values[1:] - values[0]) / h[:, None]
    return Jacobian(value=values[0], matrix=slope.T, rows=rows.shape[0])


def path_outputs(problem, y) -> np.ndarray:
    """``[F, dq (3), base position (3), ee - target (3)]`` (P, 10) of rows y = [shape, Theta_d].

    ``dq`` is the vector part of the attitude error quaternion of eq. (3.15) (so the final
    attitude change phi has ``||dq|| = sin(phi / 2)``), the base position is at t_f [m] and
    the end-effector residual is measured from it (zero without a target position).
    """
    y = np.atleast_2d(np.asarray(y, dtype=float))
    m = problem.shape_dimension
    ev = problem.evaluate_path(y[:, :m], y[:, m:])
    out = np.zeros((y.shape[0], len(OUTPUTS)))
    out[:, 0] = ev.fitness
    out[:, 1:4] = ev.quaternion_error[:, 1:]
    out[:, 4:7] = ev.base_position
    if problem.task.target_position is not None:
        out[:, 7:] = problem.ee_residual(ev.base_rotation, ev.base_position, y[:, m:])
    return out


def path_jacobian(problem, y, relative_step: float = CENTRAL_STEP) -> Jacobian:
    """:func:`path_outputs` and its Jacobian (10, m + n) at y, by central differences."""
    return central_differences(lambda rows: path_outputs(problem, rows), y, relative_step)


def fitness_gradient(problem, y) -> tuple:
    """``(F, dF/dy (m + n,))`` at y = [shape, Theta_d]."""
    jac = path_jacobian(problem, y)
    return float(jac.value[0]), jac.matrix[0]


def pose_jacobian(problem, y) -> Jacobian:
    """The final base pose ``[dq (3), position (3)]`` and its Jacobian (6, m + n) at y."""
    jac = path_jacobian(problem, y)
    return Jacobian(value=jac.value[1:7], matrix=jac.matrix[1:7], rows=jac.rows)
