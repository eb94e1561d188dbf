"""Test functions with known minima, vectorized like every objective here (``f(X)``, rows).

Used by ``tests/test_optimizers.py`` and ``python -m bench.functions``. The minimum of each is 0:
:func:`sphere` and :func:`rastrigin` at ``x = shift``, :func:`rosenbrock` at ``x = 1``. In 4 to 30
dimensions Rosenbrock also has a local minimum near ``x_1 = -1``; in 12-D its value is
:data:`ROSENBROCK_LOCAL_MINIMUM_12D`.
"""

from __future__ import annotations

import numpy as np

ROSENBROCK_LOCAL_MINIMUM_12D = 3.98662
"""Value of 12-D Rosenbrock's local minimum (near ``x_1 = -0.993``), to 6 significant digits."""


def sphere(X: np.ndarray, shift: np.ndarray | float = 0.0) -> np.ndarray:
    """``sum((x - shift)^2)`` for each row of `X` (shape ``(n, D)``)."""
    return np.sum((X - shift) ** 2, axis=1)


def rosenbrock(X: np.ndarray) -> np.ndarray:
    """``sum(100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2)`` for each row of `X`."""
    return np.sum(100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1.0 - X[:, :-1]) ** 2, axis=1)


def rosenbrock_gradient(x: np.ndarray) -> np.ndarray:
    """Gradient of :func:`rosenbrock` at one point `x` (shape ``(D,)``)."""
    g = np.zeros_like(x)
    inner = x[1:] - x[:-1] ** 2
    g[:-1] = -400.0 * x[:-1] * inner - 2.0 * (1.0 - x[:-1])
    g[1:] += 200.0 * inner
    return g


def rastrigin(X: np.ndarray, shift: np.ndarray | float = 0.0) -> np.ndarray:
    """``10 D + sum(z^2 - 10 cos(2 pi z))``, ``z = x - shift``, for each row of `X`."""
    Z = X - shift
    return 10.0 * X.shape[1] + np.sum(Z**2 - 10.0 * np.cos(2.0 * np.pi * Z), axis=1)
