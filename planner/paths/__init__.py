"""Joint paths: the trajectory-family interface and registry (:mod:`planner.paths.family`) and
the shipped families, the paper's sinusoid of a 7th-order polynomial (:mod:`planner.paths.paper`)
and the clamped B-spline (:mod:`planner.paths.bspline`), with their peak bounds.

May import :mod:`planner.core`. Importing the family module registers the shipped families on
first lookup.
"""
