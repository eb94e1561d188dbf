"""Export of a saved plan for simulators and controllers.

Export of a saved plan for simulators and controllers (CSV, npz, JointTrajectory JSON):
``python -m planner.export RESULT.json``.

May import :mod:`planner.results` and the layers below.
"""

from planner.export.formats import *  # noqa: F401,F403
