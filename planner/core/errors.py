"""Errors raised by the planner.

Every error the planner raises on bad input derives from :class:`PlannerError`. The command line
prints ``str(error)`` as one line and exits with code 2, so messages name the offending item and
what would be valid.
"""


class PlannerError(Exception):
    """Base class of every error the planner raises on bad input."""


class RobotDescriptionError(PlannerError):
    """The URDF cannot be used: missing, unreadable, malformed, or unsuitable for planning."""


class ConfigError(PlannerError):
    """A configuration file or value is invalid."""


class TaskError(PlannerError):
    """The planning task is inconsistent with the robot (sizes, limits, quaternions, ...)."""


class UnreachableTargetError(TaskError):
    """Inverse kinematics cannot bring the end effector to the requested position."""

    def __init__(self, message: str, distance: float):
        super().__init__(message)
        self.distance = distance


class OutputError(PlannerError):
    """The output location cannot be written."""
