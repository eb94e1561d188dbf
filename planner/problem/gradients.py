"""Gradients of F and of the final base pose with respect to the path variables.

The rollout quantities of the local stages and their Jacobians: the variables are the
path variables ``y = [shape (m), Theta_d (n)]``; with Theta_d given, the final base pose and F
are smooth functions of y (the reach iteration that maps the swarm's seed to Theta_d is left
out). A whole Jacobian is one call of
:meth:`planner.problem.problem.PlanningProblem.evaluate_path` with 2D + 1 rows (central
differences) or D + 1 (forward): measured by ``python -m bench.gradients``, a central-difference
gradient costs a few evaluations' time, not 2D + 1, which is why no forward sensitivity through
the Magnus steps is written here (docs/attitude.md).
"""

from __future__ import annotations

import numpy as np

# the differences themselves, also the names planner.gradients had before the subpackages
from planner.core.numdiff import (  # noqa: F401
    CENTRAL_STEP,
    FORWARD_STEP,
    Jacobian,
    central_differences,
    forward_differences,
)

#: Columns of :func:`path_outputs`.
OUTPUTS = ("F", "dq_x", "dq_y", "dq_z", "base_x", "base_y", "base_z", "ee_x", "ee_y", "ee_z")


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
