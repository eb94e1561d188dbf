"""The arm's own rate and acceleration limits, one per joint.

``rate_limit`` is one number for every joint (it overrides the URDF), a list with one number
per joint, or ``"urdf"``: each joint's ``<limit velocity>`` (Pinocchio's
``model.velocityLimit``, :attr:`planner.model.robot.FreeFlyingRobot.velocity_limit`; the Panda's
2.175 rad/s for joints 1-4 and 2.61 rad/s for 5-7). URDFs carry no acceleration limits, so
``acceleration_limit`` is a number or a list. The paper's 60 deg/s and 60 deg/s^2 of eq. (6.1)
are the defaults.

The limits hold over the whole motion, not only at sample times: ``L_rate`` and ``L_acc`` of F
are the excess of provable peak bounds (:func:`bound_excess`), and a saved plan's peaks are
re-checked densely (:func:`check_limits`, result.json ``limits``; a plan over a limit is
flagged, exit 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.errors import TaskError
from planner.core.ranges import LIMIT_RANGE, check_range
from planner.model.robot import FreeFlyingRobot
from planner.paths.retiming import path_states

#: ``rate_limit`` value meaning "each joint's URDF ``<limit velocity>``".
URDF_LIMIT = "urdf"


def positive_number(name, value) -> float:
    """``value`` as a float; :class:`TaskError` unless it is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise TaskError(f"{name} must be a number, got {value!r}")
    if not (np.isfinite(value) and value > 0):
        raise TaskError(f"{name} must be a finite number > 0, got {value}")
    return float(value)


def checked_limit(name, value, urdf: bool):
    """A limit as given: a float > 0, a read-only array of floats > 0, or "urdf" if allowed."""
    if isinstance(value, str):
        if urdf and value == URDF_LIMIT:
            return value
        raise TaskError(f"{name} must be a number, a list with one number per joint"
                        + (f" or \"{URDF_LIMIT}\"" if urdf else "") + f", got {value!r}")
    if np.ndim(value) == 0:
        return check_range(name, positive_number(name, value), LIMIT_RANGE, TaskError)
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TaskError(f"{name} must be a list of numbers, got {value!r}") from None
    if arr.size == 0 or not np.all(np.isfinite(arr) & (arr > 0)):
        raise TaskError(f"{name} must hold finite numbers > 0, got {arr.tolist()}")
    for v in arr:
        check_range(name, float(v), LIMIT_RANGE, TaskError)
    arr.flags.writeable = False
    return arr


def joint_limits(rate_limit, acceleration_limit, robot: FreeFlyingRobot):
    """The limits of each joint of ``robot``: ``(rate (n,), acceleration (n,))``.

    A scalar applies to every joint; ``"urdf"`` takes the URDF's ``<limit velocity>``.

    Raises
    ------
    TaskError
        If a list does not have one value per joint, or ``"urdf"`` is asked and a joint of the
        URDF has no usable velocity limit.
    """
    n = robot.n_joints
    if isinstance(rate_limit, str):
        rate = np.asarray(robot.velocity_limit, dtype=float)
        bad = np.flatnonzero(~(np.isfinite(rate) & (rate > 0)))
        if bad.size:
            raise TaskError(f"rate_limit = \"{URDF_LIMIT}\" but joint {robot.joint_names[bad[0]]} "
                            f"of {robot.urdf_path.name} has <limit velocity={rate[bad[0]]:g}>; "
                            "give rate_limit as a number or a list")
    else:
        rate = np.broadcast_to(np.asarray(rate_limit, dtype=float), (n,)) \
            if np.ndim(rate_limit) == 0 else np.asarray(rate_limit, dtype=float)
    acc = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,)) \
        if np.ndim(acceleration_limit) == 0 else np.asarray(acceleration_limit, dtype=float)
    for name, value in (("rate_limit", rate), ("acceleration_limit", acc)):
        if value.shape != (n,):
            raise TaskError(f"{name} has {value.size} values but the robot has {n} joints "
                            f"({', '.join(robot.joint_names)}); give one number or {n}")
    rate, acc = np.array(rate), np.array(acc)
    rate.flags.writeable = False
    acc.flags.writeable = False
    return rate, acc


#: Relative tolerance of the limit checks of a saved plan: the refine stage stops on the kink of
#: the penalty, a bound 1e-13 over the limit (measured on the paper case at 4 s).
LIMIT_TOLERANCE = 1e-9
#: Samples of the dense check of a saved plan's peaks (then refined between samples).
PEAK_SAMPLES = 2001


def bound_excess(trajectory, shape, theta_final, rate_limit, acceleration_limit):
    """``L_rate`` and ``L_acc`` (P,): the summed excess of the provable peak bounds.

    ``sum_i max(B_i - limit_i, 0)`` with ``B_i`` from
    :meth:`planner.paths.family.TrajectoryFamily.peak_derivative_bounds` (>= the peak of joint i
    over all of [0, t_f], not only at sample times), so a zero term proves the plan within
    its limits everywhere (:meth:`~planner.paths.family.TrajectoryFamily.peak_excess`).
    """
    return trajectory.peak_excess(shape, rate_limit, acceleration_limit,
                                  theta_final=theta_final)


#: How far inside its limit a local stage keeps each provable peak bound (relative), in SLSQP's
#: inequality constraints (:func:`peak_slack`): SLSQP ends on an active constraint to its own
#: tolerance, and the reach's settling then moves Theta_d by the residual miss (the refine's
#: :func:`planner.dynamics.reach.settle_reach`, the attitude stage's Gauss-Newton steps; both
#: ~1e-8 m). Without a margin an active bound ended 1e-8 over its limit (the paper case at 4 s),
#: which :data:`LIMIT_TOLERANCE` (1e-9) does not accept; 1e-6 is a hundred times that and
#: gives up a millionth of each limit. It is a margin on the bound, not a tolerance: whether a
#: plan is within its limits is ``peak_slack(..., margin=0) >= 0``.
SLSQP_LIMIT_MARGIN = 1e-6


def peak_slack(trajectory, shape, theta_final, rate_limit, acceleration_limit,
               margin: float = SLSQP_LIMIT_MARGIN) -> np.ndarray:
    """``limit (1 - margin) - bound`` (P, 2n) of rows: the rates [rad/s], then the accelerations.

    The one way the local stages (:mod:`planner.solve.refine`, :mod:`planner.solve.attitude`)
    put the joint limits into SLSQP: ``>= 0`` as inequality constraints. The bounds are
    :meth:`planner.paths.family.TrajectoryFamily.peak_derivative_bounds`, which hold at every t,
    so a plan that keeps them is within its limits everywhere, and they need no rollout (a
    Jacobian is a cheap batch). F's rate and acceleration terms are penalties, which SLSQP
    trades against the rest of F when that pays (the UR5 with 2 generations ended 6e-5 rad/s
    over its rate limit between samples when they were the only bound).
    """
    n = trajectory.n_joints
    limits = np.concatenate([np.broadcast_to(rate_limit, n),
                             np.broadcast_to(acceleration_limit, n)]) * (1.0 - margin)
    rate, acc = trajectory.peak_derivative_bounds(shape, theta_final)
    return limits - np.concatenate([rate, acc], axis=1)


#: A sampled local maximum of a joint's |rate| or |acceleration| within this fraction of the
#: joint's sampled peak is refined (:func:`_refined_peaks`): a time-optimal law holds a limit
#: almost everywhere, so its true peak may lie between any two samples near the limit, not
#: only next to the largest sample.
CANDIDATE_WINDOW = 1e-3
#: At most this many candidates per joint are refined (the largest).
MAX_CANDIDATES = 4000


def _candidates(values) -> tuple:
    """``(sample index, joint)`` (K,) each: the local maxima of |values| (T, n) worth refining."""
    mag = np.abs(values)
    left = np.vstack([np.full((1, mag.shape[1]), -np.inf), mag[:-1]])
    right = np.vstack([mag[1:], np.full((1, mag.shape[1]), -np.inf)])
    near = (mag >= left) & (mag >= right) & (mag >= (1.0 - CANDIDATE_WINDOW) * mag.max(axis=0))
    rows, cols = [], []
    for i in range(mag.shape[1]):
        j = np.flatnonzero(near[:, i])
        j = j[np.argsort(mag[j, i])[::-1][:MAX_CANDIDATES]]
        rows.append(j)
        cols.append(np.full(j.size, i))
    return np.concatenate(rows), np.concatenate(cols)


def _refined_peaks(evaluate, t, values, iterations: int = 60):
    """Peak |values| per joint: the grid's near-peak local maxima refined by golden section.

    ``values`` (T, n) at grid ``t``; ``evaluate(times)`` gives the same quantity (T, n) at any
    times. Each candidate (:func:`_candidates`) is searched on the two grid intervals around
    it. Returns (peak (n,), time (n,)).
    """
    n = values.shape[1]
    j, cols = _candidates(values)
    lo, hi = t[np.maximum(j - 1, 0)], t[np.minimum(j + 1, t.size - 1)]
    pick = np.arange(j.size)

    def at(times):  # |value| of joint cols[k] at times[k]
        return np.abs(evaluate(times)[pick, cols])

    ratio = 0.5 * (np.sqrt(5.0) - 1.0)
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = at(a), at(b)
    for _ in range(iterations):
        left = fa > fb  # the maximum is in [lo, b]
        hi, lo = np.where(left, b, hi), np.where(left, lo, a)
        a_new, b_new = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        moved = np.where(left, a_new, b_new)
        fm = at(moved)
        fa, fb, a, b = (np.where(left, fm, fb), np.where(left, fa, fm),
                        np.where(left, a_new, b), np.where(left, a, b_new))
    grid_j = np.argmax(np.abs(values), axis=0)
    peak, when = np.abs(values[grid_j, np.arange(n)]), t[grid_j]
    best, best_t = np.maximum(fa, fb), np.where(fa > fb, a, b)
    for i in range(n):
        mine = np.flatnonzero(cols == i)
        if mine.size:
            k = mine[np.argmax(best[mine])]
            if best[k] > peak[i]:
                peak[i], when[i] = best[k], best_t[k]
    return peak, when


def _family_derivative(trajectory, x, theta_final, order: int):
    """``times -> derivative order`` (T, n) of the member ``x`` of ``trajectory``."""
    end = np.asarray(theta_final)[None]
    return lambda times: trajectory.evaluate(np.asarray(x)[None], times, derivatives=order,
                                             theta_final=end)[order][0]


def _below(values, limit) -> bool:
    return bool(np.all(values <= limit * (1.0 + LIMIT_TOLERANCE)))


@dataclass(frozen=True, eq=False)
class LimitCheck:
    """The peaks of a saved plan's joint rates and accelerations, against the limits.

    Attributes
    ----------
    rate_peak, acceleration_peak : ndarray (n,)
        Peak |theta_dot| [rad/s] and |theta_ddot| [rad/s^2] of each joint over the motion: a
        dense grid, each near-peak local maximum refined between its samples by golden section.
    rate_peak_t, acceleration_peak_t : ndarray (n,)
        When they occur [s].
    rate_bound, acceleration_bound : ndarray (n,)
        The provable bounds of those peaks (:func:`bound_excess`; >= the peak at every t).
    rate_limit, acceleration_limit : ndarray (n,)
    samples : int
        Grid size per segment.
    """

    rate_peak: np.ndarray
    rate_peak_t: np.ndarray
    acceleration_peak: np.ndarray
    acceleration_peak_t: np.ndarray
    rate_bound: np.ndarray
    acceleration_bound: np.ndarray
    rate_limit: np.ndarray
    acceleration_limit: np.ndarray
    samples: int

    @property
    def within(self) -> bool:
        """No joint's peak rate or acceleration exceeds its limit (:data:`LIMIT_TOLERANCE`)."""
        return _below(self.rate_peak, self.rate_limit) and _below(self.acceleration_peak,
                                                                  self.acceleration_limit)

    @property
    def proved(self) -> bool:
        """The bounds are within the limits: the plan is within them at every t, proved."""
        return _below(self.rate_bound, self.rate_limit) and _below(self.acceleration_bound,
                                                                   self.acceleration_limit)

    def excess(self) -> tuple:
        """``(L_rate, L_acc)``: the summed excess of the bounds over the limits, as F reports it.

        ``sum_i max(bound_i - limit_i, 0)``, each joint's counted only beyond the
        :data:`LIMIT_TOLERANCE` :attr:`proved` allows: so a reported term is 0 exactly when the
        plan is proved within its limits, and F, the summary and ``proved`` say the same.
        """
        def over(bound, limit):
            beyond = bound > limit * (1.0 + LIMIT_TOLERANCE)
            return float(np.where(beyond, bound - limit, 0.0).sum())
        return (over(self.rate_bound, self.rate_limit),
                over(self.acceleration_bound, self.acceleration_limit))

    def warning(self, joint_names) -> str | None:
        """One line naming the joint most over its limit, or None when within."""
        if self.within:
            return None
        over = [(self.rate_peak / self.rate_limit, "rate", "rad/s", self.rate_peak,
                 self.rate_peak_t, self.rate_limit),
                (self.acceleration_peak / self.acceleration_limit, "acceleration", "rad/s^2",
                 self.acceleration_peak, self.acceleration_peak_t, self.acceleration_limit)]
        ratio, kind, unit, peak, when, limit = max(over, key=lambda o: o[0].max())
        i = int(np.argmax(ratio))
        return (f"limits exceeded: joint {joint_names[i]} peaks at {kind} {peak[i]:.6g} {unit} "
                f"at t = {when[i]:.3f} s, over its limit {limit[i]:.6g} "
                f"(+{(ratio[i] - 1.0) * 100:.3g} %)")

    def as_dict(self) -> dict:
        """The ``limits`` entry of result.json."""
        out = {k: np.asarray(getattr(self, k), dtype=float).tolist() for k in (
            "rate_peak", "rate_peak_t", "acceleration_peak", "acceleration_peak_t",
            "rate_bound", "acceleration_bound")}
        return {**out, "samples": self.samples, "within": self.within, "proved": self.proved}


def law_peaks(family, shape, theta_final, retiming) -> tuple:
    """Peak |rate| and |acceleration| (n,) each, and their times [s], of a path on a time law.

    ``(rate, rate_t, acceleration, acceleration_t)``: the law's dense grid
    (:meth:`~planner.paths.retiming.Retiming.dense`, both sides of each grid time, where the
    accelerations jump), each joint's near-peak local maxima refined between their neighbouring
    samples by golden section, as :func:`check_limits` does for a family's own timing.
    """
    t, s, sdot, sddot = retiming.dense()
    _, rate, acc = path_states(family, shape, theta_final, s, sdot, sddot)

    def at(order):
        def evaluate(times):
            return path_states(family, shape, theta_final, *retiming.evaluate(times))[order]
        return evaluate

    rate_peak, rate_t = _refined_peaks(at(1), t, rate)
    acc_peak, acc_t = _refined_peaks(at(2), t, acc)
    return rate_peak, rate_t, acc_peak, acc_t


def _retimed_peaks(seg, peaks, bounds):
    """The peaks of a retimed segment (:func:`law_peaks`).

    A time law has no provable bound: its bound is its dense peak.
    """
    rate, rate_t, acc, acc_t = law_peaks(seg.trajectory, seg.shape, seg.theta_final,
                                         seg.retiming)
    for name, value, when in (("rate", rate, rate_t), ("acceleration", acc, acc_t)):
        peaks[name].append((value, when + seg.start_time))
        bounds[name].append(value)


def check_limits(segments, rate_limit, acceleration_limit,
                 samples: int = PEAK_SAMPLES) -> LimitCheck:
    """Peaks of the motion ``segments`` (:class:`planner.paths.segment.Segment`) vs. the limits.

    Each segment's family is re-evaluated at ``samples`` uniform times and each joint's
    near-peak local maxima on that grid are refined between samples; the bounds are the
    segments' provable peak bounds. A retimed segment
    (:attr:`~planner.paths.segment.Segment.retiming`) is checked on its retiming's dense grid
    (:func:`law_peaks`), its bound being that peak.
    """
    peaks = {"rate": [], "acceleration": []}
    bounds = {"rate": [], "acceleration": []}
    for seg in segments:
        if seg.retiming is not None:
            _retimed_peaks(seg, peaks, bounds)
            continue
        traj, x, end = seg.trajectory, np.asarray(seg.shape, float), np.asarray(seg.theta_final)
        t = np.linspace(0.0, traj.duration, samples)
        _, rate, acc = traj.evaluate(x[None], t, derivatives=2, theta_final=end[None])
        for k, (name, values) in enumerate((("rate", rate[0]), ("acceleration", acc[0]))):
            peak, when = _refined_peaks(_family_derivative(traj, x, end, k + 1), t, values)
            peaks[name].append((peak, when + seg.start_time))
        rate_b, acc_b = traj.peak_derivative_bounds(x, theta_final=end[None])
        bounds["rate"].append(rate_b[0])
        bounds["acceleration"].append(acc_b[0])

    def worst(name):
        value = np.stack([p for p, _ in peaks[name]])
        times = np.stack([w for _, w in peaks[name]])
        k = np.argmax(value, axis=0)
        cols = np.arange(value.shape[1])
        return value[k, cols], times[k, cols], np.max(bounds[name], axis=0)

    rate_peak, rate_t, rate_bound = worst("rate")
    acc_peak, acc_t, acc_bound = worst("acceleration")
    return LimitCheck(rate_peak, rate_t, acc_peak, acc_t, rate_bound, acc_bound,
                      np.asarray(rate_limit, float), np.asarray(acceleration_limit, float),
                      samples)
