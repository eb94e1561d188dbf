"""The shipped trajectory families (see :mod:`planner.trajectory` for the interface).

Importing this package registers them: ``paper`` (:mod:`planner.families.paper`).
"""

from . import paper  # noqa: F401
