"""The objective F: a list of named terms, each divided by its scale (eq. (4.1) and beyond).

``F = sum_k term_k / scale_k``. A term is a :class:`Term`: a name, the config key of its scale
in ``[objective]``, a default scale, a unit and a function of the evaluation
:class:`Context`. :data:`TERMS` is the registry; :func:`register_term` adds one, so a new term
is one function and one config key. The built-in terms:

- ``attitude``: ``||dq||``, the vector part of the attitude error quaternion of eq. (3.15),
  ``Q_err = conj(Q_desired) * Q_final``, so ``||dq|| = |sin(phi / 2)|`` for an error angle phi;
  scale ``K_q``, the paper's sin(pi/360) (eq. (6.2)).
- ``position``: ``||dp||`` [m], the base position error; scale ``K_p`` = 2e-3 m.
- ``rate``: ``L_rate = sum_i max_t max(|theta_dot_i(t)| - limit_i, 0)`` [rad/s], the amount by
  which the joint rates exceed their limits (zero inside them); scale ``K_rate`` = 0.01.
- ``acceleration``: the same for accelerations [rad/s^2]; scale ``K_acc`` = 0.01.
- ``reach``: the end-effector miss above the reach tolerance [m] (exact reach only; zero when
  every plan ends on the target, which is what exact reach achieves wherever the seed's IK
  converges); scale ``K_reach`` = 1e-4 m.
- ``clearance``: the shortfall below ``[task] clearance`` of every checked pair of bodies
  (arm vs satellite, arm vs arm, arm vs the bodies of ``[[environment]]``), summed over pairs
  of the peak along the path, from the capsule proxy (:mod:`planner.collision.clearance`);
  scale ``K_clear`` = 1e-3 m (1 mm of shortfall weighs like a 1 degree attitude error).
  Zero for a robot without collision geometry.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from planner.core.errors import ConfigError


@dataclass(frozen=True, eq=False)
class Context:
    """What the terms of F are computed from, for a batch of P plans.

    Attributes
    ----------
    problem : PlanningProblem
    shape : ndarray (P, m)
        The path-shape part of the decision vectors.
    theta_final : ndarray (P, n)
        Final joint angles Theta_d of each plan [rad].
    quaternion_error : ndarray (P, 4)
        ``[d_eta, dq]`` of eq. (3.15).
    position_error : ndarray (P, 3)
        ``p_final - p_desired`` [m].
    reach_miss : ndarray (P,) or None
        End-effector distance from the target at t_f [m] (None unless the reach is exact).
    """

    problem: object
    shape: np.ndarray
    theta_final: np.ndarray
    quaternion_error: np.ndarray
    position_error: np.ndarray
    reach_miss: np.ndarray | None
    _cache: dict = field(default_factory=dict, repr=False)

    def limit_violations(self) -> tuple:
        """``(L_rate, L_acc)`` (P,) of these plans, computed once."""
        if "limits" not in self._cache:
            self._cache["limits"] = self.problem.limit_violations(self.shape, self.theta_final)
        return self._cache["limits"]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Everything the objective computes for a batch of P decision vectors.

    Attributes
    ----------
    fitness : ndarray (P,)
        F; +inf where any term is not finite.
    terms : dict of ndarray (P,)
        Each term of F by name: those of the problem's weights
        (:data:`planner.problem.objective.TERMS`).
    quaternion_error : ndarray (P, 4)
        ``[d_eta, dq]`` of eq. (3.15).
    position_error : ndarray (P, 3)
        ``p_final - p_desired`` [m].
    base_rotation, base_position : ndarray (P, 3, 3), (P, 3)
        Final base pose.
    theta_final : ndarray (P, n)
        Final joint angles Theta_d of each plan [rad].
    reach_miss : ndarray (P,) or None
        End-effector distance from the target at t_f [m] (exact reach only).
    """

    fitness: np.ndarray
    terms: dict
    quaternion_error: np.ndarray
    position_error: np.ndarray
    base_rotation: np.ndarray
    base_position: np.ndarray
    theta_final: np.ndarray
    reach_miss: np.ndarray | None = None


@dataclass(frozen=True)
class Term:
    """One term of F.

    Attributes
    ----------
    name : str
        Key in ``result.json`` ``terms`` and ``weights``.
    config_key : str
        Key of its scale in ``[objective]``.
    default_scale : float
        Scale used when the config does not set one (same unit as the term).
    unit : str
        Unit of the term, for the summary.
    meaning : str
        One line saying what the term measures, for the summary and the docs.
    function : callable
        ``function(context) -> ndarray (P,)``.
    """

    name: str
    config_key: str
    default_scale: float
    unit: str
    meaning: str
    function: Callable


#: Registered terms by name, in the order F sums them.
TERMS: dict[str, Term] = {}


def register_term(term: Term, replace: bool = False) -> Term:
    """Add ``term`` to :data:`TERMS`; returns it.

    Parameters
    ----------
    term : Term
        The term; its ``name`` and ``config_key`` must not be another registered term's.
    replace : bool
        Replace the registered term of the same name (in its place in F's sum). Without it a
        name already registered is a ``ValueError``: a plug-in that replaced a built-in term
        (``attitude``, ``clearance``, ...) would change every plan's F in silence. Registering
        the very same term again is allowed (a module imported twice).
    """
    if not isinstance(term, Term):
        raise TypeError(f"register_term expects a Term, got {type(term).__name__}")
    known = TERMS.get(term.name)
    if known is not None and known is not term and not replace:
        raise ValueError(f"an objective term named {term.name!r} is already registered "
                         f"({known.meaning}); pass replace=True to replace it")
    for other in TERMS.values():
        if other.name != term.name and other.config_key == term.config_key:
            raise ValueError(f"objective term {term.name!r} has the config key "
                             f"{term.config_key!r} of the term {other.name!r}; choose another")
    TERMS[term.name] = term
    return term


class Weights(Mapping):
    """The scale of every registered term (F divides each term by its scale), read-only.

    ``Weights(attitude=..., position=..., rate=..., acceleration=..., **others)``; a term not
    given keeps its :attr:`Term.default_scale`. Scales are also attributes (``w.attitude``).
    """

    __slots__ = ("_values",)

    def __init__(self, **scales):
        unknown = sorted(set(scales) - set(TERMS))
        if unknown:
            raise ConfigError(f"unknown objective term {unknown[0]!r}; terms are: "
                              f"{', '.join(TERMS)}")
        values = {}
        for name, term in TERMS.items():
            value = scales.get(name, term.default_scale)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                    or not (np.isfinite(value) and value > 0):
                raise ConfigError(f"weight {name} must be a finite number > 0, got {value!r}")
            values[name] = float(value)
        object.__setattr__(self, "_values", values)

    def __getitem__(self, name):
        return self._values[name]

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def __getattr__(self, name):
        try:
            return object.__getattribute__(self, "_values")[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        raise AttributeError("Weights are read-only")

    def __reduce__(self):  # pickled as its values (a worker process rebuilds it as they are)
        return (_weights_from_values, (dict(self._values),))

    def __eq__(self, other):
        return isinstance(other, Weights) and self._values == other._values

    def __hash__(self):
        return hash(tuple(self._values.items()))

    def __repr__(self):
        return "Weights(" + ", ".join(f"{k}={v!r}" for k, v in self._values.items()) + ")"

    def as_dict(self) -> dict:
        """The scales keyed by term name."""
        return dict(self._values)

    @classmethod
    def from_config(cls, section: Mapping) -> Weights:
        """Scales from an ``[objective]`` section keyed by :attr:`Term.config_key`."""
        by_key = {term.config_key: name for name, term in TERMS.items()}
        return cls(**{by_key[k]: v for k, v in section.items() if k in by_key})


def _weights_from_values(values: dict) -> Weights:
    weights = object.__new__(Weights)
    object.__setattr__(weights, "_values", dict(values))
    return weights


def quaternion_error(desired_wxyz: np.ndarray, final_wxyz: np.ndarray) -> np.ndarray:
    """Attitude error quaternion of eq. (3.15), ``[d_eta, dq_x, dq_y, dq_z]`` (..., 4).

    ``d_eta = eta_0 eta_f + q_0 . q_f`` and ``dq = eta_0 q_f - eta_f q_0 - q_0 x q_f``, i.e. the
    product ``conj(Q_0) * Q_f``: the final attitude seen from the desired one.
    """
    desired_wxyz, final_wxyz = np.broadcast_arrays(np.asarray(desired_wxyz, dtype=float),
                                                   np.asarray(final_wxyz, dtype=float))
    e0, a, b, c = np.moveaxis(desired_wxyz, -1, 0)
    ef, x, y, z = np.moveaxis(final_wxyz, -1, 0)
    out = np.empty(final_wxyz.shape)
    out[..., 0] = e0 * ef + (a * x + b * y + c * z)
    # eta_0 q_f - eta_f q_0 - q_0 x q_f, component by component
    out[..., 1] = e0 * x - ef * a - (b * z - c * y)
    out[..., 2] = e0 * y - ef * b - (c * x - a * z)
    out[..., 3] = e0 * z - ef * c - (a * y - b * x)
    return out


def attitude_degrees(vector_norm) -> np.ndarray:
    """The rotation angle [deg] of an error quaternion whose vector part has norm ``||dq||``."""
    return np.degrees(2.0 * np.arcsin(np.minimum(1.0, np.asarray(vector_norm, dtype=float))))


def combine(terms: dict, weights: Weights) -> np.ndarray:
    """``F = sum(term / weight)``, with any non-finite result replaced by +inf."""
    total = sum(terms[name] / weights[name] for name in terms)
    return np.where(np.isfinite(total), total, np.inf)


def _attitude(ctx: Context) -> np.ndarray:
    return np.linalg.norm(ctx.quaternion_error[:, 1:], axis=1)


def _position(ctx: Context) -> np.ndarray:
    return np.linalg.norm(ctx.position_error, axis=1)


def _rate(ctx: Context) -> np.ndarray:
    return ctx.limit_violations()[0]


def _acceleration(ctx: Context) -> np.ndarray:
    return ctx.limit_violations()[1]


def _clearance(ctx: Context) -> np.ndarray:
    term = ctx.problem.clearance_term
    if term is None:
        return np.zeros(ctx.shape.shape[0])
    penalty = term.penalty(ctx.problem.trajectory, ctx.shape, ctx.theta_final,
                           ctx.problem.clearance_thresholds)
    if term.environment is not None:
        penalty = penalty + ctx.problem.environment_penalty(ctx.shape, ctx.theta_final)
    return penalty


def _reach(ctx: Context) -> np.ndarray:
    if ctx.reach_miss is None:
        return np.zeros(ctx.shape.shape[0])
    return np.maximum(ctx.reach_miss - ctx.problem.reach_tolerance, 0.0)


for _term in (
        Term("attitude", "K_q", float(np.sin(np.pi / 360.0)), "",
             "||dq|| = sin(phi/2) of the final base attitude error phi, eq. (3.15)", _attitude),
        Term("position", "K_p", 2e-3, "m", "||dp||, the final base position error", _position),
        Term("rate", "K_rate", 0.01, "rad/s",
             "joint rates above their limits (summed peak excess; 0 = within)", _rate),
        Term("acceleration", "K_acc", 0.01, "rad/s^2",
             "joint accelerations above their limits (0 = within)", _acceleration),
        Term("reach", "K_reach", 1e-4, "m",
             "end-effector miss above the reach tolerance (0 = on target)", _reach),
        Term("clearance", "K_clear", 1e-3, "m",
             "shortfall of the bodies' distances below the clearance (0 = clear)", _clearance)):
    register_term(_term)
del _term
