"""Trajectory families: what a path family gives the rollout, limits, replay and report.

A family is the set of rest-to-rest joint paths from ``theta_initial`` to ``theta_final`` in
``duration`` seconds, indexed by a *shape* vector ``x`` of :attr:`TrajectoryFamily.dimension`
numbers (the decision the optimizer searches, before the final joints of exact reach). Every
member starts and ends at rest, inside the joint limits. What the rest of the planner needs:

- :meth:`TrajectoryFamily.evaluate_by_joint` (and :meth:`~TrajectoryFamily.evaluate`): angles,
  rates and accelerations of many shapes at many times, optionally with a final joint state per
  row (exact reach plans ``theta_final`` with the path);
- :meth:`TrajectoryFamily.peak_derivative_bounds`: bounds provably >= the peak ``|theta_dot|``
  and ``|theta_ddot|`` over all of ``[0, t_f]`` (the limits are checked on them);
- :meth:`TrajectoryFamily.shape_box` and :meth:`TrajectoryFamily.neutral_shape`: the search box
  and the plain path (the correction segment, the exact-reach start);
- :meth:`TrajectoryFamily.coefficients` / :meth:`TrajectoryFamily.from_coefficients`: the shape
  in the units a user reads and writes (``--coefficients``, result.json ``coefficients``);
- :meth:`TrajectoryFamily.describe` and :func:`family_from_description`: the family in
  result.json (``trajectory_family``), so that export and replay rebuild it.

A new family is one module: a frozen dataclass subclass of :class:`TrajectoryFamily` whose extra
fields (with defaults) are its options, decorated with :func:`register_family`; its options are
then ``[trajectory]`` config keys, next to ``kind``.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from planner.core.errors import TaskError

#: Registered families by name (``[trajectory] kind``).
FAMILIES: dict = {}

_BASE_FIELDS = ("theta_initial", "theta_final", "lower", "upper", "duration")


def register_family(cls):
    """Class decorator: make a :class:`TrajectoryFamily` subclass available by ``cls.kind``."""
    if not (isinstance(cls, type) and issubclass(cls, TrajectoryFamily)):
        raise TypeError("register_family takes a TrajectoryFamily subclass")
    if not isinstance(getattr(cls, "kind", None), str) or not cls.kind:
        raise TypeError(f"{cls.__name__}.kind must be a non-empty string")
    FAMILIES[cls.kind] = cls
    return cls


def family_class(kind: str) -> type:
    """The registered family ``kind``; a :class:`TaskError` naming the choices otherwise."""
    try:
        return FAMILIES[kind]
    except (KeyError, TypeError):
        raise TaskError(f"unknown trajectory kind {kind!r}; choose one of "
                        f"{', '.join(map(repr, FAMILIES))}") from None


def family_options(kind: str) -> dict:
    """Option names of family ``kind`` with their defaults (its ``[trajectory]`` keys)."""
    cls = family_class(kind)
    return {f.name: f.default for f in dataclasses.fields(cls) if f.name not in _BASE_FIELDS}


def build_family(kind: str, theta_initial, theta_final, lower, upper, duration: float,
                 options=None) -> TrajectoryFamily:
    """The family ``kind`` with these boundary conditions and ``options`` (a mapping)."""
    options = dict(options or {})
    valid = family_options(kind)
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise TaskError(f"trajectory kind {kind!r} has no option {unknown[0]!r}; its options: "
                        f"{', '.join(valid) or 'none'}")
    return family_class(kind)(np.asarray(theta_initial, float), np.asarray(theta_final, float),
                              np.asarray(lower, float), np.asarray(upper, float),
                              float(duration), **options)


def family_from_description(description, theta_initial, theta_final, lower, upper,
                            duration: float) -> TrajectoryFamily:
    """Rebuild a family from :meth:`TrajectoryFamily.describe` (``None``: the paper's)."""
    description = dict(description or {"kind": "paper"})
    kind = description.pop("kind", "paper")
    return build_family(kind, theta_initial, theta_final, lower, upper, duration, description)


@dataclass(frozen=True, eq=False)
class TrajectoryFamily(abc.ABC):
    """Rest-to-rest joint paths from ``theta_initial`` to ``theta_final`` in ``duration``.

    Parameters
    ----------
    theta_initial, theta_final : ndarray, shape (n,)
        Joint angles at t = 0 and t = t_f [rad], strictly inside the limits.
    lower, upper : ndarray, shape (n,)
        Joint position limits [rad]; every member of the family stays within them.
    duration : float
        t_f [s].
    """

    kind: ClassVar[str] = ""

    theta_initial: np.ndarray
    theta_final: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    duration: float

    def __post_init__(self):
        for name in ("theta_initial", "theta_final", "lower", "upper"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        n = self.lower.shape[0]
        if any(getattr(self, k).shape != (n,) for k in ("theta_initial", "theta_final",
                                                         "upper")):
            raise TaskError("joint arrays must all have one value per joint")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise TaskError(f"duration must be a finite number > 0 s, got {self.duration}")
        for name in ("theta_initial", "theta_final"):
            value = getattr(self, name)
            bad = np.flatnonzero(~((value > self.lower) & (value < self.upper)))
            if bad.size:
                i = bad[0]
                raise TaskError(
                    f"{name.replace('_', ' ')} of joint {i + 1} is {value[i]:.6g} rad, outside "
                    f"the open limit interval ({self.lower[i]:.6g}, {self.upper[i]:.6g})")

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return self.lower.shape[0]

    @property
    @abc.abstractmethod
    def dimension(self) -> int:
        """Size m of the shape vector."""

    @abc.abstractmethod
    def evaluate_by_joint(self, x, t, derivatives: int = 2, theta_final=None) -> tuple:
        """Angles (and derivatives) of shapes ``x`` (P, m) at times ``t`` (T,): (P, n, T) each.

        ``theta_final`` (P, n) gives each row its own final joints (the family's by default).
        The time axis is last and the arrays C-contiguous (the rollout's layout). A row's
        result must not depend on the rows beside it.
        """

    @abc.abstractmethod
    def peak_derivative_bounds(self, x, theta_final=None) -> tuple:
        """Bounds (P, n) each, provably >= the peak |theta_dot| and |theta_ddot| on [0, t_f]."""

    def peak_excess(self, x, rate_limit, acceleration_limit, theta_final=None) -> tuple:
        """``(L_rate, L_acc)`` (P,): ``sum_i max(bound_i - limit_i, 0)`` of those bounds.

        What F's rate and acceleration terms are; a family may compute it faster than its
        bounds (e.g. skip a joint that is clearly within), as long as the value is the same.
        """
        rate, acc = self.peak_derivative_bounds(x, theta_final=theta_final)
        return (np.maximum(rate - rate_limit, 0.0).sum(axis=-1),
                np.maximum(acc - acceleration_limit, 0.0).sum(axis=-1))

    def shape_box(self, search_bound: float) -> tuple:
        """Lower and upper corners (m,) of the shape's search box (``[search] bound``)."""
        return (np.full(self.dimension, -float(search_bound)),
                np.full(self.dimension, float(search_bound)))

    def neutral_shape(self) -> np.ndarray:
        """The plain path of the family (zeros: the family's simplest member)."""
        return np.zeros(self.dimension)

    def coefficients(self, x) -> np.ndarray:
        """The shape in the units a user reads (result.json ``coefficients``)."""
        return np.asarray(x, dtype=float).copy()

    def from_coefficients(self, coefficients) -> np.ndarray:
        """Inverse of :meth:`coefficients` (``--coefficients``)."""
        return np.asarray(coefficients, dtype=float).copy()

    def checked_coefficients(self, coefficients, noun: str, per_joint: str) -> np.ndarray:
        """``coefficients`` as a flat float vector of the shape's size, all finite.

        The check :meth:`from_coefficients` implementations share; ``noun`` and ``per_joint``
        name what the user gives (e.g. ``"control points"``, ``"4"``) in the error.
        """
        values = np.asarray(coefficients, dtype=float).reshape(-1)
        if values.size != self.dimension:
            raise TaskError(f"expected {self.dimension} {noun} ({per_joint} for each of "
                            f"{self.n_joints} joints), got {values.size}")
        if not np.all(np.isfinite(values)):
            raise TaskError(f"{noun} must be finite numbers")
        return values

    def options(self) -> dict:
        """The family's own options (its dataclass fields beyond the boundary conditions)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in _BASE_FIELDS}

    def describe(self) -> dict:
        """``{"kind": ..., **options}``: what result.json records to rebuild the family."""
        return {"kind": self.kind, **self.options()}

    def with_endpoints(self, theta_initial, theta_final, duration: float | None = None):
        """The same family (kind, options, limits) between other joint states."""
        return dataclasses.replace(self, theta_initial=np.asarray(theta_initial, float),
                                   theta_final=np.asarray(theta_final, float),
                                   duration=self.duration if duration is None else duration)

    def evaluate(self, x, t, derivatives: int = 2, theta_final=None) -> tuple:
        """:meth:`evaluate_by_joint` with the time axis in the middle: (P, T, n) each.

        Parameters
        ----------
        x : array_like, shape (P, m) or (m,)
            Shapes.
        t : array_like, shape (T,)
            Times [s].
        derivatives : int
            0, 1 or 2: how many time derivatives to return.
        theta_final : array_like (P, n), optional
            Per-row final joint angles; the family's own by default.

        Returns
        -------
        tuple of ndarray, each of shape (P, T, n)
            ``theta`` [rad], then ``theta_dot`` [rad/s] and ``theta_ddot`` [rad/s^2] as asked.
        """
        return tuple(a.transpose(0, 2, 1)
                     for a in self.evaluate_by_joint(x, t, derivatives, theta_final))

    def checked(self, x) -> np.ndarray:
        """``x`` as a (P, m) float array; a :class:`TaskError` if m is not the dimension."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[-1] != self.dimension:
            raise TaskError(f"expected {self.dimension} shape coefficients for the "
                            f"{self.kind!r} trajectory family, got {x.shape[-1]}")
        return x

