"""Branch-wise starts: the local stages from the best point of each IK branch class.

In exact reach the local stages (:mod:`planner.solve.refine`, :mod:`planner.solve.attitude`)
do the local work; what they cannot do from one start is change the IK branch of Theta_d (the
elbow and wrist configuration at the target) or jump between path shapes far apart. That is
the global part, and the swarm's seed of Theta_d alone rarely crosses a branch. This module
enumerates the branches at the target and starts the local stage from the best point of each.

1. :func:`branch_classes`: the fixed-base IK (:func:`planner.model.ik.fixed_base_ik`, the base at
   its start pose) from uniform seeds in the joint box; the solutions on the target are sorted
   into classes by :func:`branch_key` (the quadrants of joints 1, 3 and 4 and the sign of joint
   2: the shoulder, elbow and wrist configuration of a 6-DoF arm).
2. :func:`class_starts`: per class, the member whose plan with the given path shape has the
   least F (each member the seed of the plan's exact reach, so its Theta_d is on the target
   with the base as the rollout moves it), classes ranked by that F.
3. :func:`branch_stage`: the refine's SLSQP from the best starts of the classes other than the
   plan's own that beat the plan as they stand; the best result is kept (the given plan if
   none beats it). The scoring costs one batch of rollouts; the SLSQP starts run only where a
   branch is already better, so a plan in the best branch is left as it is.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from planner.model.ik import fixed_base_ik
from planner.model.kinematics import arm_kinematics
from planner.solve.refine import _start as slsqp_start

#: Uniform IK seeds of :func:`branch_classes` in the plan (deterministic: a fixed generator).
IK_SEEDS = 64
#: Branch classes the local stage starts from, besides the plan's own.
BRANCH_STARTS = 2
#: SLSQP iterations from a branch start at most (the refine's from the swarm's plan: 10).
BRANCH_ITERATIONS = 30
#: Seed of the generator of the IK seeds: the starts depend on the problem only.
IK_SEED = 0
#: End-effector distance [m] below which an IK solution counts as on the target.
ON_TARGET = 1e-8
#: End-effector miss [m] of a plan's exact reach below which a class member is a start.
ON_REACH = 1e-6


def branch_key(theta) -> tuple:
    """The branch class of joint angles ``theta`` (n,): ``(q1, s2, q3, q4)`` as integers.

    ``q_i`` is joint i's angle in quarter turns, rounded; ``s2`` the sign of joint 2. Arms with
    fewer than four joints use what they have.
    """
    theta = np.asarray(theta, dtype=float)
    quarter = np.round(theta / (np.pi / 2)).astype(int)
    key = [int(quarter[0])]
    if theta.size > 1:
        key.append(int(np.sign(theta[1])))
    key += [int(q) for q in quarter[2:4]]
    return tuple(key)


def branch_classes(problem, seeds: int = IK_SEEDS, rng: np.random.Generator | None = None) -> dict:
    """``{class: IK solutions (k, n)}`` of ``seeds`` uniform seeds, the base held at its start."""
    rng = np.random.default_rng(IK_SEED) if rng is None else rng
    lower, upper = problem.final_joint_bounds
    task = problem.task
    theta = fixed_base_ik(problem.robot, task.target_position, problem.initial_rotation,
                          task.base_position, rng.uniform(lower, upper, (seeds, lower.size)),
                          lower, upper)
    ee = task.base_position + arm_kinematics(problem.robot, theta, with_base=False,
                                             with_com=False).ee @ problem.initial_rotation.T
    on = np.linalg.norm(ee - task.target_position, axis=1) < ON_TARGET
    classes = defaultdict(list)
    for i in np.flatnonzero(on):
        classes[branch_key(theta[i])].append(theta[i])
    return {k: np.array(v) for k, v in classes.items()}


def class_starts(problem, classes: dict, shape, objective=None) -> list:
    """Per class, ``(F, key, Theta_d)`` of its best member under path ``shape``, best first.

    Each member seeds the plan's exact reach (``problem.evaluate`` of ``[shape, member]``);
    members whose plan misses the target or is not finite are dropped, as are classes without
    one. ``objective``: a batched F of decision vectors to rank with (e.g. a worker pool); the
    Theta_d of the best member is then resolved by the problem itself.
    """
    keys = list(classes)
    if not keys:
        return []
    members = np.vstack([classes[k] for k in keys])
    owner = np.concatenate([[i] * len(classes[k]) for i, k in enumerate(keys)])
    x = np.column_stack([np.tile(shape, (len(members), 1)), members])
    ev = problem.evaluate(x)
    ok = np.isfinite(ev.fitness) & (ev.reach_miss <= ON_REACH)
    out = []
    for i, key in enumerate(keys):
        rows = np.flatnonzero(ok & (owner == i))
        if rows.size:
            j = rows[np.argmin(ev.fitness[rows])]
            out.append((float(ev.fitness[j]), key, ev.theta_final[j].copy()))
    out.sort(key=lambda s: s[0])
    return out


@dataclass(frozen=True)
class BranchSearch:
    """What :func:`branch_stage` did (result.json ``branches``).

    Attributes
    ----------
    classes : int
        IK branch classes at the target with a plan on the target (each scored by F).
    started : int
        Classes the local stage started from (the best ones other than the plan's own).
    kept : tuple
        :func:`branch_key` of the kept plan's Theta_d.
    improved : bool
        Whether a branch start beat the given plan (then the plan is its).
    """

    classes: int
    started: int
    kept: tuple
    improved: bool

    def as_dict(self) -> dict:
        """The ``branches`` entry of result.json."""
        return {"classes": self.classes, "started": self.started, "kept": list(self.kept),
                "improved": self.improved}


def branch_stage(problem, refinement, starts: int = BRANCH_STARTS, values=None) -> tuple:
    """The refine's SLSQP from the best points of the other branch classes: the best plan.

    Parameters
    ----------
    problem : PlanningProblem
        With exact reach.
    refinement : Refinement
        The refine stage's plan (:func:`planner.solve.refine.refine`).
    starts : int
        Classes to start from at most: those, other than the plan's own, whose best member
        under the plan's path shape already has a lower F than the plan (:func:`class_starts`),
        the least F first. A class that does not beat the plan as it stands is not started
        from: measured on the paper case, SLSQP from the best other classes ends back at the
        plan's F (docs/benchmarks.md, "The search in exact reach"), at the cost of the refine.
    values : callable, optional
        ``problem.ranking_problem.path_values`` evaluated elsewhere (a worker pool).

    Returns
    -------
    (Refinement, BranchSearch)
        The plan with the least F (the given one unless a start beat it, on the target) and
        the record of the stage.
    """
    own = branch_key(refinement.theta_final)
    scored = class_starts(problem, branch_classes(problem), refinement.shape)
    chosen = [s for s in scored if s[1] != own and s[0] < refinement.fitness][:starts]
    best, rows = refinement, 0
    for _, _, theta in chosen:
        found = slsqp_start(problem, "branch", np.concatenate([refinement.shape, theta]),
                            BRANCH_ITERATIONS, values)
        rows += found.evaluations
        if found.fitness < best.fitness:
            best = found
    kept = dataclasses.replace(best, evaluations=refinement.evaluations + rows,
                               start_fitness=refinement.start_fitness)
    return kept, BranchSearch(classes=len(scored), started=len(chosen),
                              kept=branch_key(kept.theta_final), improved=best is not refinement)

