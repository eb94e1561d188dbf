"""The paper's family: each joint a sinusoid of a 7th-order polynomial, eqs. (3.1)-(3.11).

For joint i with limits [lo_i, hi_i] the angle is ``theta_i(t) = D1_i sin(s_i(t)) + D2_i`` with
``D1 = (hi - lo)/2`` and ``D2 = (hi + lo)/2`` (eq. (3.2)), so the limits can never be exceeded.
In normalized time ``tau = t / t_f``, ``s_i(tau) = sum_k b_ik tau^k`` with ``b_ik = a_ik t_f^k``.
The boundary conditions of eq. (3.3) fix ``b_0 = s_0``, ``b_1 = b_2 = 0`` and, with
``S = s_d - s_0`` (eqs. (3.8)-(3.10))::

    b_3 =  10 S -    b_6 - 3 b_7
    b_4 = -15 S +  3 b_6 + 8 b_7
    b_5 =   6 S -  3 b_6 - 6 b_7

(the printed eq. (3.9) has the opposite sign; see docs/paper-notes.md). The decision vector is
``x = [b_16, b_17, b_26, b_27, ...]``, the paper's ``a`` of eq. (3.11) scaled to radians by
``t_f^6`` and ``t_f^7``: :func:`to_paper_coefficients` converts.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from planner.core.errors import TaskError
from planner.core.ranges import MAX_NORMALIZED_COEFFICIENT
from planner.paths import paper_kernel, peak_kernel
from planner.paths.bernstein import max_abs_cos_sin, piecewise_coefficients
from planner.paths.family import TrajectoryFamily, register_family

_K = np.arange(8)
#: Pieces of [0, t_f] on which :meth:`PaperFamily.peak_derivative_bounds` bounds s_dot, s_ddot.
#: 32 pieces put the bound within 0.1-3 % of the true peak at about the cost of evaluating the
#: family at 101 samples (docs/collision.md): the resolution of F's rate/acceleration terms.
PEAK_SUBINTERVALS = 32
#: Pieces of the cheap first check of :meth:`PaperFamily.peak_excess` (each of the 32 pieces lies
#: in one of them, so a joint within its limits on these is within on those).
PRECHECK_SUBINTERVALS = 4


def free_coefficient_basis() -> np.ndarray:
    """Return ``B`` of shape (3, 8): coefficients b_0..b_7 as ``B @ [S, b_6, b_7]``.

    Rows are eqs. (3.8)-(3.10) solved for b_3, b_4, b_5 (with the sign of eq. (3.9) corrected,
    docs/paper-notes.md); b_0 = s_0 and b_1 = b_2 = 0 come from eq. (3.3).
    """
    basis = np.zeros((3, 8))
    basis[0, 3:6] = [10.0, -15.0, 6.0]
    basis[1, 3:7] = [-1.0, 3.0, -3.0, 1.0]
    basis[2, [3, 4, 5, 7]] = [-3.0, 8.0, -6.0, 1.0]
    return basis


def to_paper_coefficients(x, duration: float) -> np.ndarray:
    """Convert normalized coefficients ``[b_16, b_17, ...]`` to the paper's ``a`` (t in s)."""
    x = np.asarray(x, dtype=float)
    scale = np.tile([duration ** -6, duration ** -7], x.shape[-1] // 2)
    return x * scale


def from_paper_coefficients(a, duration: float) -> np.ndarray:
    """Convert the paper's ``a = [a_16, a_17, ...]`` (t in s) to normalized coefficients."""
    a = np.asarray(a, dtype=float)
    scale = np.tile([duration ** 6, duration ** 7], a.shape[-1] // 2)
    return a * scale


@register_family
@dataclass(frozen=True, eq=False)
class PaperFamily(TrajectoryFamily):
    """The paper's family between ``theta_initial`` and ``theta_final`` in ``duration``.

    The joint limits ``lower``, ``upper`` set D1 and D2 (eq. (3.2)); the shape is
    ``x = [b_16, b_17, b_26, b_27, ...]`` (2 per joint, normalized, [rad]).
    """

    kind = "paper"

    @property
    def dimension(self) -> int:
        """Size of the decision vector, 2n."""
        return 2 * self.n_joints

    @functools.cached_property
    def amplitude(self) -> np.ndarray:
        """D1 = (upper - lower) / 2 [rad] (eq. (3.2)); read-only, computed once."""
        return _frozen(0.5 * (self.upper - self.lower))

    @functools.cached_property
    def offset(self) -> np.ndarray:
        """D2 = (upper + lower) / 2 [rad] (eq. (3.2))."""
        return _frozen(0.5 * (self.upper + self.lower))

    @functools.cached_property
    def s_initial(self) -> np.ndarray:
        """s_i(0) = arcsin((theta_0 - D2) / D1) (eq. (3.6))."""
        return _frozen(np.arcsin((self.theta_initial - self.offset) / self.amplitude))

    @functools.cached_property
    def s_final(self) -> np.ndarray:
        """s_i(t_f) = arcsin((theta_d - D2) / D1)."""
        return _frozen(np.arcsin((self.theta_final - self.offset) / self.amplitude))

    def span(self, theta_final=None) -> np.ndarray:
        """``S = s_d - s_0`` of eqs. (3.8)-(3.10): (n,), or (P, n) for per-row final joints.

        Parameters
        ----------
        theta_final : array_like (P, n) or (n,), optional
            Final joint angles Theta_d of each row, strictly inside the limits; the family's
            own ``theta_final`` by default.
        """
        if theta_final is None:
            return self.s_final - self.s_initial
        theta_final = np.asarray(theta_final, dtype=float)
        return np.arcsin((theta_final - self.offset) / self.amplitude) - self.s_initial

    def polynomial(self, x, theta_final=None) -> np.ndarray:
        """Return the normalized coefficients b_0..b_7 of s, shape (P, n, 8), for x (P, 2n)."""
        x = self.checked(x)
        free = x.reshape(x.shape[0], self.n_joints, 2)
        span = np.broadcast_to(self.span(theta_final), free.shape[:2])
        b = np.stack([span, free[..., 0], free[..., 1]], axis=-1) @ free_coefficient_basis()
        b[..., 0] = self.s_initial
        return b

    def evaluate_by_joint(self, x, t, derivatives: int = 2, theta_final=None):
        """Angles, rates, accelerations (P, n, T) of shapes ``x`` (P, 2n) at times ``t``.

        ``s = s_0 + S p_S(tau) + b_6 p_6(tau) + b_7 p_7(tau)`` with the three fixed polynomials
        of :func:`free_coefficient_basis`, tabulated once per call at the T times: every entry
        of the result is a few elementwise operations, computed the same way whatever the
        batch (so a row's result does not depend on the rows beside it), in one compiled
        loop (:mod:`planner.paths.paper_kernel`; :func:`reference_evaluate_by_joint` is the
        same in numpy).
        """
        x = self.checked(x)
        tables = _basis_tables(np.asarray(t, dtype=float).reshape(-1), self.duration,
                               derivatives)
        return paper_kernel.evaluate(tables, self.span(theta_final), x[:, 0::2], x[:, 1::2],
                                     self.amplitude, self.offset, self.s_initial, derivatives)

    def peak_derivative_bounds(self, x, theta_final=None,
                               subintervals: int = PEAK_SUBINTERVALS):
        """Upper bounds of ``max |theta_dot|`` and ``max |theta_ddot|`` over all of [0, t_f].

        ``|theta_dot| = D1 |cos s| |s_dot|`` and
        ``|theta_ddot| = D1 |cos s s_ddot - sin s s_dot^2|
        <= D1 (max|cos s| |s_ddot| + max|sin s| s_dot^2)`` (eq. (3.2) differentiated). On each
        of ``subintervals`` equal pieces of [0, t_f] the polynomials s (degree 7), ``s_dot``
        (6) and ``s_ddot`` (5) lie between their smallest and largest Bernstein coefficients
        on that piece (:func:`_bernstein_tables`): that bounds ``|s_dot|``, ``|s_ddot|`` and the
        range of s, hence ``|cos s|`` and ``|sin s|``, on the piece, and the bounds combine
        them piece by piece. The bounds are provably >= the true peaks at *every* t, not
        only at sample times (``tests/test_limits.py`` checks it against dense grids refined by
        local maximization); they exceed them by O(1/subintervals^2). A relative 1e-12 is added
        so that they also bound the rates and accelerations :meth:`evaluate` computes, rounding
        included.

        Parameters
        ----------
        x : array_like, shape (P, 2n) or (2n,)
            Normalized free coefficients.
        theta_final : array_like (P, n), optional
            Per-row final joint angles; the family's own by default.
        subintervals : int
            Pieces of [0, t_f] (the bound tightens as their square).

        Returns
        -------
        tuple of ndarray, each of shape (P, n)
            Bounds on the peak rates [rad/s] and accelerations [rad/s^2] of each joint.

        Notes
        -----
        The compiled loop :func:`planner.paths.peak_kernel.peak_bounds`;
        :func:`reference_peak_derivative_bounds` is the same in numpy.
        """
        x = self.checked(x)
        span = np.broadcast_to(self.span(theta_final), (x.shape[0], self.n_joints))
        return peak_kernel.peak_bounds(_bernstein_tables(int(subintervals)), span, x[:, 0::2],
                                       x[:, 1::2], self.amplitude, self.s_initial,
                                       self.duration)

    def peak_excess(self, x, rate_limit, acceleration_limit, theta_final=None):
        """``L_rate``, ``L_acc`` (P,) of :meth:`peak_derivative_bounds`, compiled.

        :func:`planner.paths.peak_kernel.peak_excess`: no trigonometry for the joints that
        are clearly within their limits (:func:`reference_peak_excess` is the same in numpy).
        """
        x = self.checked(x)
        span = np.broadcast_to(self.span(theta_final), (x.shape[0], self.n_joints))
        return peak_kernel.peak_excess(_bernstein_tables(PEAK_SUBINTERVALS), span, x[:, 0::2],
                                       x[:, 1::2], self.amplitude, self.s_initial,
                                       self.duration, rate_limit, acceleration_limit,
                                       _bernstein_tables(PRECHECK_SUBINTERVALS)[1:])

    def coefficients(self, x) -> np.ndarray:
        """The paper's ``a = [a_16, a_17, a_26, ...]`` (t in s) of shape ``x``, eq. (3.11)."""
        return to_paper_coefficients(x, self.duration)

    def from_coefficients(self, coefficients) -> np.ndarray:
        """The shape of the paper's coefficients ``a`` (t in s); checked to be evaluable."""
        a = self.checked_coefficients(coefficients, "coefficients", "a_i6, a_i7")
        with np.errstate(over="ignore"):  # an overflow is reported below
            x = from_paper_coefficients(a, self.duration)
        worst = int(np.argmax(np.abs(x)))
        if not abs(x[worst]) <= MAX_NORMALIZED_COEFFICIENT:  # "not <=" also catches inf
            raise TaskError(
                f"coefficient {worst + 1} ({a[worst]:g}) is {x[worst]:.3g} rad once scaled by "
                f"t_f^{6 + worst % 2} (normalized); at most {MAX_NORMALIZED_COEFFICIENT:g} "
                "rad can be evaluated")
        return x


    def _phase(self, x: np.ndarray, table: np.ndarray, with_start: bool = False,
               span=None) -> np.ndarray:
        """``s`` (or a time derivative, by ``table``) for coefficients x (P, 2n): (P, n, T).

        ``span`` is ``S`` (n,) or per row (P, n); the family's own by default.
        """
        phi_span, phi6, phi7 = table
        span = self.span() if span is None else span
        fixed = span[..., None] * phi_span
        if with_start:
            fixed = self.s_initial[:, None] + fixed
        return fixed + x[:, 0::2, None] * phi6 + x[:, 1::2, None] * phi7


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


@functools.lru_cache(maxsize=32)
def _basis_tables_cached(t_bytes: bytes, duration: float, derivatives: int) -> tuple:
    tau = np.frombuffer(t_bytes, dtype=float) / duration
    basis = free_coefficient_basis()  # (3, 8)
    powers = tau[None, :] ** _K[:, None]  # (8, T)
    tables = [basis @ powers]
    if derivatives >= 1:
        d_powers = np.zeros_like(powers)
        d_powers[1:] = _K[1:, None] * powers[:-1]
        tables.append((basis @ d_powers) / duration)
    if derivatives >= 2:
        dd_powers = np.zeros_like(powers)
        dd_powers[2:] = (_K[2:, None] * (_K[2:, None] - 1)) * powers[:-2]
        tables.append((basis @ dd_powers) / duration ** 2)
    for table in tables:
        table.flags.writeable = False
    return tuple(tables)


def _basis_tables(t: np.ndarray, duration: float, derivatives: int) -> tuple:
    """``[p_S, p_6, p_7]`` and their time derivatives at times t [s]: (3, T) tables.

    Entry k holds the k-th derivative with respect to t [1/s^k] (the chain rule's ``t_f^-k``
    folded in). ``p(0) = p'(0) = p''(0) = 0`` and ``p(1) = [1, 0, 0]``, ``p'(1) = p''(1) = 0``
    hold exactly, since the powers of 0 and 1 are exact. Tables are cached by time grid: the
    optimizer evaluates the same node and sample times over and over.
    """
    return _basis_tables_cached(np.ascontiguousarray(t, dtype=float).tobytes(),
                                float(duration), int(derivatives))


@functools.lru_cache(maxsize=8)
def _bernstein_tables(subintervals: int) -> tuple:
    """Bernstein coefficients of ``p``, ``d p / d tau``, ``d^2 p / d tau^2``, p = [p_S, p_6, p_7].

    Shapes (3, m, 8), (3, m, 7) and (3, m, 6): per free polynomial, per piece of [0, 1].
    """
    basis = free_coefficient_basis()  # (3, 8) monomial coefficients in tau
    first = basis[:, 1:] * _K[1:]  # (3, 7): degree 6
    second = first[:, 1:] * _K[1:7]  # (3, 6): degree 5
    tables = []
    for poly in (basis, first, second):
        table = piecewise_coefficients(poly, subintervals)
        table.flags.writeable = False
        tables.append(table)
    return tuple(tables)


def peak_bounds(span, b6, b7, amplitude, duration: float, subintervals: int = PEAK_SUBINTERVALS,
                s_initial=0.0):
    """Bounds of the peak |theta_dot|, |theta_ddot| per row and joint (see the method above).

    The vectorized statement of what :mod:`planner.paths.peak_kernel` computes (the family
    calls the kernel; the tests compare the two).

    ``span`` is ``S = s_d - s_0`` and ``b6``, ``b7`` the free coefficients, each (P, n) (a span
    per row is fine); ``amplitude`` is D1 (n,), ``s_initial`` s_0 (n,). On each piece the
    range of s (its Bernstein hull) also bounds ``|cos s|`` and ``|sin s|``, which makes the
    bounds converge to the true peaks. Returns two arrays (P, n).
    """
    tables = _bernstein_tables(int(subintervals))
    b6 = np.asarray(b6, float)
    coeffs = np.stack([np.broadcast_to(span, b6.shape), b6, np.asarray(b7, float)], axis=-1)

    def bernstein(table):  # (P n, d+1, m), as one (P n, 3) x (3, (d+1) m) product
        t = table.transpose(0, 2, 1)
        return (coeffs.reshape(-1, 3) @ t.reshape(3, -1)).reshape((-1,) + t.shape[1:])

    phase, first, second = tables

    s = bernstein(phase)  # the Bernstein hull of s - s_0; s_0 (n,) is added per joint
    start = np.broadcast_to(np.asarray(s_initial, float), b6.shape).reshape(-1, 1)
    cos_peak, sin_peak = max_abs_cos_sin(s.min(axis=1) + start, s.max(axis=1) + start)
    s_dot = np.abs(bernstein(first)).max(axis=1) / duration
    s_ddot = np.abs(bernstein(second)).max(axis=1) / duration ** 2
    inflate = 1.0 + 1e-12
    rate = (cos_peak * s_dot).max(axis=1).reshape(b6.shape)
    acceleration = (cos_peak * s_ddot + sin_peak * s_dot * s_dot).max(axis=1).reshape(b6.shape)
    return amplitude * rate * inflate, amplitude * acceleration * inflate


def reference_evaluate_by_joint(family: PaperFamily, x, t, derivatives: int = 2,
                                theta_final=None):
    """:meth:`PaperFamily.evaluate_by_joint` in numpy: the reference twin of its compiled loop.

    The phase and its derivatives from the tabulated polynomials, then eq. (3.2) and its time
    derivatives, each a pass over (P, n, T) arrays; the same arguments and results as the
    method (which :func:`planner.paths.paper_kernel.evaluate` computes in one pass).
    """
    x = family.checked(x)
    tables = _basis_tables(np.asarray(t, dtype=float).reshape(-1), family.duration, derivatives)
    span = family.span(theta_final)
    s = family._phase(x, tables[0], with_start=True, span=span)
    amplitude = family.amplitude[:, None]
    sin_s = np.sin(s)
    out = [amplitude * sin_s + family.offset[:, None]]
    if derivatives >= 1:
        s_dot = family._phase(x, tables[1], span=span)
        amp_cos = amplitude * np.cos(s)
        out.append(amp_cos * s_dot)
    if derivatives >= 2:
        s_ddot = family._phase(x, tables[2], span=span)
        out.append(amp_cos * s_ddot - (amplitude * sin_s) * (s_dot * s_dot))
    return tuple(out)


def reference_peak_derivative_bounds(family: PaperFamily, x, theta_final=None,
                                     subintervals: int = PEAK_SUBINTERVALS):
    """:meth:`PaperFamily.peak_derivative_bounds` in numpy (:func:`peak_bounds`): its twin."""
    x = family.checked(x)
    span = np.broadcast_to(family.span(theta_final), (x.shape[0], family.n_joints))
    return peak_bounds(span, x[:, 0::2], x[:, 1::2], family.amplitude, family.duration,
                       subintervals, family.s_initial)


def reference_peak_excess(family: PaperFamily, x, rate_limit, acceleration_limit,
                          theta_final=None):
    """:meth:`PaperFamily.peak_excess` in numpy: the summed excess of the numpy bounds, (P,)."""
    rate, acc = reference_peak_derivative_bounds(family, x, theta_final)
    return (np.maximum(rate - rate_limit, 0.0).sum(axis=-1),
            np.maximum(acc - acceleration_limit, 0.0).sum(axis=-1))

