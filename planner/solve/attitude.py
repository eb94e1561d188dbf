"""Attitude first: the final base attitude as a constraint, ``[objective] attitude_tolerance_deg``.

For a satellite the attitude matters most; F weighs it against the rest. With a tolerance eps
the local stage after the swarm (and after :mod:`planner.solve.refine`) works on the path variables
``y = [shape, Theta_d]`` in two SLSQP phases (scipy), each from the given plan and from the
paper's start (the neutral shape, Theta_d = the IK solution nearest Theta_0):

1. minimize ``||dq(y)||^2`` (dq the vector part of the error quaternion of eq. (3.15), so
   ``||dq|| = sin(phi / 2)`` for a final attitude change phi) subject to the end effector on
   the target (3 equalities: exact reach), ``|theta_dot|, |theta_ddot| <= limits`` (per joint,
   the family's provable peak bound kept a relative
   :data:`~planner.problem.limits.SLSQP_LIMIT_MARGIN` inside, as in the refine), every
   checked pair of bodies at least its clearance threshold apart at each time of the
   clearance term's grid refined :data:`CLEARANCE_REFINEMENT` times (proxy distances; a pair
   the start plan already brings closer must come no closer than it does there) and y in the
   family's box and the joint limits. Measured on the paper case with the B-spline family
   (K = 4): about 30 iterations to 1e-10 deg, where F with the attitude as one weighted term
   stalls at tenths of a degree;
2. from a phase-1 plan within eps / 2, minimize the rest of F (F less its attitude and reach
   terms: the base position error, the limit and clearance penalties being zero there) subject
   to ``||dq|| <= sin(eps / 4)`` and the same constraints.

The rollout quantities (F, dq, ee) and their Jacobians come from one batched central-difference
call per point (:mod:`planner.core.numdiff`; one-sided at the box's bounds, where Theta_d may
sit); the limit and clearance constraints need the joint path only (no rollout). A few
minimum-norm Gauss-Newton steps on Theta_d then put the end effector within the reach tolerance
(1e-9 m). Of all results the feasible one with the least rest of F is kept, else the one with
the least attitude change.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.optimize
from threadpoolctl import threadpool_limits

from planner.core.numdiff import LastPoint
from planner.problem.limits import peak_slack
from planner.problem.objective import attitude_degrees
from planner.solve.refine import Refinement

#: How far a result's clearance constraints may end below zero and the result still rank as
#: clear (in units of the clearance threshold, as the constraints are): a tolerance of the
#: ranking, not a margin the constraints keep (the limits need none: a result is within them
#: when its bounds are, ``peak_slack(..., margin=0) >= 0``).
CLEARANCE_TOLERANCE = 1e-3
#: Unit of the end-effector equality constraints [m] (1 cm: residuals of order 1).
EE_SCALE = 1e-2
#: Unit of ||dq|| in the least-attitude objective (measured: 1e-3 converges in ~30 SLSQP
#: iterations on the paper case, a unit near the tolerance's sin(eps/4) does not converge).
ATTITUDE_UNIT = 1e-3
#: SLSQP iterations of phase 2 at most (the base position is mostly fixed by momentum and the
#: target: measured on the paper case, 300 iterations lower F by < 1 %).
REST_ITERATIONS = 50
#: Clearance constraint samples per interval of the swarm's clearance term (its 32 times are
#: among them, so F's clearance term is zero on a plan that keeps the constraints; the saved
#: plan is then checked densely by coal, planner.results.outcome).
CLEARANCE_REFINEMENT = 4
#: SLSQP iterations of the attitude phase (least ||dq||^2; about 28 are needed on the paper case).
MAX_ITERATIONS = 300


def _point(function, bounds) -> LastPoint:
    """``function``'s value and central-difference Jacobian at the last point, inside bounds."""
    return LastPoint(function, "central", lower=bounds.lb, upper=bounds.ub)


def _path_constraints(problem, start=None):
    """``g(Y) (P, c) >= 0``: the rate/acceleration limits and the clearance of rows Y.

    The limits are kept by the family's provable peak bounds
    (:func:`planner.problem.limits.peak_slack`, as in :mod:`planner.solve.refine`; the first
    2n columns): they hold at every t, so F's rate and acceleration terms (the excess of the
    same bounds) are zero on a feasible plan. The clearance is sampled on the
    clearance term's grid with each interval split in :data:`CLEARANCE_REFINEMENT` (125
    times for the term's 32): measured on the paper case, on the 32 samples alone SLSQP swung
    link6 7.5 mm into the satellite between two of them (coal).
    A pair whose proxy distance along the ``start`` row (y) is already below its threshold
    must only come no closer than that (the capsule proxy over-covers the bodies: on the UR5
    the IK solution itself has proxy capsules 14 mm deep, the exact geometry 13 mm apart).
    """
    m = problem.shape_dimension
    family, task = problem.trajectory, problem.task
    term, thresholds = problem.clearance_term, problem.clearance_thresholds
    if term is not None:
        term = dataclasses.replace(
            term, samples=(term.samples - 1) * CLEARANCE_REFINEMENT + 1)
    bodies = term is not None and term.environment is not None
    if bodies:
        times = term.sample_times(family.duration)
        env_thresholds = problem.environment_thresholds

        def environment(rows):
            """Proxy distances (P, T, Ke) of the environment pairs at ``times``."""
            theta, = family.evaluate(rows[:, :m], times, derivatives=0, theta_final=rows[:, m:])
            return term.environment_distances(
                theta, *problem.base_poses(rows[:, :m], rows[:, m:], times))
    if term is not None and start is not None:
        along = term.distances(family, start[None, :m], start[None, m:])[0].min(axis=0)
        thresholds = np.minimum(thresholds, along)
        if bodies:
            env_thresholds = np.minimum(env_thresholds,
                                        environment(start[None])[0].min(axis=0))

    def g(rows):
        out = [peak_slack(family, rows[:, :m], rows[:, m:], task.rate_limit,
                          task.acceleration_limit)]
        if term is not None:
            d = term.distances(family, rows[:, :m], rows[:, m:])
            out.append(((d[:, 1:] - thresholds) / max(term.clearance, 1e-3)).reshape(len(d), -1))
        if bodies:  # the arm against the bodies: the base pose matters (a rollout per row)
            d = environment(rows)
            out.append(((d[:, 1:] - env_thresholds)
                        / max(term.clearance, 1e-3)).reshape(len(d), -1))
        return np.concatenate(out, axis=1)
    return g


def _rollout_function(problem):
    """``(P, D) -> (P, 7)``: [F less attitude and reach, dq (3), ee - target (3)] of rows y."""
    m, w = problem.shape_dimension, problem.weights

    def f(rows):
        ev = problem.evaluate_path(rows[:, :m], rows[:, m:])
        rest = ev.fitness - ev.terms["attitude"] / w["attitude"] - ev.terms["reach"] / w["reach"]
        return np.column_stack([rest, ev.quaternion_error[:, 1:],
                                problem.ee_residual(ev.base_rotation, ev.base_position,
                                                    rows[:, m:])])
    return f


def _minimize(objective, gradient, y0, bounds, constraints, ftol: float,
              maxiter: int = MAX_ITERATIONS):
    """SLSQP from y0 within ``bounds``; returns its point."""
    # one BLAS thread: the path (and so the plan) must not depend on the thread settings
    with np.errstate(all="ignore"), threadpool_limits(limits=1, user_api="blas"):
        return scipy.optimize.minimize(
            objective, np.clip(y0, bounds.lb, bounds.ub), jac=gradient, method="SLSQP",
            bounds=bounds, constraints=constraints,
            options={"maxiter": maxiter, "ftol": ftol}).x


def _constraints(rollout: LastPoint, path: LastPoint, attitude_scale=None) -> list:
    """The constraints: end effector on target (in cm), the path's limits and clearance.

    With ``attitude_scale`` s also the box ``|dq_i| <= s / sqrt(3)`` (inside ``||dq|| <= s``),
    divided by s: smooth and well scaled, unlike ``||dq||^2 <= s^2``.
    """
    out = [{"type": "eq", "fun": lambda y: rollout.value(y)[4:] / EE_SCALE,
            "jac": lambda y: rollout.jacobian(y)[4:] / EE_SCALE},
           {"type": "ineq", "fun": path.value, "jac": path.jacobian}]
    if attitude_scale is not None:
        s = attitude_scale
        sign = np.repeat([1.0, -1.0], 3)

        def attitude(y):
            return (s / np.sqrt(3.0) - sign * np.tile(rollout.value(y)[1:4], 2)) / s

        def attitude_jac(y):
            return -sign[:, None] * np.tile(rollout.jacobian(y)[1:4], (2, 1)) / s
        out.append({"type": "ineq", "fun": attitude, "jac": attitude_jac})
    return out


def _least_attitude(y0, bounds, rollout: LastPoint, path: LastPoint):
    """Phase 1: minimize ``(||dq|| / ATTITUDE_UNIT)^2`` subject to reach, limits, clearance."""
    def objective(y):
        return float(rollout.value(y)[1:4] @ rollout.value(y)[1:4]) / ATTITUDE_UNIT ** 2

    def gradient(y):
        return 2.0 * rollout.value(y)[1:4] @ rollout.jacobian(y)[1:4] / ATTITUDE_UNIT ** 2
    return _minimize(objective, gradient, y0, bounds, _constraints(rollout, path), 1e-12)


def _least_rest(y0, bounds, scale: float, rollout: LastPoint, path: LastPoint):
    """Phase 2: minimize the rest of F subject to ``||dq|| <= scale`` and the others."""
    return _minimize(lambda y: rollout.value(y)[0], lambda y: rollout.jacobian(y)[0], y0,
                     bounds, _constraints(rollout, path, scale), 1e-10, REST_ITERATIONS)


def _bounds(problem) -> scipy.optimize.Bounds:
    """The box of y = [shape, Theta_d]: the family's search box and the joint limits."""
    box = problem.trajectory.shape_box(problem.search_bound)
    lo_j, hi_j = problem.final_joint_bounds
    return scipy.optimize.Bounds(np.concatenate([box[0], lo_j]), np.concatenate([box[1], hi_j]))


def least_attitude(problem, shape, theta_final) -> np.ndarray:
    """Phase 1 alone from one start: the path variables ``y = [shape, Theta_d]`` it ends at.

    The least ``||dq||`` subject to the end effector on target, the limits and the clearance
    (every pair at least its full threshold apart, the start's own distances not counted), put
    on target by the Gauss-Newton steps; no F. For studies of the local optima (e.g.
    ``python -m bench.branches``); the stage itself is :func:`attitude_first`.
    """
    bounds = _bounds(problem)
    rollout = _point(_rollout_function(problem), bounds)
    y0 = np.clip(np.concatenate([shape, theta_final]), bounds.lb, bounds.ub)
    y = _least_attitude(y0, bounds, rollout, _point(_path_constraints(problem), bounds))
    return _on_target(problem, y, rollout)


def attitude_first(problem, shape, theta_final, tolerance_deg: float) -> Refinement:
    """The plan with final attitude change <= ``tolerance_deg`` nearest the given one.

    Parameters
    ----------
    problem : PlanningProblem
        With exact reach.
    shape, theta_final : ndarray
        The plan to start from (the swarm's best, refined).
    tolerance_deg : float
        eps [deg].

    Returns
    -------
    Refinement
        ``start`` names the start of the kept plan (``"swarm"``, ``"paper"``, or ``"none"``
        for the given plan itself); its ``fitness`` is the full F, ``miss`` the end-effector
        distance [m]. A feasible result with the least rest of F is kept; else the least
        attitude among those on target, within the limits and clear; else the least attitude.
    """
    m = problem.shape_dimension
    bounds = _bounds(problem)
    rollout = _point(_rollout_function(problem), bounds)
    given = np.concatenate([shape, theta_final])
    starts = {"swarm": given}
    paper = None if problem.ik is None else np.concatenate([problem.trajectory.neutral_shape(),
                                                             problem.ik.joints])
    if paper is not None and not np.array_equal(paper, given):
        starts["paper"] = paper
    scale = np.sin(np.radians(tolerance_deg) / 4.0)  # half the tolerance: a margin
    rows = 0
    ranked = [_rank(problem, "none", given, tolerance_deg, rollout,
                    _point(_path_constraints(problem, given), bounds))]
    for name, y0 in starts.items():
        y0 = np.clip(y0, bounds.lb, bounds.ub)
        path = _point(_path_constraints(problem, y0), bounds)
        y = _least_attitude(y0, bounds, rollout, path)
        candidates = [y]
        if np.linalg.norm(rollout.value(y)[1:4]) <= scale and path.value(y).min() >= 0.0:
            candidates.append(_least_rest(y, bounds, scale, rollout, path))
        ranked += [_rank(problem, name, y, tolerance_deg, rollout, path) for y in candidates]
        rows += path.rows
    _, _, name, y, miss, fitness = min(ranked, key=lambda r: (r[0], r[1]))
    return Refinement(y[:m].copy(), y[m:].copy(), fitness, miss, rollout.rows + rows, name,
                      float(ranked[0][5]))


def _rank(problem, name, y, tolerance_deg, rollout: LastPoint, path: LastPoint) -> tuple:
    """``(tier, objective or attitude, name, y, miss, F)`` of a result, put on target.

    Tier 0: every constraint met (ranked by the rest of F); 1: on target, within the limits
    and clear but above the tolerance (by attitude); 2: the others (by attitude).
    """
    m = problem.shape_dimension
    y = _on_target(problem, y, rollout)
    ev = problem.evaluate_path(y[None, :m], y[None, m:])
    miss, degrees = float(ev.reach_miss[0]), float(attitude_degrees(ev.terms["attitude"][0]))
    admissible = miss <= problem.reach_tolerance and _within(problem, y, path)
    tier = 2 - int(admissible) - int(admissible and degrees <= tolerance_deg)
    rest = float(rollout.value(y)[0])
    if not (np.isfinite(rest) and np.isfinite(degrees)):
        return (3, np.inf, name, y, miss, np.inf)
    return (tier, rest if tier == 0 else degrees, name, y, miss, float(ev.fitness[0]))


def _within(problem, y, path: LastPoint) -> bool:
    """Whether y is within its limits (bounds <= limits) and clear to CLEARANCE_TOLERANCE."""
    m, n, task = problem.shape_dimension, problem.robot.n_joints, problem.task
    slack = peak_slack(problem.trajectory, y[None, :m], y[None, m:], task.rate_limit,
                       task.acceleration_limit, margin=0.0)
    clearance = path.function(y[None])[0, 2 * n:]
    return bool(slack.min() >= 0.0 and (clearance.size == 0
                                        or clearance.min() >= -CLEARANCE_TOLERANCE))


def _on_target(problem, y, rollout: LastPoint, steps: int = 3):
    """Least-change Gauss-Newton steps on Theta_d until the end effector is within tolerance.

    SLSQP ends within ~1e-8 m; the reach tolerance is 1e-9 m. The minimum-norm step keeps
    Theta_d where it was (the reach iteration of :mod:`planner.dynamics.reach` may move it
    along the arm's self-motion, and the attitude with it).
    """
    m = problem.shape_dimension
    for _ in range(steps):
        residual = rollout.value(y)[4:]
        if not np.linalg.norm(residual) > 0.1 * problem.reach_tolerance:  # or not finite
            break
        jacobian = rollout.jacobian(y)[4:, m:]
        if not np.all(np.isfinite(jacobian)):
            break
        step = np.linalg.lstsq(jacobian, residual, rcond=None)[0]
        y = np.concatenate([y[:m], y[m:] - step])
    return y
