"""The particle-swarm kernels: pure array updates shared by the swarm optimizers.

Velocity rules, clamping, box handling and the multi-swarm PSO's elite bookkeeping and mutation
(paper section 5). Each kernel is a pure function of arrays (random draws are passed in), so the
optimizers' state machines (:mod:`planner.optimizers.pso`, :mod:`planner.optimizers.sapso`,
:mod:`planner.optimizers.mspso`) only orchestrate them.
"""

from __future__ import annotations

import numpy as np


def clamp_velocity(velocity: np.ndarray, v_max: np.ndarray) -> np.ndarray:
    """Clip every velocity component to ``[-v_max, v_max]`` (per dimension).

    Parameters
    ----------
    velocity : numpy.ndarray
        Shape ``(..., D)``.
    v_max : numpy.ndarray
        Shape ``(D,)``, positive: largest allowed step per generation.

    Returns
    -------
    numpy.ndarray
        Clipped copy of `velocity`.
    """
    return np.clip(velocity, -v_max, v_max)


def confine_to_box(
    position: np.ndarray, velocity: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Clip positions to the box and zero the velocity components that hit a wall.

    A particle that leaves the box through face ``d`` is put back on that face and its velocity
    component ``d`` is set to zero ("absorbing walls"), so it does not keep pushing outwards.

    Parameters
    ----------
    position, velocity : numpy.ndarray
        Shape ``(..., D)``.
    lower, upper : numpy.ndarray
        Shape ``(D,)``.

    Returns
    -------
    position, velocity : numpy.ndarray
        New arrays; positions inside the closed box.
    """
    clipped = np.clip(position, lower, upper)
    velocity = np.where(clipped != position, 0.0, velocity)
    return clipped, velocity


def swarm_spread(positions: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest per-dimension extent of a set of points, in box widths.

    Parameters
    ----------
    positions : numpy.ndarray
        Shape ``(n, D)``.
    lower, upper : numpy.ndarray
        Shape ``(D,)``.

    Returns
    -------
    float
        ``max_d (max_i x_id - min_i x_id) / (upper_d - lower_d)``, in ``[0, 1]`` for points
        inside the box.
    """
    extent = positions.max(axis=0) - positions.min(axis=0)
    return float(np.max(extent / (upper - lower)))


def constriction_factor(phi: float) -> float:
    """Clerc's constriction coefficient ``chi = 2 / (phi - 2 + sqrt(phi^2 - 4 phi))``.

    Parameters
    ----------
    phi : float
        Sum of the learning factors, e.g. ``c1 + c2``.

    Returns
    -------
    float
        ``chi`` for ``phi > 4`` (0.72984 for ``phi = 4.1``); 1.0 for ``phi <= 4``, where the
        unconstricted update is already convergent.
    """
    if phi <= 4.0:
        return 1.0
    return 2.0 / (phi - 2.0 + np.sqrt(phi * phi - 4.0 * phi))


def velocity_update(
    velocity: np.ndarray,
    position: np.ndarray,
    personal_best: np.ndarray,
    guide: np.ndarray,
    inertia: float,
    c1: float,
    c2: float,
    r1: np.ndarray,
    r2: np.ndarray,
) -> np.ndarray:
    """Global-best PSO velocity ``w v + c1 r1 (p - x) + c2 r2 (g - x)`` (pure, no clamping).

    Parameters
    ----------
    velocity, position, personal_best : numpy.ndarray
        Shape ``(n, D)``.
    guide : numpy.ndarray
        Social attractor: shape ``(D,)`` (one global best) or ``(n, D)`` (one per particle).
    inertia : float
        Inertia weight ``w``.
    c1, c2 : float
        Cognitive and social learning factors.
    r1, r2 : numpy.ndarray
        Shape ``(n, D)`` uniform ``[0, 1)`` draws.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, D)``: new velocity.
    """
    return inertia * velocity + c1 * r1 * (personal_best - position) + c2 * r2 * (guide - position)


def child_velocity_update(
    velocity: np.ndarray,
    position: np.ndarray,
    personal_best: np.ndarray,
    swarm_best: np.ndarray,
    elite_best: np.ndarray,
    inertia: np.ndarray,
    c1: float,
    c2: float,
    c3: float,
    r: np.ndarray,
) -> np.ndarray:
    """The child velocity of eq. (5.1), all child swarms at once (pure, no clamping).

    Parameters
    ----------
    velocity, position, personal_best : numpy.ndarray
        Shape ``(nS, N_s, D)``.
    swarm_best : numpy.ndarray
        Shape ``(nS, D)``: ``g_best`` of each child swarm.
    elite_best : numpy.ndarray
        Shape ``(D,)``: ``e_best``, the elite swarm's best personal best.
    inertia : numpy.ndarray
        Shape ``(nS,)``: ``omega_j`` of each child swarm.
    c1, c2, c3 : float
        Learning factors.
    r : numpy.ndarray
        Shape ``(3, nS, N_s, D)``: uniform draws ``r1, r2, r3``.

    Returns
    -------
    numpy.ndarray
        Shape ``(nS, N_s, D)``: new velocities.
    """
    r1, r2, r3 = r
    return (
        np.asarray(inertia, dtype=float)[:, None, None] * velocity
        + c1 * r1 * (personal_best - position)
        + c2 * r2 * (swarm_best[:, None, :] - position)
        + c3 * r3 * (elite_best - position)
    )


def child_velocity_limit(
    elite_best_positions: np.ndarray,
    width: np.ndarray,
    velocity_clamp: float,
    elite_fraction: float | None,
) -> np.ndarray:
    """Per-dimension velocity cap of the child swarms.

    Parameters
    ----------
    elite_best_positions : numpy.ndarray
        Shape ``(N_e, D)``: personal bests of the elite swarm.
    width : numpy.ndarray
        Shape ``(D,)``: ``upper - lower``.
    velocity_clamp : float
        Hard cap [box widths].
    elite_fraction : float or None
        Fraction of the elite extent; ``None`` for the hard cap only.

    Returns
    -------
    numpy.ndarray
        Shape ``(D,)``: ``min(velocity_clamp * width, max(elite_fraction * extent,
        sqrt(eps) * width))`` with ``extent`` the max - min of the elite personal bests.
    """
    cap = velocity_clamp * width
    if elite_fraction is None:
        return cap
    extent = elite_best_positions.max(axis=0) - elite_best_positions.min(axis=0)
    floor = np.sqrt(np.finfo(float).eps) * width
    return np.minimum(cap, np.maximum(elite_fraction * extent, floor))


def initial_elite(child_f: np.ndarray, elite_size: int) -> np.ndarray:
    """Step 2: indices of the best `elite_size` child particles over all child swarms.

    Parameters
    ----------
    child_f : numpy.ndarray
        Shape ``(nS * N_s,)``: values of all child particles, swarm after swarm.
    elite_size : int
        ``N_e``.

    Returns
    -------
    numpy.ndarray
        Shape ``(N_e,)`` flat indices, best first (ties: lower index first).
    """
    return np.argsort(child_f, kind="stable")[:elite_size]


def replace_worst(elite_f: np.ndarray, candidate_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step 5: pair the best candidates with the worst elite members they beat.

    The best candidate is paired with the worst elite member, the second best with the second
    worst, and so on; a pair is kept only if the candidate is strictly better. The result is
    the same as keeping the best ``N_e`` of the union, without duplicating any particle.

    Parameters
    ----------
    elite_f : numpy.ndarray
        Shape ``(N_e,)``: elite personal-best values.
    candidate_f : numpy.ndarray
        Shape ``(nS,)``: values of the particles submitted by the child swarms.

    Returns
    -------
    elite_index, candidate_index : numpy.ndarray
        Equal-length integer arrays: elite member ``elite_index[k]`` is replaced by candidate
        ``candidate_index[k]``.
    """
    worst_first = np.argsort(-elite_f, kind="stable")
    best_first = np.argsort(candidate_f, kind="stable")
    m = min(worst_first.size, best_first.size)
    worst_first, best_first = worst_first[:m], best_first[:m]
    keep = candidate_f[best_first] < elite_f[worst_first]
    return worst_first[keep], best_first[keep]


def mutation(
    f_now: np.ndarray,
    f_previous: np.ndarray,
    epsilon: float,
    u: np.ndarray,
    z: np.ndarray,
    delta: float,
    sigma: float,
    width: np.ndarray,
) -> np.ndarray:
    """Our reading of eq. (5.3): the mutagenic factor ``delta_i`` added to each elite position.

    ``Delta f_i = |f(a_i^k) - f(a_i^(k-1))|``. A particle with ``Delta f_i <= epsilon``
    (stagnating; also two equal infinite values) gets ``U(-delta, delta)`` box widths in every
    dimension; any other particle, and one without a previous value (``nan``), gets
    ``N(0, sigma)`` box widths.

    Parameters
    ----------
    f_now, f_previous : numpy.ndarray
        Shape ``(N_e,)``: values at the current and previous generation (``nan``: unknown).
    epsilon : float
        Stagnation threshold [objective units].
    u : numpy.ndarray
        Shape ``(N_e, D)`` uniform ``[0, 1)`` draws.
    z : numpy.ndarray
        Shape ``(N_e, D)`` standard-normal draws.
    delta, sigma : float
        Uniform half-width and Gaussian standard deviation [box widths].
    width : numpy.ndarray
        Shape ``(D,)``: ``upper - lower``.

    Returns
    -------
    numpy.ndarray
        Shape ``(N_e, D)``: displacement to add to the elite positions.
    """
    with np.errstate(invalid="ignore"):
        stagnant = (f_now == f_previous) | (np.abs(f_now - f_previous) <= epsilon)
    kick = (2.0 * u - 1.0) * delta * width
    jitter = z * sigma * width
    return np.where(stagnant[:, None], kick, jitter)
