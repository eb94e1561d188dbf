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

from planner.core.errors import TaskError
from planner.problem.limits import law_peaks
from planner.problem.task import DEFAULT_DURATION, UNIFORM_MINIMUM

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


#: Grid intervals of the TOPP-RA retiming (uniform in the path parameter s).
TOPPRA_INTERVALS = 1000
#: Relative margin TOPP-RA keeps inside every limit: its constraints hold at the grid points,
#: and between them the peaks rise by O(1 / N^2); what remains over after the margin is taken
#: out by a uniform slow-down of the law (:func:`time_optimal`).
TOPPRA_MARGIN = 1e-4


class _Path:
    """The path of ``shape`` as a TOPP-RA geometric path on s in [0, 1] (duck-typed)."""

    def __init__(self, family, shape, theta_final):
        self.unit = family.with_endpoints(family.theta_initial, family.theta_final, 1.0)
        self.shape = np.reshape(shape, (1, -1))
        self.end = None if theta_final is None else np.reshape(theta_final, (1, -1))

    @property
    def dof(self) -> int:
        return self.unit.n_joints

    @property
    def path_interval(self):
        return np.array([0.0, 1.0])

    def __call__(self, s, order: int = 0):
        scalar = np.ndim(s) == 0
        out = self.unit.evaluate(self.shape, np.atleast_1d(np.asarray(s, float)),
                                 derivatives=order, theta_final=self.end)[order][0]
        return out[0] if scalar else out


def dense_peak_ratio(family, shape, theta_final, retiming, rate_limit, acceleration_limit):
    """Largest |rate| / limit and |acceleration| / limit of the retimed path, maximized densely.

    :func:`planner.problem.limits.law_peaks`: the peaks the saved plan's limit check reports.
    """
    rate, _, acc, _ = law_peaks(family, shape, theta_final, retiming)
    return (float(np.max(rate / np.asarray(rate_limit, float))),
            float(np.max(acc / np.asarray(acceleration_limit, float))))


def time_optimal(family, shape, rate_limit, acceleration_limit, theta_final=None,
                 intervals: int = TOPPRA_INTERVALS):
    """The time-optimal law (:class:`~planner.paths.retiming.Retiming`) of the path ``shape``.

    TOPP-RA (Pham and Pham 2018, PyPI ``toppra``) on ``intervals`` uniform intervals of s,
    with the per-joint rate and acceleration limits times ``1 - TOPPRA_MARGIN`` (acceleration
    constraints by interpolation), rest to rest. The law's peaks are then maximized densely
    (:func:`dense_peak_ratio`, the saved plan's own check); if one between grid points is over
    its limit the law is slowed down uniformly (every time times
    ``max(rate ratio, sqrt(acceleration ratio))``), so that none is.
    """
    import toppra
    import toppra.algorithm
    import toppra.constraint

    from planner.paths.retiming import Retiming

    n = family.n_joints
    keep = 1.0 - TOPPRA_MARGIN
    vlim = np.broadcast_to(np.asarray(rate_limit, float), (n,)) * keep
    alim = np.broadcast_to(np.asarray(acceleration_limit, float), (n,)) * keep
    toppra.setup_logging("WARNING")
    constraints = [toppra.constraint.JointVelocityConstraint(np.column_stack([-vlim, vlim])),
                   toppra.constraint.JointAccelerationConstraint(
                       np.column_stack([-alim, alim]),
                       discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)]
    grid = np.linspace(0.0, 1.0, intervals + 1)
    algo = toppra.algorithm.TOPPRA(constraints, _Path(family, shape, theta_final),
                                   gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = algo.compute_parameterization(0.0, 0.0)[:3]
    if sd is None or not np.all(np.isfinite(sd)):
        raise TaskError("TOPP-RA found no time law of the path within the limits "
                        f"({algo.problem_data.return_code})")
    sd = np.asarray(sd, dtype=float)
    law = Retiming(grid, np.maximum(sd, 0.0))
    rate, acc = dense_peak_ratio(family, shape, theta_final, law, rate_limit,
                                 acceleration_limit)
    factor = max(rate, np.sqrt(acc))
    return law.scaled(factor * (1.0 + 1e-12)) if factor > 1.0 else law


def retime(problem, x, theta_final=None) -> tuple:
    """``(problem, retiming)``: the plan ``x`` at its least t_f, as its minimum-time mode asks.

    The one place ``[task] duration = "min"`` / ``"min-uniform"`` is acted on
    (``problem.minimum_time``, :data:`planner.problem.task.MINIMUM_TIME`):

    - ``"min"``: the problem unchanged (the nominal duration, F as searched) and the
      time-optimal law along the path (:func:`time_optimal`);
    - ``"min-uniform"``: the problem at the uniform t_min (:func:`at_minimum_time`), no law;
    - None: both unchanged, no law.
    """
    mode = problem.minimum_time
    if mode is None:
        return problem, None
    if mode == UNIFORM_MINIMUM:
        return at_minimum_time(problem, x, theta_final)[0], None
    if theta_final is None:
        theta_final = problem.evaluate(np.reshape(x, (1, -1))).theta_final[0]
    shape = np.asarray(x, dtype=float)[:problem.shape_dimension]
    return problem, time_optimal(problem.trajectory, shape, problem.task.rate_limit,
                                 problem.task.acceleration_limit, theta_final)
