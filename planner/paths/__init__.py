"""Joint paths: the trajectory-family interface and the shipped families.

Joint paths: the trajectory-family interface and registry (:mod:`planner.paths.family`) and
the shipped families, the paper's sinusoid of a 7th-order polynomial (:mod:`planner.paths.paper`)
and the clamped B-spline (:mod:`planner.paths.bspline`), with their peak bounds; and the one
motion segment of a plan (:mod:`planner.paths.segment`), as the outcome and the export see it.

May import :mod:`planner.core`. Importing the package (as any import of its modules does)
registers the shipped families.
"""

from planner.paths import bspline, family, paper  # noqa: F401 (family first: they register in it)
