"""What the compiled kernels share: how they are compiled and the arrays they take.

The kernels (:mod:`planner.collision.proxy_kernel`, :mod:`planner.dynamics.rollout_kernel`,
:mod:`planner.model.kinematics_kernel`, :mod:`planner.paths.peak_kernel`,
:mod:`planner.paths.paper_kernel`) are ``numba.njit`` functions cached on disk
(:data:`CACHE`): compiled once per install, then loaded from the cache by every later
process. numba compiles one version per argument type, and a read-only or
non-contiguous array is another type; :func:`kernel_array` gives every call the same one.
"""

from __future__ import annotations

import numpy as np

#: ``numba.njit(cache=CACHE)``: keep the machine code beside the module (or in the user's cache
#: directory where the package is not writable).
CACHE = True


def kernel_array(array) -> np.ndarray:
    """``array`` as a C-contiguous, writable float64 array (itself when it already is one)."""
    if (type(array) is np.ndarray and array.dtype == np.float64 and array.flags.c_contiguous
            and array.flags.writeable):
        return array
    return np.array(array, dtype=float, order="C")
