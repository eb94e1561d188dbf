"""Bernstein hulls of polynomials on pieces of [0, 1], for bounds that hold at every time.

A polynomial on an interval lies between its smallest and largest Bernstein coefficients on that
interval; splitting [0, 1] into m pieces tightens the hull as O(1/m^2). The families use this to
bound peak rates and accelerations over the whole motion, not only at sample times.
"""

from __future__ import annotations

import functools
import math

import numpy as np


def bernstein_matrix(degree: int, start: float, width: float) -> np.ndarray:
    """``M`` (d+1, d+1): Bernstein coefficients on [start, start + width] = M @ monomials.

    With ``tau = start + width u``, ``c'_j = sum_k c_k C(k, j) start^(k-j) width^j`` are the
    coefficients in u, and ``beta_i = sum_{j <= i} C(i, j) / C(d, j) c'_j``.
    """
    comb = np.array([[math.comb(k, j) for j in range(degree + 1)] for k in range(degree + 1)],
                    dtype=float)
    shift = np.array([[comb[k, j] * start ** (k - j) * width ** j if j <= k else 0.0
                       for k in range(degree + 1)] for j in range(degree + 1)])
    raise_ = np.array([[comb[i, j] / comb[degree, j] if j <= i else 0.0
                        for j in range(degree + 1)] for i in range(degree + 1)])
    return raise_ @ shift


@functools.lru_cache(maxsize=32)
def piecewise_matrices(degree: int, subintervals: int) -> np.ndarray:
    """``(m, d+1, d+1)``: :func:`bernstein_matrix` of each of m equal pieces of [0, 1]."""
    width = 1.0 / subintervals
    mats = np.stack([bernstein_matrix(degree, k * width, width) for k in range(subintervals)])
    mats.flags.writeable = False
    return mats


def piecewise_coefficients(monomials: np.ndarray, subintervals: int) -> np.ndarray:
    """Bernstein coefficients (p, m, d+1) of polynomials ``monomials`` (p, d+1) on m pieces."""
    monomials = np.asarray(monomials, dtype=float)
    mats = piecewise_matrices(monomials.shape[1] - 1, int(subintervals))
    return np.einsum("mij,pj->pmi", mats, monomials)


def max_abs_cos_sin(lo: np.ndarray, hi: np.ndarray):
    """``max |cos|`` and ``max |sin|`` over each interval [lo, hi]."""
    def peak(f, lo, hi, shift):  # |f| reaches 1 at shift + k pi
        hits = np.floor((hi - shift) / np.pi) >= np.ceil((lo - shift) / np.pi)
        return np.where(hits, 1.0, np.maximum(np.abs(f(lo)), np.abs(f(hi))))
    return peak(np.cos, lo, hi, 0.0), peak(np.sin, lo, hi, 0.5 * np.pi)
