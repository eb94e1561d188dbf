"""Joint paths: the trajectory-family interface and the shipped families.

The interface and registry (:mod:`.family`); the paper's sinusoid of a 7th-order polynomial
(:mod:`.paper`, compiled in :mod:`.paper_kernel` and :mod:`.peak_kernel`) and the clamped
B-spline (:mod:`.bspline`), with their peak bounds (:mod:`.bernstein`); the one motion
segment of a plan (:mod:`.segment`), as the outcome and the export see it; and a time law
along a path (:mod:`.retiming`, ``duration = "min"``).

May import :mod:`planner.core`. Importing the package (as any import of its modules does)
registers the shipped families.
"""

from planner.paths import bspline, family, paper  # noqa: F401 (family first: they register in it)
