"""A time law along a path: the normalized path parameter s(t) of a time-optimal retiming.

A family member is a path in normalized time ``s = t / t_f`` in [0, 1]. A retiming runs along
the same path at another speed: the joint state at time t is the path at ``s(t)``, so with
``theta(s)`` the path and ``'`` the derivative in s::

    theta_dot = theta'(s) s_dot,    theta_ddot = theta''(s) s_dot^2 + theta'(s) s_ddot

The law is TOPP-RA's (:func:`planner.solve.mintime.time_optimal`): the path velocity ``s_dot``
at the grid points ``s_0 = 0 < ... < s_N = 1``, with a constant path acceleration on each grid
interval (``s_dot^2`` linear in s), so ``s(t)`` is a quadratic in t on each interval and the
interval lasts ``2 (s_{i+1} - s_i) / (s_dot_i + s_dot_{i+1})``. The two arrays are what
result.json stores (``segments[k].retiming``), so the export rebuilds the same motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.errors import TaskError

#: Samples per grid interval of the dense checks (both ends of each interval, where the path
#: acceleration jumps, are sampled with that interval's value).
DENSE_PER_INTERVAL = 9


@dataclass(frozen=True, eq=False)
class Retiming:
    """The time law ``s(t)`` of a retimed path.

    Attributes
    ----------
    s : ndarray (N + 1,)
        Grid of the normalized path parameter, increasing from 0 to 1.
    sdot : ndarray (N + 1,)
        Path velocity ``ds / dt`` at the grid points [1/s] (0 at both ends: rest to rest).
    """

    s: np.ndarray
    sdot: np.ndarray

    def __post_init__(self):
        s, sd = np.array(self.s, dtype=float), np.array(self.sdot, dtype=float)
        if s.ndim != 1 or s.shape != sd.shape or s.size < 2:
            raise TaskError("a retiming needs s and sdot of the same length >= 2")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(sd))):
            raise TaskError("a retiming's s and sdot must be finite")
        if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
            raise TaskError("a retiming's s must increase from 0 to 1")
        if np.any(sd < 0) or np.any(sd[:-1] + sd[1:] <= 0):
            raise TaskError("a retiming's sdot must be >= 0 and not 0 at two grid points in a row")
        for name, arr in (("s", s), ("sdot", sd)):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        ds = np.diff(s)
        dt = 2.0 * ds / (sd[:-1] + sd[1:])
        times = np.concatenate([[0.0], np.cumsum(dt)])
        times.flags.writeable = False
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "_dt", dt)
        object.__setattr__(self, "_u", (sd[1:] ** 2 - sd[:-1] ** 2) / (2.0 * ds))

    @property
    def duration(self) -> float:
        """t_f of the retimed motion [s]."""
        return float(self.times[-1])

    @property
    def intervals(self) -> int:
        """Number N of grid intervals."""
        return self.s.size - 1

    def _at(self, i, tau):
        s = self.s[i] + self.sdot[i] * tau + 0.5 * self._u[i] * tau ** 2
        return np.clip(s, 0.0, 1.0), self.sdot[i] + self._u[i] * tau, self._u[i]

    def evaluate(self, t) -> tuple:
        """``(s, s_dot [1/s], s_ddot [1/s^2])`` at times ``t`` [s] (T,) each.

        At a grid time the path acceleration is the next interval's (the last one's at t_f).
        """
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.intervals - 1)
        return self._at(i, t - self.times[i])

    def time_at(self, s) -> np.ndarray:
        """Inverse of ``s(t)``: the times [s] at path parameters ``s`` in [0, 1]."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.intervals - 1)
        ds, sd, u = s - self.s[i], self.sdot[i], self._u[i]
        # tau solves s_i + sd tau + u tau^2 / 2 = s; the stable root of the quadratic
        root = np.sqrt(np.maximum(sd ** 2 + 2.0 * u * ds, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(sd + root > 0, 2.0 * ds / (sd + root), 0.0)
        return np.minimum(self.times[i] + tau, self.duration)

    def dense(self, per_interval: int = DENSE_PER_INTERVAL) -> tuple:
        """``(t, s, s_dot, s_ddot)`` at ``per_interval`` times per grid interval, ends included.

        Each grid time appears twice, with the path acceleration of either interval: the
        accelerations of the joints jump there, and both sides are checked.
        """
        frac = np.linspace(0.0, 1.0, per_interval)
        i = np.repeat(np.arange(self.intervals), per_interval)
        tau = np.tile(frac, self.intervals) * self._dt[i]
        s, sd, sdd = self._at(i, tau)
        return self.times[i] + tau, s, sd, sdd

    def as_dict(self) -> dict:
        """``{"method": "toppra", "s": [...], "sdot": [...]}`` (result.json)."""
        return {"method": "toppra", "s": self.s.tolist(), "sdot": self.sdot.tolist()}

    @classmethod
    def from_dict(cls, data) -> Retiming:
        """Inverse of :meth:`as_dict`."""
        return cls(np.asarray(data["s"], dtype=float), np.asarray(data["sdot"], dtype=float))

    def scaled(self, factor: float) -> Retiming:
        """The same law ``factor`` times slower (every time multiplied by ``factor``)."""
        return Retiming(self.s, self.sdot / float(factor))


def path_states(family, shape, theta_final, s, sdot, sddot) -> tuple:
    """Joint angles, rates and accelerations (T, n) each of the path ``shape`` at ``s(t)``.

    ``family`` at any duration T: its time ``s T`` is the path parameter ``s``.
    """
    duration = family.duration
    end = None if theta_final is None else np.reshape(theta_final, (1, -1))
    theta, d1, d2 = (a[0] for a in family.evaluate(np.reshape(shape, (1, -1)), s * duration,
                                                   derivatives=2, theta_final=end))
    d1, d2 = d1 * duration, d2 * duration ** 2  # d/ds, d^2/ds^2
    sdot, sddot = np.asarray(sdot)[:, None], np.asarray(sddot)[:, None]
    return theta, d1 * sdot, d2 * sdot ** 2 + d1 * sddot


@dataclass(frozen=True, eq=False)
class IntervalTime:
    """A retimed path as the rollout integrates it: grid interval k is rollout time [k, k + 1].

    Duck-types the part of a trajectory family the rollout
    (:func:`planner.dynamics.rollout.rollout`) reads (``duration``, ``evaluate_by_joint``): the
    rollout's time u maps linearly on each grid interval to the real time t, so its uniform
    steps fall on the grid times, where the joint accelerations jump, and the integrand is
    smooth within each step. The rates are in d/du (the rate in t times the interval's length),
    so the base pose at u is the retimed motion's pose at t(u).
    """

    family: object
    retiming: Retiming

    @property
    def duration(self) -> float:
        """The rollout's span: the number of grid intervals."""
        return float(self.retiming.intervals)

    def evaluate_by_joint(self, x, u, derivatives: int = 1, theta_final=None) -> tuple:
        """Angles and d/du rates (P, n, T) of the rows ``x`` at rollout times ``u``."""
        r = self.retiming
        u = np.asarray(u, dtype=float)
        i = np.clip(np.floor(u).astype(int), 0, r.intervals - 1)
        tau = (u - i) * r._dt[i]
        s, sd, sdd = r._at(i, tau)
        x = np.atleast_2d(x)
        ends = [None] * len(x) if theta_final is None else np.atleast_2d(theta_final)
        theta, rate = [], []
        for row, end in zip(x, ends):
            q, qd, _ = path_states(self.family, row, end, s, sd, sdd)
            theta.append(q.T)
            rate.append((qd * r._dt[i][:, None]).T)
        out = (np.ascontiguousarray(theta), np.ascontiguousarray(rate))
        return out[:derivatives + 1]
