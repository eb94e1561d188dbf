"""The paper family's peak bounds as one compiled loop per row and joint (numba).

:func:`planner.paths.paper.peak_bounds` states them in numpy: Bernstein hulls of ``s``,
``s_dot`` and ``s_ddot`` on every piece of [0, t_f] for the whole batch, then ``max |cos|`` and
``max |sin|`` over each piece's range of s (four trigonometric calls per piece). In the swarm
that is paid on every evaluation. :func:`peak_bounds` computes the same numbers in the same
order per row and joint; :func:`peak_excess` is what F's rate and acceleration terms need, the
summed excess over the limits, and skips the trigonometry of a joint whose bound with
``|cos|, |sin| <= 1`` is already within its limits (its excess is 0 whichever bound is used, and
that cruder bound is >= the tight one).

Reference twins (the convention of :mod:`planner.core.compiled`):

- :meth:`planner.paths.paper.PaperFamily.peak_derivative_bounds` runs :func:`peak_bounds`; twin
  :func:`planner.paths.paper.reference_peak_derivative_bounds` (the vectorized
  :func:`planner.paths.paper.peak_bounds`); ``tests/test_peak_kernel.py``.
- :meth:`planner.paths.paper.PaperFamily.peak_excess` runs :func:`peak_excess`; twin
  :func:`planner.paths.paper.reference_peak_excess`; ``tests/test_peak_kernel.py``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from planner.core.compiled import CACHE, kernel_array

#: The relative inflation of the bounds (they also bound the rounded rates and accelerations).
INFLATE = 1.0 + 1e-12


def peak_bounds(tables, span, b6, b7, amplitude, s_initial, duration: float):
    """Bounds (P, n) of the peak rates and accelerations (:func:`planner.paths.paper.peak_bounds`).

    ``tables`` are the Bernstein tables of ``p``, ``p'`` and ``p''`` (3, m, 8/7/6); ``span``,
    ``b6``, ``b7`` (P, n); ``amplitude``, ``s_initial`` (n,).
    """
    never = np.full(np.shape(amplitude), -np.inf)  # no joint is skipped
    none = np.zeros((3, 0, 1))  # nor pre-checked
    return _run(tables, (none, none), span, b6, b7, amplitude, s_initial, duration, never,
                never)


def peak_excess(tables, span, b6, b7, amplitude, s_initial, duration: float, rate_limit,
                acceleration_limit, coarse_tables):
    """``L_rate``, ``L_acc`` (P,): summed ``max(bound - limit, 0)`` over the joints.

    Equal to the excess of :func:`peak_bounds` up to rounding (a joint within its limits by
    less than an ulp of the bound may come out 0); limits scalar or (n,). ``coarse_tables``: the
    tables of ``p'`` and ``p''`` on fewer pieces, each a union of the fine ones. A joint whose
    crude bound on them (``|cos|, |sin| <= 1``) is within its limits is within on the fine
    pieces too (a sub-piece's Bernstein coefficients are convex combinations of its parent's),
    so its excess is 0 at the cost of a few pieces.
    """
    n = np.shape(amplitude)[0]
    rate_limit = np.broadcast_to(np.asarray(rate_limit, dtype=float), (n,)).copy()
    acc_limit = np.broadcast_to(np.asarray(acceleration_limit, dtype=float), (n,)).copy()
    rate, acc = _run(tables, coarse_tables, span, b6, b7, amplitude, s_initial, duration,
                     rate_limit, acc_limit)
    return (np.maximum(rate - rate_limit, 0.0).sum(axis=-1),
            np.maximum(acc - acc_limit, 0.0).sum(axis=-1))


def _run(tables, coarse_tables, span, b6, b7, amplitude, s_initial, duration, rate_limit,
         acc_limit):
    shape = np.shape(b6)
    rate, acc = np.empty(shape), np.empty(shape)
    arrays = [*tables, *coarse_tables, np.broadcast_to(span, shape), b6, b7, amplitude,
              np.broadcast_to(s_initial, shape[-1:])]
    _bounds(*map(kernel_array, arrays), float(duration), kernel_array(rate_limit),
            kernel_array(acc_limit), rate, acc)
    return rate, acc


@numba.njit(cache=CACHE)
def _bounds(phase, first, second, coarse_first, coarse_second, span, b6, b7, amplitude,
            s_initial, duration, rate_limit, acc_limit, rate, acc):  # pragma: no cover
    """Fill ``rate``, ``acc`` (P, n).

    A joint within its limits even with ``|cos|, |sin| <= 1`` keeps that cruder bound, on the
    coarse pieces if it holds there already.
    """
    pieces = phase.shape[1]
    s_dot = np.empty(pieces)
    s_ddot = np.empty(pieces)
    coarse_dot = np.empty(coarse_first.shape[1])
    coarse_ddot = np.empty(coarse_first.shape[1])
    inflate = INFLATE
    for p in range(span.shape[0]):
        for i in range(span.shape[1]):
            c0, c1, c2 = span[p, i], b6[p, i], b7[p, i]
            amp = amplitude[i]
            # the bound with |cos|, |sin| <= 1, first on the coarse pieces (within the limits
            # there: within on the fine ones), then on the fine ones
            coarse_rate, coarse_acc = _crude(coarse_first, coarse_second, c0, c1, c2, duration,
                                             coarse_dot, coarse_ddot)
            rate[p, i] = amp * coarse_rate * inflate
            acc[p, i] = amp * coarse_acc * inflate
            if rate[p, i] <= rate_limit[i] and acc[p, i] <= acc_limit[i]:
                continue
            crude_rate, crude_acc = _crude(first, second, c0, c1, c2, duration, s_dot, s_ddot)
            rate[p, i] = amp * crude_rate * inflate
            acc[p, i] = amp * crude_acc * inflate
            if rate[p, i] <= rate_limit[i] and acc[p, i] <= acc_limit[i]:
                continue
            best_rate = 0.0
            best_acc = 0.0
            for k in range(pieces):
                lo, hi = np.inf, -np.inf
                for j in range(phase.shape[2]):
                    v = c0 * phase[0, k, j] + c1 * phase[1, k, j] + c2 * phase[2, k, j]
                    lo, hi = min(lo, v), max(hi, v)
                lo += s_initial[i]
                hi += s_initial[i]
                cos_peak = _abs_peak(lo, hi, 0.0, True)
                sin_peak = _abs_peak(lo, hi, 0.5 * math.pi, False)
                best_rate = max(best_rate, cos_peak * s_dot[k])
                best_acc = max(best_acc, cos_peak * s_ddot[k] + sin_peak * s_dot[k] * s_dot[k])
            rate[p, i] = amp * best_rate * inflate
            acc[p, i] = amp * best_acc * inflate


@numba.njit(cache=CACHE)
def _crude(first, second, c0, c1, c2, duration, s_dot, s_ddot):  # pragma: no cover - compiled
    """The crude peaks ``(max |s_dot|, max(|s_ddot| + s_dot^2))`` over the pieces of the tables.

    The bound with ``|cos|, |sin| <= 1``; each piece's ``|s_dot|`` and ``|s_ddot|`` bounds are
    left in ``s_dot`` and ``s_ddot``.
    """
    crude_rate = 0.0
    crude_acc = 0.0
    for k in range(first.shape[1]):
        s_dot[k] = _hull_abs_max(first, k, c0, c1, c2) / duration
        s_ddot[k] = _hull_abs_max(second, k, c0, c1, c2) / duration ** 2
        crude_rate = max(crude_rate, s_dot[k])
        crude_acc = max(crude_acc, s_ddot[k] + s_dot[k] * s_dot[k])
    return crude_rate, crude_acc


@numba.njit(cache=CACHE)
def _hull_abs_max(table, k, c0, c1, c2):  # pragma: no cover - compiled
    """``max_j |c . table[:, k, j]|``: the largest Bernstein coefficient's size on piece k."""
    best = 0.0
    for j in range(table.shape[2]):
        best = max(best, abs(c0 * table[0, k, j] + c1 * table[1, k, j] + c2 * table[2, k, j]))
    return best


@numba.njit(cache=CACHE)
def _abs_peak(lo, hi, shift, cosine):  # pragma: no cover - compiled
    """``max |f|`` over [lo, hi] for f = cos (shift 0) or sin (shift pi/2): 1 at shift + k pi."""
    if math.floor((hi - shift) / math.pi) >= math.ceil((lo - shift) / math.pi):
        return 1.0
    if cosine:
        return max(abs(math.cos(lo)), abs(math.cos(hi)))
    return max(abs(math.sin(lo)), abs(math.sin(hi)))
