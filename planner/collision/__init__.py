"""Collision: the exact check, the cheap proxy the search uses, and the clearance term.

The coal geometry of the robot and the exact clearance check (:mod:`.geometry`), the capsule
proxy of the search in numpy and compiled (:mod:`.proxy`, :mod:`.proxy_kernel`, with the
distances of simple shapes in :mod:`.distances` and :mod:`.distance_kernels`), the bodies fixed
in the inertial frame (:mod:`.environment`), and the clearance term of F with the dense re-check
of a plan (:mod:`.clearance`).

May import :mod:`planner.model` and :mod:`planner.core`.
"""

from planner._compat import forward as _forward

# planner.collision was the module now at planner.collision.geometry: its names still resolve here.
__getattr__ = _forward(__name__, "planner.collision.geometry")
