"""Keeping the clearance where the plan is made: coal constraints at the instants it is lost.

The swarm and the local stages see the clearance through the capsule proxy
(:mod:`planner.collision.proxy`), which is conservative (proxy <= mesh distance) but, for a pair
that starts closer than the clearance, only asks that the *proxy* come no closer than at the
start, and the proxy's start distance sits millimetres below the meshes'. So a plan can keep
every proxy constraint and still bring two meshes closer than ``[task] clearance`` or than they
started (the UR5's base_link and upper_arm_link from a start at shoulder lift -pi/2: 16.28 mm
at the start, 13.59 mm in the plan).
:func:`path_constraints` are those proxy constraints, as both local stages use them.

:func:`keep_clearance` closes that gap after a local stage, in at most :data:`ROUNDS` rounds:
the stage's plan is checked by coal on the meshes (:meth:`ClearanceTerm.check_path`: 2001
instants, each local minimum refined), every refined minimum below its pair's
:attr:`~planner.problem.problem.PlanningProblem.mesh_thresholds` becomes one inequality
``d_k(theta(t_i; y)) >= threshold_k + MARGIN`` (at most the start distance;
:class:`MeshConstraints`, the coal distance of
that pair at that instant, with its analytic gradient), and the stage runs again from its plan
with the constraints it has gathered. A round's plan replaces the previous one only if it
comes less far below its thresholds (none: kept). Where the rounds end below, the plan is
written flagged (``clearance_kept`` false, exit 3). docs/collision.md argues the design.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from planner.core.numdiff import central_differences
from planner.problem.limits import peak_slack

#: Clearance constraint samples per interval of the swarm's clearance term (its 32 times are
#: among them, so F's clearance term is zero on a plan that keeps the constraints; the saved
#: plan is then checked densely by coal, planner.results.outcome).
CLEARANCE_REFINEMENT = 4
#: Rounds of check and re-solve after a stage at most.
ROUNDS = 3
#: SLSQP iterations of a round at most (the refine's; each phase of the attitude stage's): a
#: round starts from a plan near the constraints, and one that cannot keep them costs no more
#: than this (the UR5, docs/collision.md).
ROUND_ITERATIONS = 30
#: What a constraint keeps above its pair's threshold [m]: the minimum moves in time when the
#: plan moves, and the constraint holds at the old instant only.
MARGIN = 2e-4


def path_constraints(problem, start=None):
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


def mesh_check(problem, y):
    """The dense coal check of path variables ``y = [shape, Theta_d]`` (the family's time)."""
    m = problem.shape_dimension
    return problem.clearance_term.check_path(problem.trajectory, y[:m], theta_final=y[m:],
                                             thresholds=problem.mesh_thresholds)


def shortfall(check) -> float:
    """How far the check's worst pair comes below its threshold [m] (0: kept)."""
    return max((m.shortfall for m in check.below), default=0.0)


@dataclass(frozen=True, eq=False)
class MeshConstraints:
    """``c_i(y) = (d_{k_i}(theta(t_i; y)) - b_i) / scale >= 0``: coal distances at instants.

    Attributes
    ----------
    problem : PlanningProblem
    times : ndarray (c,)
        Instants of the family's time [s].
    pairs : ndarray (c,) of int
        The pair (index in ``CollisionModel.pairs``) of each.
    bounds : ndarray (c,)
        The distance each must keep [m] (the pair's threshold plus :data:`MARGIN`).
    """

    problem: object
    times: np.ndarray
    pairs: np.ndarray
    bounds: np.ndarray

    @classmethod
    def none(cls, problem) -> MeshConstraints:
        """No constraint yet."""
        return cls(problem, np.zeros(0), np.zeros(0, int), np.zeros(0))

    def add(self, check) -> MeshConstraints:
        """These and one constraint per minimum of ``check`` below its threshold.

        Each keeps :data:`MARGIN` above the threshold, but never more than the pair's start
        distance (a pair held to its start distance could not keep more near the start).
        """
        problem = self.problem
        start = problem.clearance_term.collision.distances(
            np.asarray(problem.task.joint_initial, dtype=float)[None])[0]
        bounds = [min(m.threshold + MARGIN, max(start[m.index], m.threshold))
                  for m in check.below]
        return MeshConstraints(problem, np.r_[self.times, [m.t for m in check.below]],
                               np.r_[self.pairs, [m.index for m in check.below]].astype(int),
                               np.r_[self.bounds, bounds])

    @property
    def scale(self) -> float:
        """Unit of the constraints [m]: the clearance, as the proxy constraints have it."""
        return max(self.problem.task.clearance, 1e-3)

    def __len__(self) -> int:
        return self.times.size

    def _joints(self, rows: np.ndarray) -> np.ndarray:
        m = self.problem.shape_dimension
        theta, = self.problem.trajectory.evaluate(rows[:, :m], self.times, derivatives=0,
                                                  theta_final=rows[:, m:])
        return theta  # (P, c, n)

    def values(self, y) -> np.ndarray:
        """The constraints (c,) at y."""
        joints = self._joints(np.asarray(y, dtype=float)[None])[0]
        collision = self.problem.clearance_term.collision
        d = np.array([collision.pair_distances(q, k)[0] for q, k in zip(joints, self.pairs)])
        return (d - self.bounds) / self.scale

    def jacobian(self, y) -> np.ndarray:
        """Their Jacobian (c, D): coal's analytic gradient in theta, times d theta / d y.

        ``d theta / d y`` by central differences of the family (smooth, cheap); the distance's
        own gradient from the nearest points (``CollisionModel.pair_gradient``), not from
        differences of coal's rounded distances.
        """
        y = np.asarray(y, dtype=float)
        path = central_differences(lambda rows: self._joints(rows).reshape(len(rows), -1), y)
        slope = path.matrix.reshape(len(self), -1, y.size)  # (c, n, D)
        joints = path.value.reshape(len(self), -1)
        collision = self.problem.clearance_term.collision
        grads = np.array([collision.pair_gradient(q, k)[1] for q, k in zip(joints, self.pairs)])
        return np.ascontiguousarray(np.einsum("cn,cnd->cd", grads, slope) / self.scale)

    def constraint(self) -> dict:
        """SLSQP's inequality of them."""
        return {"type": "ineq", "fun": self.values, "jac": self.jacobian}


def keep_clearance(problem, y, solve, rounds: int = ROUNDS):
    """Rounds of coal check and re-solve from the plan ``y``; returns ``(y, result, check)``.

    Parameters
    ----------
    problem : PlanningProblem
        With a clearance term.
    y : ndarray (D,)
        The stage's plan ``[shape, Theta_d]``.
    solve : callable
        ``solve(y, constraints)`` runs the stage again from ``y`` with the
        :class:`MeshConstraints` and returns ``(y', result)``, or None if it found nothing
        admissible (off target, not finite).
    rounds : int

    Returns
    -------
    y, result, check
        The plan coming least below its thresholds (the given one if no round did better; then
        ``result`` is None) and its check.
    """
    check = mesh_check(problem, y)
    best = (np.asarray(y, dtype=float), None, check)
    constraints = MeshConstraints.none(problem)
    for _ in range(rounds):
        if best[2].kept:
            break
        constraints = constraints.add(best[2])
        found = solve(best[0], constraints)
        if found is None:
            break
        check = mesh_check(problem, found[0])
        if shortfall(check) >= shortfall(best[2]):
            break
        best = (found[0], found[1], check)
    return best
