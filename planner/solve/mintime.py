"""Minimum time: ``[task] duration = "min"``, the least t_f at which a plan fits the limits.

A path of a family is fixed by its shape in normalized time ``tau = t / t_f`` (the paper's
normalized coefficients, the B-spline control points): at another t_f the arm passes through
the same joint states, only faster or slower. The base motion of a free-floating arm depends on
the path, not on the speed (momentum conservation makes the coupling a relation between joint
and base *displacements*), so the disturbance does not depend on t_f, while the peak rates
scale as 1 / t_f and the accelerations as 1 / t_f^2. With ``R_i`` and ``A_i`` the peak
``|d theta_i / d tau|`` and ``|d^2 theta_i / d tau^2|`` (on :data:`SAMPLES` times)::

    t_min = max_i max(R_i / rate_limit_i, sqrt(A_i / acceleration_limit_i))

in closed form (times 1 + :data:`MARGIN`): at t_min one joint's rate or acceleration is at its
limit, and none above.
The planner searches at the nominal :data:`NOMINAL_DURATION` (the limits there rarely bind),
then :func:`at_minimum_time` retimes the plan.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from planner.problem.task import DEFAULT_DURATION

#: Duration the search runs at when ``duration = "min"`` [s]
#: (planner.config.files.MINIMUM_DURATION).
NOMINAL_DURATION = DEFAULT_DURATION
#: Uniform samples of normalized time on which the peaks are taken (the peak between two
#: samples exceeds the sampled one by O(1 / SAMPLES^2): measured up to 1.1e-6 relative).
SAMPLES = 4001
#: Relative margin on t_min covering the peaks between samples (the plan stays this close to
#: touching its limit).
MARGIN = 1e-4


def normalized_peaks(family, shape, theta_final=None) -> tuple:
    """Peak ``|d theta / d tau|`` and ``|d^2 theta / d tau^2|`` per joint (n,) each of a path."""
    unit = family.with_endpoints(family.theta_initial, family.theta_final, duration=1.0)
    tau = np.linspace(0.0, 1.0, SAMPLES)
    end = None if theta_final is None else np.reshape(theta_final, (1, -1))
    _, rate, acc = unit.evaluate(np.reshape(shape, (1, -1)), tau, 2, theta_final=end)
    return np.abs(rate[0]).max(axis=0), np.abs(acc[0]).max(axis=0)


def minimum_duration(family, shape, rate_limit, acceleration_limit, theta_final=None) -> float:
    """t_min [s] of the path ``shape`` (closed form, see the module docstring)."""
    rate, acc = normalized_peaks(family, shape, theta_final)
    return float(max(np.max(rate / np.asarray(rate_limit, float)),
                     np.sqrt(np.max(acc / np.asarray(acceleration_limit, float))))) * (1 + MARGIN)


def retimed(problem, duration: float):
    """The same problem with t_f = ``duration`` (task and trajectory family)."""
    task = dataclasses.replace(problem.task, duration=float(duration))
    family = problem.trajectory.with_endpoints(problem.trajectory.theta_initial,
                                               problem.trajectory.theta_final, duration)
    return dataclasses.replace(problem, task=task, trajectory=family)


def at_minimum_time(problem, x, theta_final=None):
    """``(problem at t_min, t_min)`` for the plan ``x`` (its Theta_d ``theta_final``).

    The decision vector is unchanged: in normalized time it is the same path.
    """
    if theta_final is None:
        theta_final = problem.evaluate(np.reshape(x, (1, -1))).theta_final[0]
    shape = np.asarray(x, dtype=float)[:problem.shape_dimension]
    t_min = minimum_duration(problem.trajectory, shape, problem.task.rate_limit,
                             problem.task.acceleration_limit, theta_final)
    return retimed(problem, t_min), t_min
