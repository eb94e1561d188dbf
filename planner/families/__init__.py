"""The shipped trajectory families (see :mod:`planner.trajectory` for the interface).

Importing this package registers them: ``paper`` (:mod:`planner.families.paper`) and
``bspline`` (:mod:`planner.families.bspline`).
"""

from . import bspline, paper  # noqa: F401
