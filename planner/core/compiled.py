"""What the compiled kernels share: how they are compiled and the arrays they take.

The kernels (:mod:`planner.collision.proxy_kernel`, :mod:`planner.collision.distance_kernels`,
:mod:`planner.dynamics.rollout_kernel`, :mod:`planner.model.kinematics_kernel`,
:mod:`planner.paths.peak_kernel`, :mod:`planner.paths.paper_kernel`) are ``numba.njit``
functions cached on disk (:data:`CACHE`): compiled once per install, then loaded from the
cache by every later process. numba compiles one version per argument type, and a read-only or
non-contiguous array is another type; :func:`kernel_array` gives every call the same one.

Each kernel has a reference twin, in one convention. A kernel is run by one public function or
method of the numpy module that owns the computation, its *entry* (``rollout``,
``PaperFamily.evaluate_by_joint``, ``CapsuleProxy.distances``, ...). Beside the entry, in the
same module, sits its twin: a plain numpy function ``reference_<entry>`` that takes the entry's
arguments (the instance first, for a method) and returns what the entry returns, computed by
the vectorized statement the kernel reproduces. The kernel module's docstring lists, under
``Reference twins:``, each entry, its kernel, its twin and the test file, and that test
(``tests/test_<kernel module>.py``) checks entry against twin at seeded inputs;
``tests/test_kernel_twins.py`` checks that every kernel module lists its twins, that they are
plain functions and that their test calls them.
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
