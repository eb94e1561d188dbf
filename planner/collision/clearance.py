"""The clearance term for the objective, and the dense re-check of a plan.

:class:`ClearanceTerm` bundles the exact collision model (:mod:`planner.collision.geometry`) and
its capsule proxy (:mod:`planner.collision.proxy`):

- :meth:`ClearanceTerm.penalty` is the term for the swarm: the proxy distances of every pair at
  :data:`DEFAULT_SAMPLES` uniform times of each trajectory, reduced by
  :func:`planner.collision.geometry.clearance_penalty` (zero when every pair keeps ``clearance``;
  the resolution is justified in docs/collision.md, measured by ``python -m bench.collision``);
- :meth:`ClearanceTerm.check_path` re-checks one plan with coal on the meshes: every pair at
  :data:`DENSE_SAMPLES` uniform times, then each sampled local minimum of each pair refined by
  a bounded scalar minimization between its neighbouring samples
  (:func:`refined_minima`). It says where the plan comes closest (``result.json``'s
  ``collision`` {``min_distance``, ``pair``, ``t``} and ``collision_free``) and which pairs
  come closer than their threshold (:meth:`ClearanceTerm.mesh_thresholds`: the clearance, or
  a pair's start distance if it starts closer): ``clearance_kept``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.optimize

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
#: How far below its threshold a pair may come and still keep it [m]: coal's rounding of the
#: distance of two hulls (up to 1e-7 m on the UR5), with room.
KEPT_TOLERANCE = 1e-6
#: Sampled local minima of one pair refined at most, the lowest first (a pair whose distance
#: is constant along a path has a local minimum at every sample, in coal's rounding).
MAX_REFINED = 8
#: Time tolerance of the refinement of a minimum [s] (Brent's bounded method).
REFINE_XATOL = 1e-7
#: Sampled minima more than this above their pair's threshold are not refined [m]: between two
#: samples h apart a distance falls at most ``v h / 2`` below them, v the relative speed of the
#: nearest points (an 8 s plan of 2001 samples: 5 mm needs v > 2.5 m/s; docs/collision.md).
REFINE_BAND = 5e-3


@dataclass(frozen=True)
class PairMinimum:
    """A local minimum of one pair's distance along a path (refined between samples).

    Attributes
    ----------
    index : int
        The pair's index in :attr:`CollisionModel.pairs`; an environment pair k (the arm
        against a body, :mod:`planner.collision.environment`): -1 - k.
    pair : tuple of str
        Its URDF links.
    distance : float
        The distance there [m].
    t : float
        Its time [s].
    threshold : float
        The distance the pair must keep [m].
    """

    index: int
    pair: tuple
    distance: float
    t: float
    threshold: float

    @property
    def shortfall(self) -> float:
        """How far the pair comes below its threshold [m] (<= 0: kept)."""
        return self.threshold - self.distance


def refined_minima(function, t, values, limit: int = MAX_REFINED,
                   xatol: float = REFINE_XATOL) -> list:
    """Local minima ``(value, time)`` of a scalar ``function(t)`` from its samples, refined.

    Each sampled local minimum ``values[i]`` (the ``limit`` lowest; an end counts if its one
    neighbour is not lower) brackets a true one in ``[t[i-1], t[i+1]]``; a bounded scalar
    minimization (Brent, :func:`scipy.optimize.minimize_scalar`) finds it there, so a dip
    narrower than the sample spacing is not missed. Returns them lowest first; each is at most
    its sample.
    """
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    left = np.r_[np.inf, values[:-1]]
    right = np.r_[values[1:], np.inf]
    index = np.flatnonzero((values < left) & (values <= right))
    if index.size == 0:  # constant: its first sample
        index = np.array([0])
    index = index[np.argsort(values[index], kind="stable")[:limit]]
    found = []
    for i in index:
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, t.size - 1)]
        best = (float(values[i]), float(t[i]))
        if hi > lo:
            result = scipy.optimize.minimize_scalar(function, bounds=(lo, hi), method="bounded",
                                                    options={"xatol": xatol})
            if result.fun < best[0]:
                best = (float(result.fun), float(result.x))
        found.append(best)
    return sorted(found)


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
    below : tuple of PairMinimum
        The refined local minima below their pair's threshold, deepest shortfall first
        (empty: the clearance is kept).
    """

    min_distance: float
    pair: tuple
    t: float
    clearance: float
    samples: int
    below: tuple = ()

    @property
    def kept(self) -> bool:
        """Every pair kept its threshold at every instant (``result.json`` ``clearance_kept``)."""
        return not self.below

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

    def mesh_thresholds(self, theta_initial) -> np.ndarray:
        """Per pair, the mesh distance to keep (K,) [m]: ``clearance``, or the start distance.

        The exact (coal) twin of :meth:`thresholds`: a pair whose hulls start closer than the
        clearance must come no closer than they start.
        """
        start = self.collision.distances(np.asarray(theta_initial, dtype=float)[None])[0]
        return np.minimum(self.clearance, start)

    def check_path(self, trajectory, x, samples: int = DENSE_SAMPLES, theta_final=None,
                   thresholds=None, base=None, environment_thresholds=None) -> PathClearance:
        """Exact check of one plan ``x`` (m,): ``samples`` uniform times, each minimum refined.

        ``thresholds`` (K,) are the distances to keep (:meth:`mesh_thresholds`; the clearance
        for every pair by default); the pairs' refined local minima below them are
        :attr:`PathClearance.below`. ``base`` = (positions (samples, 3), quaternions wxyz
        (samples, 4)): the base pose at those times, needed for the environment pairs (left
        out without it), each held to its ``environment_thresholds`` (Ke,) (the clearance by
        default) at the samples (not refined: the body pairs' times need the base pose, which
        only the samples carry); their minima below are in ``below`` with ``index`` -1 - k.
        """
        t = np.linspace(0.0, trajectory.duration, samples)
        end = None if theta_final is None else np.reshape(theta_final, (1, -1))
        shape = np.reshape(x, (1, -1))
        theta, = trajectory.evaluate(shape, t, derivatives=0, theta_final=end)
        distances = self.collision.distances(theta[0])
        pairs = len(self.collision.pairs)
        thresholds = (np.full(pairs, self.clearance) if thresholds is None
                      else np.asarray(thresholds, dtype=float))
        names = self.collision.pair_names
        worst, below = None, []
        for k in range(pairs):
            def distance(s, k=k):
                joints, = trajectory.evaluate(shape, np.array([s]), derivatives=0,
                                              theta_final=end)
                return float(self.collision.pair_distances(joints[0], k)[0])
            sampled = distances[:, k]
            if sampled.min() > thresholds[k] + REFINE_BAND:
                found = PairMinimum(k, tuple(names[k]), float(sampled.min()),
                                    float(t[np.argmin(sampled)]), float(thresholds[k]))
                if worst is None or found.distance < worst.distance:
                    worst = found
                continue
            for value, time in refined_minima(distance, t, sampled):
                found = PairMinimum(k, tuple(names[k]), value, time, float(thresholds[k]))
                if worst is None or value < worst.distance:
                    worst = found
                if found.shortfall > KEPT_TOLERANCE:
                    below.append(found)
        if self.environment_check is not None and base is not None:
            d = self.environment_check.distances(theta[0], *base)
            env_names = self.environment_check.pair_names
            env_thresholds = (np.full(d.shape[1], self.clearance)
                              if environment_thresholds is None
                              else np.asarray(environment_thresholds, dtype=float))
            for k in range(d.shape[1]):
                i = int(np.argmin(d[:, k]))
                found = PairMinimum(-1 - k, tuple(env_names[k]), float(d[i, k]), float(t[i]),
                                    float(env_thresholds[k]))
                if worst is None or found.distance < worst.distance:
                    worst = found
                if found.shortfall > KEPT_TOLERANCE:
                    below.append(found)
        below.sort(key=lambda m: -m.shortfall)
        return PathClearance(min_distance=worst.distance, pair=worst.pair, t=worst.t,
                             clearance=self.clearance, samples=samples, below=tuple(below))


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
