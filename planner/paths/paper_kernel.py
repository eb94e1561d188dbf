"""The paper family's joint angles and derivatives as one compiled loop (numba).

:meth:`planner.paths.paper.PaperFamily.evaluate_by_joint` states them in numpy: the phase
``s = s_0 + S p_S + b_6 p_6 + b_7 p_7`` and its time derivatives from the tabulated polynomials,
then ``theta = D1 sin s + D2``, ``theta_dot = D1 cos s s_dot`` and ``theta_ddot = D1 (cos s
s_ddot - sin s s_dot^2)`` (eq. (3.2) differentiated). That is a dozen passes over (P, n, T)
arrays and a separate sine and cosine of every entry, paid on every rollout, and the exact reach
rolls each plan out several times. :func:`evaluate` computes the same
entries in one pass, one ``sin`` and one ``cos`` of the same argument each (which the compiler
fuses).

Reference twins (the convention of :mod:`planner.core.compiled`):

- :meth:`planner.paths.paper.PaperFamily.evaluate_by_joint` runs :func:`evaluate`; twin
  :func:`planner.paths.paper.reference_evaluate_by_joint`; ``tests/test_paper_kernel.py``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from planner.core.compiled import CACHE, kernel_array


def evaluate(tables, span, b6, b7, amplitude, offset, s_initial, derivatives: int) -> tuple:
    """``(theta, theta_dot, theta_ddot)[:derivatives + 1]``, each (P, n, T).

    ``tables`` are the (3, T) tables of ``[p_S, p_6, p_7]`` and their time derivatives, as
    many as ``derivatives + 1``; ``span``, ``b6``, ``b7`` (P, n); ``amplitude`` (D1),
    ``offset`` (D2), ``s_initial`` (n,).
    """
    n_rows, n = np.shape(b6)
    times = tables[0].shape[1]
    out = np.empty((derivatives + 1, n_rows, n, times))
    table = np.zeros((3, 3, times))
    for k in range(derivatives + 1):
        table[k] = tables[k]
    _evaluate(table, *map(kernel_array, (np.broadcast_to(span, (n_rows, n)), b6, b7,
                                         amplitude, offset, s_initial)), derivatives, out)
    return tuple(out)


@numba.njit(cache=CACHE, nogil=True)
def _evaluate(table, span, b6, b7, amplitude, offset, s_initial, derivatives, out):
    n_rows, n = b6.shape
    times = table.shape[2]
    for p in range(n_rows):
        for i in range(n):
            a_s, a6, a7 = span[p, i], b6[p, i], b7[p, i]
            d1 = amplitude[i]
            for j in range(times):
                s = s_initial[i] + a_s * table[0, 0, j] + a6 * table[0, 1, j] + a7 * table[0, 2, j]
                sin_s = math.sin(s)
                out[0, p, i, j] = d1 * sin_s + offset[i]
                if derivatives >= 1:
                    cos_s = math.cos(s)
                    s_dot = a_s * table[1, 0, j] + a6 * table[1, 1, j] + a7 * table[1, 2, j]
                    out[1, p, i, j] = d1 * cos_s * s_dot
                    if derivatives >= 2:
                        s_ddot = (a_s * table[2, 0, j] + a6 * table[2, 1, j]
                                  + a7 * table[2, 2, j])
                        out[2, p, i, j] = d1 * cos_s * s_ddot - (d1 * sin_s) * (s_dot * s_dot)
