"""Joint trajectories: each joint a sinusoid of a 7th-order polynomial (paper eqs 3.1–3.11).

For joint i with limits [lo_i, hi_i] the angle is ``theta_i(t) = D1_i sin(s_i(t)) + D2_i`` with
``D1 = (hi - lo)/2`` and ``D2 = (hi + lo)/2`` (eq 3.2), so the limits can never be exceeded. In
normalized time ``tau = t / t_f``, ``s_i(tau) = sum_k b_ik tau^k`` with ``b_ik = a_ik t_f^k``.
The boundary conditions (3.3) fix ``b_0 = s_0``, ``b_1 = b_2 = 0`` and, with ``S = s_d - s_0``::

    b_3 =  10 S -    b_6 - 3 b_7
    b_4 = -15 S +  3 b_6 + 8 b_7
    b_5 =   6 S -  3 b_6 - 6 b_7

(the printed eq 3.9 has the opposite sign; see docs/paper-notes.md). The decision vector is
``x = [b_16, b_17, b_26, b_27, ...]``, the paper's ``a`` (3.11) scaled to radians by ``t_f^6`` and
``t_f^7``: :func:`to_paper_coefficients` converts.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .exceptions import TaskError

_K = np.arange(8)


def free_coefficient_basis() -> np.ndarray:
    """Return ``B`` of shape (3, 8): coefficients b_0..b_7 as ``B @ [S, b_6, b_7]``."""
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


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """The family of joint trajectories from ``theta_initial`` to ``theta_final`` in ``duration``.

    Parameters
    ----------
    theta_initial, theta_final : ndarray, shape (n,)
        Joint angles at t = 0 and t = t_f [rad], strictly inside the limits.
    lower, upper : ndarray, shape (n,)
        Joint limits [rad] that set D1 and D2 (eq 3.2).
    duration : float
        t_f [s].
    """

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
    def dimension(self) -> int:
        """Size of the decision vector, 2n."""
        return 2 * self.n_joints

    @property
    def amplitude(self) -> np.ndarray:
        """D1 = (upper - lower) / 2 [rad] (eq 3.2)."""
        return 0.5 * (self.upper - self.lower)

    @property
    def offset(self) -> np.ndarray:
        """D2 = (upper + lower) / 2 [rad] (eq 3.2)."""
        return 0.5 * (self.upper + self.lower)

    @property
    def s_initial(self) -> np.ndarray:
        """s_i(0) = arcsin((theta_0 - D2) / D1) (eq 3.6)."""
        return np.arcsin((self.theta_initial - self.offset) / self.amplitude)

    @property
    def s_final(self) -> np.ndarray:
        """s_i(t_f) = arcsin((theta_d - D2) / D1)."""
        return np.arcsin((self.theta_final - self.offset) / self.amplitude)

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
        x = self._checked(x)
        free = x.reshape(x.shape[0], self.n_joints, 2)
        span = np.broadcast_to(self.span(theta_final), free.shape[:2])
        b = np.stack([span, free[..., 0], free[..., 1]], axis=-1) @ free_coefficient_basis()
        b[..., 0] = self.s_initial
        return b

    def evaluate(self, x, t, derivatives: int = 2, theta_final=None):
        """Joint angles and their time derivatives.

        Parameters
        ----------
        x : array_like, shape (P, 2n) or (2n,)
            Normalized free coefficients.
        t : array_like, shape (T,)
            Times [s].
        derivatives : int
            0, 1 or 2: how many time derivatives to return.
        theta_final : array_like (P, n), optional
            Per-row final joint angles (see :meth:`span`); the family's own by default.

        Returns
        -------
        tuple of ndarray, each of shape (P, T, n)
            ``theta`` [rad], then ``theta_dot`` [rad/s] and ``theta_ddot`` [rad/s^2] as asked.

        Notes
        -----
        ``s = s_0 + S p_S(tau) + b_6 p_6(tau) + b_7 p_7(tau)`` with the three fixed polynomials
        of :func:`free_coefficient_basis`, tabulated once per call at the T times: every entry
        of the result is a few elementwise operations, computed the same way whatever the
        batch (so a row's result does not depend on the rows beside it).
        """
        return tuple(a.transpose(0, 2, 1)
                     for a in self.evaluate_by_joint(x, t, derivatives, theta_final))

    def evaluate_by_joint(self, x, t, derivatives: int = 2, theta_final=None):
        """:meth:`evaluate` with the time axis last: arrays of shape (P, n, T), C-contiguous.

        The layout the rollout and the rate/acceleration checks use: reductions over time and
        elementwise operations then run over contiguous memory.
        """
        x = self._checked(x)
        tables = _basis_tables(np.asarray(t, dtype=float).reshape(-1), self.duration,
                               derivatives)
        span = self.span(theta_final)
        s = self._phase(x, tables[0], with_start=True, span=span)
        amplitude = self.amplitude[:, None]
        sin_s = np.sin(s)
        out = [amplitude * sin_s + self.offset[:, None]]
        if derivatives >= 1:
            s_dot = self._phase(x, tables[1], span=span)
            amp_cos = amplitude * np.cos(s)
            out.append(amp_cos * s_dot)
        if derivatives >= 2:
            s_ddot = self._phase(x, tables[2], span=span)
            out.append(amp_cos * s_ddot - (amplitude * sin_s) * (s_dot * s_dot))
        return tuple(out)

    def peak_derivative_bounds(self, x, t, theta_final=None):
        """Upper bounds of ``max_t |theta_dot|`` and ``max_t |theta_ddot|``, without sin or cos.

        ``|theta_dot| = D1 |cos s| |s_dot| <= D1 |s_dot|`` and
        ``|theta_ddot| <= D1 (|s_ddot| + s_dot^2)``, maximized term by term over the times t.
        The bounds use the same ``s_dot``, ``s_ddot`` as :meth:`evaluate_by_joint`, and
        rounding is monotone, so they bound the *computed* rates and accelerations too, not
        just the exact ones: where a bound is within a limit, so is every value that
        :meth:`evaluate` returns at those times.

        Returns
        -------
        tuple of ndarray, each of shape (P, n)
            Bounds on the peak rates [rad/s] and accelerations [rad/s^2] of each joint.
        """
        x = self._checked(x)
        _, rate_table, acc_table = _basis_tables(np.asarray(t, dtype=float).reshape(-1),
                                                 self.duration, 2)
        span = self.span(theta_final)
        peak_s_dot = np.abs(self._phase(x, rate_table, span=span)).max(axis=2)
        peak_s_ddot = np.abs(self._phase(x, acc_table, span=span)).max(axis=2)
        amplitude = self.amplitude
        return (amplitude * peak_s_dot,
                amplitude * peak_s_ddot + amplitude * (peak_s_dot * peak_s_dot))

    def _checked(self, x) -> np.ndarray:
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[-1] != self.dimension:
            raise TaskError(f"expected {self.dimension} coefficients (2 per joint), "
                            f"got {x.shape[-1]}")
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
