"""Free-floating robot model: a URDF whose root link is the base, with a free-flyer root joint.

The configuration vector follows Pinocchio: ``q = [p_base (3), quat_xyzw (4), theta (n)]`` and
the velocity ``v = [v_base (3), omega_base (3), theta_dot (n)]`` with the base twist expressed in
the base link frame (Pinocchio's LOCAL convention for the free-flyer joint).
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.core.errors import RobotDescriptionError
from planner.core.io import read_bytes
from planner.core.lie import wxyz_to_xyzw
from planner.core.ranges import MAX_JOINT_LIMIT
from planner.model.srdf import read_disabled_pairs
from planner.model.validation import check_physics

#: Name of the end-effector frame every planner robot must have.
DEFAULT_EE_FRAME = "end_effector"


def package_dirs() -> list[str]:
    """Return the folders in which ``package://`` mesh URIs are resolved.

    ``example-robot-data`` installs its robots under ``<site-packages>/cmeel.prefix/share``; its
    URDFs refer to meshes as ``package://example-robot-data/robots/...``.
    """
    dirs = []
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a dependency
        return dirs
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if share.is_dir():
        dirs.append(str(share))
    return dirs


def example_robot_data_dir() -> Path:
    """Return the ``robots`` folder of the installed example-robot-data."""
    for d in package_dirs():
        robots = Path(d) / "example-robot-data" / "robots"
        if robots.is_dir():
            return robots
    raise RobotDescriptionError(
        "example-robot-data is not installed: install the project with `pip install -e .`"
    )


@dataclass(frozen=True, eq=False)
class FreeFlyingRobot:
    """A free-floating manipulator loaded from a URDF.

    Attributes
    ----------
    model : pinocchio.Model
        Model with a free-flyer root joint; ``model.nq = 7 + n``, ``model.nv = 6 + n``.
    urdf_path : Path
        The URDF the model was built from.
    ee_frame : str
        Name of the end-effector frame.
    ee_frame_id : int
        Index of that frame in ``model.frames``.
    joint_names : tuple of str
        The n actuated joints, in configuration order.
    lower, upper : ndarray, shape (n,)
        Joint position limits from the URDF [rad].
    base_link : str
        Name of the root link (the free-floating base).
    urdf_text : str or None
        The URDF text of a robot composed by :mod:`planner.model.mount` (its ``urdf_path`` is
        then a temporary file, gone after loading); None for a robot loaded from a user's file.
    velocity_limit : ndarray, shape (n,)
        Joint rate limits from the URDF ``<limit velocity>`` [rad/s] (or [m/s]); what
        ``rate_limit = "urdf"`` uses (:meth:`planner.problem.task.Task.with_robot_limits`).
    srdf_path : Path or None
        The SRDF whose ``<disable_collisions>`` pairs the collision check skips
        (``[robot] srdf``, :mod:`planner.model.srdf`); None for none.
    disabled_pairs : tuple of (str, str)
        Those pairs (URDF link names), as read and checked at load time.
    """

    model: pin.Model
    urdf_path: Path
    ee_frame: str
    ee_frame_id: int
    joint_names: tuple
    lower: np.ndarray
    upper: np.ndarray
    base_link: str
    urdf_text: str | None = None
    velocity_limit: np.ndarray | None = None
    srdf_path: Path | None = None
    disabled_pairs: tuple = ()

    @property
    def n_joints(self) -> int:
        """Number of actuated joints n."""
        return len(self.joint_names)

    @property
    def total_mass(self) -> float:
        """Total mass of base and links [kg]."""
        return float(pin.computeTotalMass(self.model))

    def configuration(self, base_position, base_quaternion_wxyz, joints) -> np.ndarray:
        """Assemble a Pinocchio configuration from a base pose and joint angles.

        Parameters
        ----------
        base_position : array_like, shape (3,)
            Origin of the base link frame in the inertial frame [m].
        base_quaternion_wxyz : array_like, shape (4,)
            Unit quaternion of the base attitude, scalar first.
        joints : array_like, shape (n,)
            Joint angles [rad].
        """
        return np.concatenate([np.asarray(base_position, float),
                               wxyz_to_xyzw(base_quaternion_wxyz), np.asarray(joints, float)])

    def ee_position(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """Return the end-effector position in the inertial frame for configuration ``q`` [m].

        Pinocchio's frame placement, one configuration: the result's samples and the tests'
        reference. The batched, compiled kinematics is :mod:`planner.model.kinematics`; it agrees
        to about 1e-15 m, not bit for bit, and the sampled trajectory in result.json is pinned.
        """
        data = self.model.createData() if data is None else data
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.ee_frame_id].translation.copy()


def _parse_urdf(path: Path) -> ET.Element:
    data = read_bytes(path, "URDF", RobotDescriptionError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RobotDescriptionError(f"cannot read URDF {path}: not UTF-8 text ({exc})") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"URDF {path} is not valid XML ({exc})") from None
    if root.tag != "robot":
        raise RobotDescriptionError(
            f"URDF {path} has root element <{root.tag}>, expected <robot>")
    return root


def _check_joints(root: ET.Element, path: Path) -> None:
    movable = 0
    for joint in root.iter("joint"):
        jtype = joint.get("type")
        name = joint.get("name")
        if jtype in (None, "fixed"):
            continue
        if jtype == "continuous":
            raise RobotDescriptionError(
                f"joint '{name}' in {path} is continuous; the sinusoidal joint parameterization "
                "needs finite limits: make it type=\"revolute\" with <limit lower=... upper=...>")
        if jtype not in ("revolute", "prismatic"):
            raise RobotDescriptionError(
                f"joint '{name}' in {path} has type '{jtype}'; only revolute and prismatic "
                "joints can be planned (fix the others with type=\"fixed\")")
        limit = joint.find("limit")
        try:
            lower, upper = float(limit.get("lower")), float(limit.get("upper"))
        except (AttributeError, TypeError, ValueError):
            raise RobotDescriptionError(
                f"joint '{name}' in {path} has no numeric <limit lower=... upper=...>; "
                "the sinusoidal parameterization needs finite joint limits") from None
        if not (np.isfinite(lower) and np.isfinite(upper) and lower < upper):
            raise RobotDescriptionError(
                f"joint '{name}' in {path} has limits [{lower}, {upper}]; need finite "
                "lower < upper")
        if max(abs(lower), abs(upper)) > MAX_JOINT_LIMIT:
            raise RobotDescriptionError(
                f"joint '{name}' in {path} has limits [{lower:g}, {upper:g}]; the planner "
                f"accepts limits within +-{MAX_JOINT_LIMIT:g} (rad or m)")
        movable += 1
    if movable == 0:
        raise RobotDescriptionError(f"URDF {path} has no movable joint: nothing to plan")


@contextlib.contextmanager
def console_output():
    """Collect what C++ code (urdfdom) writes to file descriptor 2, as a list of lines.

    Use as ``with console_output() as lines: ...``; ``lines`` is filled when the block ends.
    """
    lines: list[str] = []
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable descriptor 2: capture nothing
        yield lines
        return
    with tempfile.TemporaryFile() as log:
        os.dup2(log.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            log.seek(0)
            lines.extend(line for line in log.read().decode("utf-8", "replace").splitlines()
                         if line.strip())


def build_failure_reason(console: list, failure: Exception) -> str:
    """Why Pinocchio could not build a model, in one line.

    urdfdom's own ``Error:`` line from ``console`` (:func:`console_output`), else the first line
    of Pinocchio's message (which only says that it failed).
    """
    reasons = [line.strip()[len("Error:"):].strip() for line in console
               if line.strip().startswith("Error:")]
    text = str(failure).strip()
    return reasons[0] if reasons else (text.splitlines()[0] if text
                                       else type(failure).__name__)


def load_robot(urdf_path, ee_frame: str = DEFAULT_EE_FRAME, srdf=None) -> FreeFlyingRobot:
    """Load a free-floating manipulator whose root link is the base.

    Parameters
    ----------
    urdf_path : str or Path
        URDF file. Meshes given as ``package://`` URIs are resolved against
        :func:`package_dirs` (only the replay needs them).
    ee_frame : str
        Name of the end-effector link or frame.
    srdf : str or Path, optional
        An SRDF whose ``<disable_collisions>`` pairs the collision check skips (checked now:
        :func:`planner.model.srdf.read_disabled_pairs`).

    Raises
    ------
    RobotDescriptionError
        If the file is missing or malformed, has no movable joint, has a joint without finite
        limits, is physically meaningless (:mod:`planner.model.validation`), or has no frame named
        ``ee_frame``; or if ``srdf`` is missing, malformed or names a link the URDF lacks.
    """
    path = Path(urdf_path)
    root = _parse_urdf(path)
    _check_joints(root, path)
    check_physics(root, path)
    failure = None
    with console_output() as console:
        try:
            model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        except (RuntimeError, ValueError) as exc:
            failure = exc
    if failure is not None:
        raise RobotDescriptionError(f"Pinocchio cannot build a model from {path}: "
                                    f"{build_failure_reason(console, failure)}") from None
    if console:
        sys.stderr.write("\n".join(console) + "\n")
    if model.nq - 7 != model.nv - 6:
        raise RobotDescriptionError(f"URDF {path} has joints with more than one DoF")
    if not model.existFrame(ee_frame):
        names = sorted({f.name for f in model.frames if f.name not in ("universe",)})
        raise RobotDescriptionError(
            f"URDF {path} has no frame '{ee_frame}'; frames are: {', '.join(names)}")
    joint_names = tuple(model.names[i] for i in range(2, model.njoints))
    lower = np.array(model.lowerPositionLimit[7:], dtype=float)
    upper = np.array(model.upperPositionLimit[7:], dtype=float)
    velocity = np.array(model.velocityLimit[6:], dtype=float)
    for arr in (lower, upper, velocity):
        arr.flags.writeable = False
    base_link = next(f.name for f in model.frames
                     if f.parentJoint == 1 and f.type == pin.FrameType.BODY)
    srdf_path = None if srdf is None else Path(srdf).resolve()
    disabled = () if srdf is None else read_disabled_pairs(srdf_path, model)
    return FreeFlyingRobot(model=model, urdf_path=path.resolve(), ee_frame=ee_frame,
                           ee_frame_id=model.getFrameId(ee_frame), joint_names=joint_names,
                           lower=lower, upper=upper, base_link=base_link,
                           velocity_limit=velocity, srdf_path=srdf_path,
                           disabled_pairs=disabled)
