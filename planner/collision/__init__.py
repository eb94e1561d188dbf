"""Collision geometry, the cheap proxy the search uses, and the clearance term.

Collision: the coal geometry of the robot and the exact clearance check, the cheap capsule
proxy the search uses (numpy and compiled), and the clearance term.

May import :mod:`planner.model` and :mod:`planner.core`.
"""

from planner._compat import forward as _forward

# planner.collision was the module now at planner.collision.geometry: its names still resolve here.
__getattr__ = _forward(__name__, "planner.collision.geometry")
