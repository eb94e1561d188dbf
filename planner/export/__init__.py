"""Export of a saved plan for simulators and controllers.

CSV and ROS JointTrajectory JSON resampled from ``result.json`` (:mod:`.formats`, the command
line ``python -m planner.export RESULT.json``), and ROS 2 bags of the joint and base
trajectories written with ``rosbags`` (:mod:`.rosbag`). A result file is read bounded and its
fields checked before any work (:mod:`.reading`).

May import :mod:`planner.results` and the layers below.
"""

from planner._compat import forward as _forward

# planner.export was the module now at planner.export.formats: its names still resolve here.
__getattr__ = _forward(__name__, "planner.export.formats")
