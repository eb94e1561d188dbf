"""The ranges numbers can live in, checked where they enter the planner.

A number that passes a type check can still break the computation later: a duration of 1e300 s
overflows ``t_f**7``, 1e7 Magnus steps need about 134 GiB, a search bound of 1e300 rad or joint
limits of +-1e300 make every rollout non-finite. The limits below are far outside any sensible
value but inside what float arithmetic and memory can carry; each check raises a one-line
:class:`PlannerError` subclass naming the value.

:func:`resolution_error` answers a different question: whether the rollout resolution is fine
enough for the plan at hand (``steps = 1`` can report F = 2.28 for a plan whose F is 14.7).
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: Motion durations t_f [s]: 1 ms to about 11 days (t_f**7 stays far inside float range).
DURATION_RANGE = (1e-3, 1e6)
#: Rate and acceleration limits [rad/s], [rad/s^2] (or m/s, m/s^2 for prismatic joints).
LIMIT_RANGE = (1e-9, 1e9)
#: Objective weights K_q, K_p, K_rate, K_acc (F divides by them).
WEIGHT_RANGE = (1e-12, 1e12)
#: Half-width of the search box [rad, normalized]: past a few hundred radians inside the
#: sinusoid, every trajectory breaks the rate limits anyway.
SEARCH_BOUND_RANGE = (1e-9, 1e3)
#: ``[task] clearance`` [m]. The clearance is a margin for model and tracking errors (20 mm by
#: default); above 1 m it is no distance any pair keeps: every checked pair of the UR5 and the
#: Panda is closer than that at its start pose, so the rule would only say "no pair closer than
#: at the start", and a clearance of 10 or 20 is most likely millimetres written as metres.
CLEARANCE_RANGE = (0.0, 1.0)
#: ``[objective] peak_attitude_deg`` [deg]: a rotation angle, so at most 180; at least 1e-6 deg
#: (the constraint divides by sin(X / 2), and below that the Magnus rollout's own error of
#: about 1e-9 rad is the bound's size).
PEAK_ATTITUDE_RANGE = (1e-6, 180.0)
#: Magnitude of normalized coefficients a_ik t_f^k [rad] accepted by --coefficients.
MAX_NORMALIZED_COEFFICIENT = 1e4
#: Magnitude of positions in the inertial frame [m] (base, target): 1000 km.
MAX_POSITION = 1e6
#: Magnitude of URDF joint limits [rad or m].
MAX_JOINT_LIMIT = 1e4
#: ``[task] base_twist``: the base's initial linear speed [m/s] and angular speed [rad/s] at
#: most. A servicer that starts a capture drifts at centimetres per second and turns at a few
#: degrees per second (a detumbled spacecraft, attitude control just switched off); 10 m/s is
#: 80 m over the default 8 s (no arm reaches a target it passes that fast) and 1 rad/s (57 deg/s)
#: turns the base more than once over t_f, faster than any spacecraft that has been detumbled.
#: Above these, a twist is most likely a unit mistake (mm/s or deg/s written as m/s, rad/s);
#: inside them the default rollout (order 6, 28 steps over 8 s) stays within about 1e-9 m of a
#: converged one even at 1 rad/s.
MAX_BASE_SPEED = 10.0
MAX_BASE_ANGULAR_SPEED = 1.0
#: Magnus steps: a 40-row generation needs about 14 KB per step and row (134 GiB measured at
#: 1e7 steps), so 10 000 steps stay near 140 MB.
MAX_STEPS = 10_000
#: Relative change of F between the plan's rollout and one with four times the steps above
#: which the resolution is reported as too coarse.
RESOLUTION_TOLERANCE = 0.05
#: F below which the change of :func:`resolution_warning` is measured against this instead of F:
#: at the default scales 1e-9 is an attitude of 1e-11 rad or a position of 2e-12 m, the level of
#: the integration error itself (the arm held still on a drifting base has F ~ 1e-12, from its
#: rollout against the finer one of its drift), not a resolution too coarse for the plan.
RESOLUTION_FLOOR = 1e-9


def check_range(name: str, value, bounds, error: type, unit: str = "") -> float:
    """Return ``float(value)`` if it is finite and inside ``bounds`` (inclusive), else raise.

    Parameters
    ----------
    name : str
        How the value is named in the message (``"[task] duration"``).
    value : int or float
    bounds : tuple of float
        ``(low, high)``.
    error : type
        The :class:`planner.core.errors.PlannerError` subclass to raise.
    unit : str
        Appended to the numbers of the message (``" s"``).
    """
    low, high = bounds
    try:
        number = float(value)
    except OverflowError:
        raise error(f"{name} is too large ({len(str(abs(int(value))))} digits); it must lie in "
                    f"[{low:g}, {high:g}]{unit}") from None
    if not (low <= number <= high):
        raise error(f"{name} must lie in [{low:g}, {high:g}]{unit}, got {number:g}{unit}")
    return number


def resolution_error(problem, x, theta_final=None) -> tuple[float, float, int]:
    """F of ``x`` at the problem's rollout resolution and with four times the steps.

    Parameters
    ----------
    problem : planner.problem.problem.PlanningProblem
    x : ndarray (D,)
        Decision vector.
    theta_final : ndarray (n,), optional
        The plan's exact Theta_d, when known (:attr:`planner.solve.plan.Plan.theta_final`).

    Returns
    -------
    coarse, fine : float
        F at ``problem.discretization`` and at four times its steps (at most :data:`MAX_STEPS`).
    fine_steps : int
        The steps of the finer rollout.
    """
    disc = problem.discretization
    fine_steps = min(4 * disc.steps, MAX_STEPS)
    fine = dataclasses.replace(problem, discretization=dataclasses.replace(disc,
                                                                           steps=fine_steps))
    x = np.asarray(x, dtype=float)[None]
    if theta_final is not None:  # Theta_d known exactly: score the path itself
        m = problem.shape_dimension
        theta = np.asarray(theta_final, dtype=float)[None]
        return (float(problem.evaluate_path(x[:, :m], theta).fitness[0]),
                float(fine.evaluate_path(x[:, :m], theta).fitness[0]), fine_steps)
    with np.errstate(all="ignore"):
        return (float(problem.evaluate(x).fitness[0]), float(fine.evaluate(x).fitness[0]),
                fine_steps)


def resolution_warning(problem, x, theta_final=None) -> str | None:
    """A warning if F changes by more than :data:`RESOLUTION_TOLERANCE` at four times the steps.

    Only a :class:`planner.problem.problem.PlanningProblem` (a dataclass) can be re-discretized;
    any
    other objective (a wrapper) is not checked.
    """
    if not dataclasses.is_dataclass(problem):
        return None
    coarse, fine, fine_steps = resolution_error(problem, x, theta_final)
    if fine_steps == problem.discretization.steps or not np.isfinite([coarse, fine]).all():
        return None
    change = abs(coarse - fine) / max(abs(fine), RESOLUTION_FLOOR)
    if change <= RESOLUTION_TOLERANCE:
        return None
    return (f"[rollout] steps = {problem.discretization.steps} is too coarse for this plan: "
            f"F = {coarse:.4g}, but {fine:.4g} with {fine_steps} steps ({change:.0%} apart); "
            "raise [rollout] steps")
