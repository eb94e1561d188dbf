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

from planner.collision.environment import (
    EnvironmentCheck,
    EnvironmentProxy,
    build_environment_check,
    build_environment_proxy,
)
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
    environment : EnvironmentProxy or None
        The arm against the bodies of the environment, for the search (None: no bodies).
    environment_check : EnvironmentCheck or None
        The same pairs in coal, for :meth:`check_path`.
    """

    collision: CollisionModel
    proxy: CapsuleProxy
    clearance: float = DEFAULT_CLEARANCE
    samples: int = DEFAULT_SAMPLES
    environment: EnvironmentProxy | None = None
    environment_check: EnvironmentCheck | None = None

    def sample_times(self, duration: float, samples: int | None = None) -> np.ndarray:
        """The uniform times (T,) [s] of :meth:`penalty` (or ``samples`` of them)."""
        return _sample_times(float(duration), int(samples or self.samples))

    def environment_distances(self, theta, rotation, position) -> np.ndarray:
        """Proxy distances (P, T, Ke) of the environment pairs.

        ``theta`` (P, T, n) joint states, ``rotation`` (P, T, 3, 3) and ``position``
        (P, T, 3) the base poses at the same times (inertial frame).
        """
        theta = np.asarray(theta, dtype=float)
        lead = theta.shape[:-1]
        ends = self.proxy.capsule_ends(theta.reshape(-1, theta.shape[-1]))
        d = self.environment.distances(ends, np.reshape(rotation, (-1, 3, 3)),
                                       np.reshape(position, (-1, 3)))
        return d.reshape(lead + (d.shape[-1],))

    def environment_thresholds(self, theta_initial, rotation, position) -> np.ndarray:
        """Per environment pair, the distance to keep (Ke,) [m] from the initial state.

        ``clearance``, or less for a pair that starts closer (it must only come no closer).
        """
        start = self.environment_distances(np.reshape(theta_initial, (1, 1, -1)),
                                           np.reshape(rotation, (1, 1, 3, 3)),
                                           np.reshape(position, (1, 1, 3)))[0, 0]
        return np.minimum(self.clearance, start)

    def environment_penalty(self, trajectory, x, theta_final, rotation, position,
                            thresholds) -> np.ndarray:
        """The environment pairs' part of the clearance term (P,) [m].

        The base poses (P, T, 3, 3), (P, T, 3) are those at :meth:`sample_times`.
        """
        theta, = trajectory.evaluate(x, self.sample_times(trajectory.duration),
                                     derivatives=0, theta_final=theta_final)
        d = self.environment_distances(theta, rotation, position)
        return np.maximum(thresholds - d, 0.0).max(axis=1).sum(axis=-1)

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
                   theta_final=None, base=None) -> PathClearance:
        """Exact check of one plan ``x`` (2n,) at ``samples`` uniform times.

        ``base`` = (positions (samples, 3), quaternions wxyz (samples, 4)): the base pose at
        those times, needed for the environment pairs (left out without it).
        """
        t = np.linspace(0.0, trajectory.duration, samples)
        end = None if theta_final is None else np.reshape(theta_final, (1, -1))
        theta, = trajectory.evaluate(np.reshape(x, (1, -1)), t, derivatives=0, theta_final=end)
        check = self.collision.check(theta[0])
        k = check.worst
        distance, pair = float(check.min_distance[k]), tuple(check.pair_names[k])
        if self.environment_check is not None and base is not None:
            d = self.environment_check.distances(theta[0], *base)
            row, col = np.unravel_index(np.argmin(d), d.shape)
            if d[row, col] < distance:
                k, distance, pair = row, float(d[row, col]), self.environment_check.pair_names[col]
        return PathClearance(min_distance=distance, pair=tuple(pair), t=float(t[k]),
                             clearance=self.clearance, samples=samples)


@functools.lru_cache(maxsize=16)
def _sample_times(duration: float, samples: int) -> np.ndarray:
    """The uniform sample times of the proxy term, computed once per (t_f, samples)."""
    t = np.linspace(0.0, duration, samples)
    t.flags.writeable = False
    return t


def build_clearance_term(robot: FreeFlyingRobot, clearance: float = DEFAULT_CLEARANCE,
                         samples: int = DEFAULT_SAMPLES, urdf_path=None,
                         environment=()) -> ClearanceTerm:
    """Load the collision geometry of ``robot`` and cover it for the swarm.

    ``environment``: the :class:`~planner.collision.environment.EnvironmentBody` objects every
    arm link keeps ``clearance`` from.
    """
    collision = build_collision_model(robot, urdf_path)
    proxy = build_proxy(collision)
    bodies = tuple(environment)
    return ClearanceTerm(collision=collision, proxy=proxy,
                         clearance=float(clearance), samples=int(samples),
                         environment=build_environment_proxy(collision, proxy, bodies)
                         if bodies else None,
                         environment_check=build_environment_check(collision, bodies)
                         if bodies else None)
