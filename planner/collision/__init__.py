"""Collision: the coal geometry of the robot and the exact clearance check, the cheap capsule
proxy the search uses (numpy and compiled), and the clearance term.

May import :mod:`planner.model` and :mod:`planner.core`.
"""

from planner._compat import forward as _forward

# ``planner.collision`` was the module now at :mod:`planner.collision.geometry`: its names still resolve here.
__getattr__ = _forward(__name__, "planner.collision.geometry")
