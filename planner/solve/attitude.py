"""Attitude first: the final base attitude as a constraint, ``[objective] attitude_tolerance_deg``.

For a satellite the attitude matters most; F weighs it against the rest. With a tolerance eps
the local stage after the swarm (and after :mod:`planner.solve.refine`) works on the path variables
``y = [shape, Theta_d]`` in two SLSQP phases (scipy), each from the given plan and from the
paper's start (the neutral shape, Theta_d = the IK solution nearest Theta_0):

1. minimize ``||dq(y)||^2`` (dq the vector part of the error quaternion of eq. (3.15), so
   ``||dq|| = sin(phi / 2)`` for a final attitude change phi) subject to the end effector on
   the target (3 equalities: exact reach; 6 with a target orientation),
   ``|theta_dot|, |theta_ddot| <= limits`` (per joint, the family's provable peak bound kept
   a relative
   :data:`~planner.problem.limits.SLSQP_LIMIT_MARGIN` inside, as in the refine), every
   checked pair of bodies at least its clearance threshold apart at each time of the
   clearance term's grid refined
   :data:`~planner.solve.clearance.CLEARANCE_REFINEMENT` times (proxy distances; a pair
   the start plan already brings closer must come no closer than it does there) and y in the
   family's box and the joint limits. Measured on the paper case with the B-spline family
   (K = 4): about 30 iterations to 1e-10 deg, where F with the attitude as one weighted term
   stalls at tenths of a degree;
2. from a phase-1 plan within eps / 2, minimize the rest of F (F less its attitude and reach
   terms: the base position error, the limit and clearance penalties being zero there) subject
   to ``||dq|| <= sin(eps / 4)`` and the same constraints.

With ``[objective] peak_attitude_deg`` X both phases also keep the base attitude change from
the initial attitude at most X along the whole motion (:func:`_peak_constraint`: sampled on a
rollout :data:`PEAK_REFINEMENT` times finer than the problem's, :data:`PEAK_MARGIN` inside X);
a result ranks as feasible only if its dense peak
(:func:`planner.dynamics.rollout.dense_attitude_peak`) is within X.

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
from planner.dynamics.rollout import (
    Discretization,
    attitude_half_sines,
    dense_attitude_peak,
    rollout,
)
from planner.problem.limits import peak_slack
from planner.problem.objective import attitude_degrees
from planner.solve.clearance import ROUND_ITERATIONS, keep_clearance
from planner.solve.clearance import path_constraints as _path_constraints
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
#: SLSQP iterations of the attitude phase (least ||dq||^2; about 28 are needed on the paper case).
MAX_ITERATIONS = 300
#: Steps of the peak-attitude constraint's rollout per step of the problem's rollout: the
#: attitude is constrained at every step boundary of the finer rollout (57 times for 28 steps).
PEAK_REFINEMENT = 2
#: Relative margin the sampled peak-attitude constraint keeps inside ``peak_attitude_deg``:
#: between two samples the attitude may rise above them (the dense check decides).
PEAK_MARGIN = 0.01


def _point(function, bounds) -> LastPoint:
    """``function``'s value and central-difference Jacobian at the last point, inside bounds."""
    return LastPoint(function, "central", lower=bounds.lb, upper=bounds.ub)


def _peak_constraint(problem):
    """``g(Y) (P, K) >= 0``: the base attitude change within ``peak_attitude_deg`` at K times.

    ``1 - (sin(phi_k / 2) / sin(X' / 2))^2`` for the rotation angle phi_k from the initial
    attitude at each step boundary after t = 0 of a rollout :data:`PEAK_REFINEMENT` times finer
    than the problem's, X' = X (1 - :data:`PEAK_MARGIN`): smooth in y (phi_k itself is not
    at 0) and of order 1. None when the problem has no ``peak_attitude_deg``.
    """
    if problem.peak_attitude_deg is None:
        return None
    m, task = problem.shape_dimension, problem.task
    disc = problem.discretization
    fine = Discretization(steps=disc.steps * PEAK_REFINEMENT, order=disc.order)
    bound = np.sin(np.radians(problem.peak_attitude_deg * (1.0 - PEAK_MARGIN)) / 2.0)
    initial = problem.initial_rotation

    def g(rows):
        motion = rollout(problem.robot, problem.trajectory, rows[:, :m], initial,
                         task.base_position, fine, record=True, theta_final=rows[:, m:])
        return 1.0 - (attitude_half_sines(motion.rotation[:, 1:], initial) / bound) ** 2
    return g


def _peak_point(problem, bounds) -> LastPoint | None:
    """:func:`_peak_constraint` at the last point, or None without ``peak_attitude_deg``."""
    g = _peak_constraint(problem)
    return None if g is None else _point(g, bounds)


def peak_kept(problem, y) -> bool:
    """Whether the path y = [shape, Theta_d] keeps ``peak_attitude_deg`` (dense; True if none)."""
    if problem.peak_attitude_deg is None:
        return True
    m = problem.shape_dimension
    peak, _ = dense_attitude_peak(problem.robot, problem.trajectory, y[None, :m],
                                  problem.initial_rotation, theta_final=y[None, m:])
    return bool(peak[0] <= problem.peak_attitude_deg)


def _rollout_function(problem):
    """``(P, D) -> (P, 7 or 10)``: [F less attitude and reach, dq (3), ee residual] of rows y.

    The end-effector residual is ``problem.ee_residual``: the position's (3) [m], then with a
    target orientation its error (3) [rad].
    """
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


def _constraints(rollout: LastPoint, path: LastPoint, attitude_scale=None, mesh=None,
                 peak: LastPoint | None = None) -> list:
    """The constraints: end effector on target (in cm), the path's limits and clearance.

    ``mesh``: :class:`planner.solve.clearance.MeshConstraints` (coal, at given instants) too.
    With ``peak`` (:func:`_peak_point`) also the peak attitude along the motion.

    With ``attitude_scale`` s also the box ``|dq_i| <= s / sqrt(3)`` (inside ``||dq|| <= s``),
    divided by s: smooth and well scaled, unlike ``||dq||^2 <= s^2``.
    """
    out = [{"type": "eq", "fun": lambda y: rollout.value(y)[4:] / EE_SCALE,
            "jac": lambda y: rollout.jacobian(y)[4:] / EE_SCALE},
           {"type": "ineq", "fun": path.value, "jac": path.jacobian}]
    if mesh is not None and len(mesh):
        out.append(mesh.constraint())
    if attitude_scale is not None:
        s = attitude_scale
        sign = np.repeat([1.0, -1.0], 3)

        def attitude(y):
            return (s / np.sqrt(3.0) - sign * np.tile(rollout.value(y)[1:4], 2)) / s

        def attitude_jac(y):
            return -sign[:, None] * np.tile(rollout.jacobian(y)[1:4], (2, 1)) / s
        out.append({"type": "ineq", "fun": attitude, "jac": attitude_jac})
    if peak is not None:
        out.append({"type": "ineq", "fun": peak.value, "jac": peak.jacobian})
    return out


def _least_attitude(y0, bounds, rollout: LastPoint, path: LastPoint, mesh=None,
                    iterations: int = MAX_ITERATIONS, peak=None):
    """Phase 1: minimize ``(||dq|| / ATTITUDE_UNIT)^2`` subject to reach, limits, clearance."""
    def objective(y):
        return float(rollout.value(y)[1:4] @ rollout.value(y)[1:4]) / ATTITUDE_UNIT ** 2

    def gradient(y):
        return 2.0 * rollout.value(y)[1:4] @ rollout.jacobian(y)[1:4] / ATTITUDE_UNIT ** 2
    return _minimize(objective, gradient, y0, bounds,
                     _constraints(rollout, path, mesh=mesh, peak=peak), 1e-12, iterations)


def _least_rest(y0, bounds, scale: float, rollout: LastPoint, path: LastPoint, mesh=None,
                iterations: int = REST_ITERATIONS, peak=None):
    """Phase 2: minimize the rest of F subject to ``||dq|| <= scale`` and the others."""
    return _minimize(lambda y: rollout.value(y)[0], lambda y: rollout.jacobian(y)[0], y0,
                     bounds, _constraints(rollout, path, scale, mesh, peak), 1e-10, iterations)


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
    y = _least_attitude(y0, bounds, rollout, _point(_path_constraints(problem), bounds),
                        peak=_peak_point(problem, bounds))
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
        attitude among those on target, within the limits and clear (first those within
        ``peak_attitude_deg``, then those over it); else the least attitude.
        Then the clearance rounds (:func:`planner.solve.clearance.keep_clearance`): where the
        kept plan brings two meshes closer than their threshold, both phases run again from it
        alone with coal constraints at those instants; a round's plan replaces it if it comes
        less far below, in no worse a tier.
    """
    found, tier = _attitude(problem, shape, theta_final, tolerance_deg)
    if problem.clearance_term is None or tier >= 4:
        return found
    m, spent = problem.shape_dimension, []

    def solve(y, mesh):
        again, again_tier = _attitude(problem, y[:m], y[m:], tolerance_deg, mesh, alone=True)
        spent.append(again.evaluations)
        if again_tier > tier:
            return None
        return np.concatenate([again.shape, again.theta_final]), again
    _, kept, _ = keep_clearance(problem, np.concatenate([found.shape, found.theta_final]),
                                solve)
    kept = found if kept is None else kept
    return dataclasses.replace(kept, evaluations=found.evaluations + sum(spent),
                               start=found.start, start_fitness=found.start_fitness)


def _attitude(problem, shape, theta_final, tolerance_deg: float, mesh=None,
              alone: bool = False) -> tuple:
    """``(Refinement, tier)``: the two phases from the given plan and the paper's start.

    ``mesh`` (:class:`planner.solve.clearance.MeshConstraints`) are kept too; ``alone``: from
    the given plan only, each phase at most
    :data:`~planner.solve.clearance.ROUND_ITERATIONS` (the clearance rounds). The tier is
    :func:`_rank`'s.
    """
    m = problem.shape_dimension
    bounds = _bounds(problem)
    rollout = _point(_rollout_function(problem), bounds)
    given = np.concatenate([shape, theta_final])
    starts = {"swarm": given}
    paper = None if problem.ik is None else np.concatenate([problem.trajectory.neutral_shape(),
                                                             problem.ik.joints])
    if paper is not None and not alone and not np.array_equal(paper, given):
        starts["paper"] = paper
    scale = np.sin(np.radians(tolerance_deg) / 4.0)  # half the tolerance: a margin
    rows = 0
    peak = _peak_point(problem, bounds)
    ranked = [_rank(problem, "none", given, tolerance_deg, rollout,
                    _point(_path_constraints(problem, given), bounds), mesh)]
    for name, y0 in starts.items():
        y0 = np.clip(y0, bounds.lb, bounds.ub)
        path = _point(_path_constraints(problem, y0), bounds)
        cap = {"iterations": ROUND_ITERATIONS} if alone else {}  # a clearance round
        y = _least_attitude(y0, bounds, rollout, path, mesh, peak=peak, **cap)
        candidates = [y]
        if np.linalg.norm(rollout.value(y)[1:4]) <= scale and path.value(y).min() >= 0.0 \
                and (peak is None or peak.value(y).min() >= 0.0):
            candidates.append(_least_rest(y, bounds, scale, rollout, path, mesh, peak=peak,
                                          **cap))
        ranked += [_rank(problem, name, y, tolerance_deg, rollout, path, mesh)
                   for y in candidates]
        rows += path.rows
    tier, _, name, y, miss, fitness = min(ranked, key=lambda r: (r[0], r[1]))
    rows += 0 if peak is None else peak.rows
    return Refinement(y[:m].copy(), y[m:].copy(), fitness, miss, rollout.rows + rows, name,
                      float(ranked[0][5])), tier


def _rank(problem, name, y, tolerance_deg, rollout: LastPoint, path: LastPoint,
          mesh=None) -> tuple:
    """``(tier, objective or attitude, name, y, miss, F)`` of a result, put on target.

    Tier 0: every constraint met (ranked by the rest of F); 1: on target, within the limits,
    clear and within ``peak_attitude_deg`` (densely) but above the tolerance (by attitude);
    2: on target, within the limits and clear but over the peak bound (by attitude); 3: the
    others (by attitude). Without a peak bound tier 2 is empty.
    """
    m = problem.shape_dimension
    y = _on_target(problem, y, rollout)
    ev = problem.evaluate_path(y[None, :m], y[None, m:])
    miss, degrees = float(ev.reach_miss[0]), float(attitude_degrees(ev.terms["attitude"][0]))
    admissible = miss <= problem.reach_tolerance and _within(problem, y, path, mesh)
    if not admissible:
        tier = 3
    elif not peak_kept(problem, y):
        tier = 2
    else:
        tier = 0 if degrees <= tolerance_deg else 1
    rest = float(rollout.value(y)[0])
    if not (np.isfinite(rest) and np.isfinite(degrees)):
        return (4, np.inf, name, y, miss, np.inf)
    return (tier, rest if tier == 0 else degrees, name, y, miss, float(ev.fitness[0]))


def _within(problem, y, path: LastPoint, mesh=None) -> bool:
    """Whether y is within its limits (bounds <= limits) and clear to CLEARANCE_TOLERANCE.

    Clear: the proxy constraints and the ``mesh`` ones (coal, if any).
    """
    m, n, task = problem.shape_dimension, problem.robot.n_joints, problem.task
    slack = peak_slack(problem.trajectory, y[None, :m], y[None, m:], task.rate_limit,
                       task.acceleration_limit, margin=0.0)
    clearance = path.function(y[None])[0, 2 * n:]
    if mesh is not None and len(mesh):
        clearance = np.r_[clearance, mesh.values(y)]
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
