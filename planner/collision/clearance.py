"""The clearance term for the objective, and the dense re-check of a plan.

:class:`ClearanceTerm` bundles the exact collision model (:mod:`planner.collision.geometry`) and
its
capsule proxy (:mod:`planner.collision.proxy`):

- :meth:`ClearanceTerm.penalty` is the term for the swarm: the proxy distances of every pair at
  :data:`DEFAULT_SAMPLES` uniform times of each trajectory, reduced by
  :func:`planner.collision.geometry.clearance_penalty` (zero when every pair keeps ``clearance``;
  the
  resolution is justified in docs/collision.md, measured by ``python -m bench.collision``);
- :meth:`ClearanceTerm.check_path` re-checks one plan with coal on a dense grid and says where
  it comes closest: what ``result.json`` reports as ``collision`` {``min_distance``, ``pair``,
  ``t``} and ``collision_free``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from planner.collision.geometry import (
    DEFAULT_CLEARANCE,
    CollisionModel,
    build_collision_model,
    clearance_penalty,
)
from planner.collision.proxy import CapsuleProxy, build_proxy
from planner.model.robot import FreeFlyingRobot

#: Time samples per trajectory of the proxy term (docs/collision.md: worst miss < 3 mm).
DEFAULT_SAMPLES = 32
#: Time samples of the exact re-check of a plan.
DENSE_SAMPLES = 2001


@dataclass(frozen=True)
class PathClearance:
    """Where a plan comes closest to a collision (exact check on a dense grid).

    Attributes
    ----------
    min_distance : float
        Smallest signed distance over the checked pairs and the samples [m]; negative:
        penetration depth.
    pair : tuple of str
        URDF links of the closest pair.
    t : float
        Time of that sample [s].
    clearance : float
        The clearance asked for [m].
    samples : int
        Grid size of the check.
    """

    min_distance: float
    pair: tuple
    t: float
    clearance: float
    samples: int

    @property
    def collision_free(self) -> bool:
        """No pair touches at any sample."""
        return self.min_distance > 0.0

    def as_dict(self) -> dict:
        """The ``collision`` entry of result.json."""
        return {"min_distance": self.min_distance, "pair": list(self.pair), "t": self.t,
                "clearance": self.clearance, "samples": self.samples}


@dataclass(frozen=True, eq=False)
class ClearanceTerm:
    """Clearance of joint trajectories: the batched proxy term and the exact re-check.

    Attributes
    ----------
    collision : CollisionModel
    proxy : CapsuleProxy
    clearance : float
        Distance every checked pair should keep [m].
    samples : int
        Uniform time samples per trajectory of :meth:`penalty`.
    """

    collision: CollisionModel
    proxy: CapsuleProxy
    clearance: float = DEFAULT_CLEARANCE
    samples: int = DEFAULT_SAMPLES

    def distances(self, trajectory, x, theta_final=None) -> np.ndarray:
        """Proxy distances (P, T, K) at the :attr:`samples` times of trajectories ``x``."""
        theta, = trajectory.evaluate(x, _sample_times(trajectory.duration, self.samples),
                                     derivatives=0, theta_final=theta_final)
        return self.proxy.distances(theta)

    def thresholds(self, theta_initial) -> np.ndarray:
        """Per pair, the distance to keep (K,) [m]: ``clearance``, or less if it starts closer.

        The start is given: a pair that starts within the clearance must only not come closer.
        """
        start = self.proxy.distances(np.asarray(theta_initial, dtype=float)[None])[0]
        return np.minimum(self.clearance, start)

    def penalty(self, trajectory, x, theta_final=None, thresholds=None) -> np.ndarray:
        """The clearance term (P,) [m] of coefficient vectors ``x`` (P, 2n) of ``trajectory``.

        ``thresholds`` (K,) replaces ``clearance`` pair by pair (see :meth:`thresholds`).
        """
        if thresholds is None:
            return clearance_penalty(self.distances(trajectory, x, theta_final), self.clearance)
        theta, = trajectory.evaluate(x, _sample_times(trajectory.duration, self.samples),
                                     derivatives=0, theta_final=theta_final)
        return self.proxy.shortfall(theta, thresholds).sum(axis=-1)

    def check_path(self, trajectory, x, samples: int = DENSE_SAMPLES,
                   theta_final=None) -> PathClearance:
        """Exact check of one plan ``x`` (2n,) at ``samples`` uniform times."""
        t = np.linspace(0.0, trajectory.duration, samples)
        end = None if theta_final is None else np.reshape(theta_final, (1, -1))
        theta, = trajectory.evaluate(np.reshape(x, (1, -1)), t, derivatives=0, theta_final=end)
        check = self.collision.check(theta[0])
        k = check.worst
        return PathClearance(min_distance=float(check.min_distance[k]),
                             pair=tuple(check.pair_names[k]), t=float(t[k]),
                             clearance=self.clearance, samples=samples)


@functools.lru_cache(maxsize=16)
def _sample_times(duration: float, samples: int) -> np.ndarray:
    """The uniform sample times of the proxy term, computed once per (t_f, samples)."""
    t = np.linspace(0.0, duration, samples)
    t.flags.writeable = False
    return t


def build_clearance_term(robot: FreeFlyingRobot, clearance: float = DEFAULT_CLEARANCE,
                         samples: int = DEFAULT_SAMPLES, urdf_path=None) -> ClearanceTerm:
    """Load the collision geometry of ``robot`` and cover it for the swarm."""
    collision = build_collision_model(robot, urdf_path)
    return ClearanceTerm(collision=collision, proxy=build_proxy(collision),
                         clearance=float(clearance), samples=int(samples))
