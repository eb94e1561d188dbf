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

#: :attr:`Segment.kind` of the planned motion.
PLAN = "plan"
#: :attr:`Segment.kind` of the paper's end-effector correction.
CORRECTION = "correction"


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
        ``"plan"`` or ``"correction"``.
    """

    trajectory: TrajectoryFamily
    shape: np.ndarray
    theta_final: np.ndarray
    start_time: float
    kind: str = PLAN
