"""One motion of a plan: a member of a trajectory family, started at a time.

A plan is one or more segments executed one after the other: with exact reach the planned
motion alone, with ``reach = "paper"`` the planned motion and then the end-effector correction
(:mod:`planner.solve.correction`). The same :class:`Segment` is built by the outcome
(:mod:`planner.results.outcome`, from the plan), written to result.json's ``segments`` by
:mod:`planner.results.document`, and rebuilt from that file by the export
(:func:`planner.export.formats.trajectory_from_result`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.paths.family import TrajectoryFamily
from planner.paths.retiming import Retiming, path_states

#: :attr:`Segment.kind` of the planned motion.
PLAN = "plan"
#: :attr:`Segment.kind` of the paper's end-effector correction.
CORRECTION = "correction"
#: :attr:`Segment.kind` of the straight approach onto a pose target (``approach_distance``,
#: :mod:`planner.solve.approach`): a B-spline member whatever the plan's family.
APPROACH = "approach"


@dataclass(frozen=True, eq=False)
class Segment:
    """One motion of a plan: a member of a trajectory family, started at ``start_time``.

    Attributes
    ----------
    trajectory : TrajectoryFamily
        The family (its duration is the segment's).
    shape : ndarray (m,)
        Path-shape coefficients of the member (result.json ``coefficients_normalized``).
    theta_final : ndarray (n,)
        Joint angles at the segment's end [rad] (with exact reach a path variable, so not
        always the family's own ``theta_final``).
    start_time : float
        When the segment starts [s].
    kind : str
        ``"plan"``, ``"correction"`` or ``"approach"``.
    retiming : Retiming or None
        The time law along the path (``[task] duration = "min"``,
        :mod:`planner.paths.retiming`): the joint state at time t is the member's path at
        ``s(t)``; None: the member's own timing, ``s = t / t_f``.
    """

    trajectory: TrajectoryFamily
    shape: np.ndarray
    theta_final: np.ndarray
    start_time: float
    kind: str = PLAN
    retiming: Retiming | None = None

    @property
    def duration(self) -> float:
        """How long the segment lasts [s] (its retiming's, or its family's)."""
        return self.trajectory.duration if self.retiming is None else self.retiming.duration

    def evaluate(self, t, derivatives: int = 2) -> tuple:
        """The first ``derivatives + 1`` of angles, rates, accelerations (T, n) at times ``t``.

        ``t`` is local to the segment [s].
        """
        t = np.asarray(t, dtype=float)
        if self.retiming is None:
            return tuple(a[0] for a in self.trajectory.evaluate(
                self.shape, t, derivatives=derivatives, theta_final=self.theta_final[None]))
        s, sdot, sddot = self.retiming.evaluate(t)
        return path_states(self.trajectory, self.shape, self.theta_final, s, sdot,
                           sddot)[:derivatives + 1]

    def family_time(self, t) -> np.ndarray:
        """The family's own time [s] at which its member is where the segment is at ``t``."""
        t = np.asarray(t, dtype=float)
        if self.retiming is None:
            return t
        return self.retiming.evaluate(t)[0] * self.trajectory.duration

    def local_time(self, family_t) -> np.ndarray:
        """Inverse of :meth:`family_time`: the segment's time [s] at a family time [s]."""
        family_t = np.asarray(family_t, dtype=float)
        if self.retiming is None:
            return family_t
        return self.retiming.time_at(family_t / self.trajectory.duration)
