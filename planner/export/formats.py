"""Export a plan for a simulator or a robot: ``python -m planner.export RESULT.json``.

The joint trajectory is resampled at a fixed rate by evaluating the trajectory family itself
(rebuilt from ``result.json`` by :func:`trajectory_from_result`, segment after segment when the
plan has several), never by interpolating the samples stored in the file. Three formats:

- ``csv``: one row per time, columns ``t [s]``, ``<joint>.position [rad]``,
  ``<joint>.velocity [rad/s]``, ``<joint>.acceleration [rad/s^2]`` for every joint ([m], [m/s],
  [m/s^2] for a prismatic one), then the base pose ``base.x [m]``, ``base.y [m]``,
  ``base.z [m]`` and ``base.qw [1]``, ``base.qx [1]``, ``base.qy [1]``, ``base.qz [1]``
  (inertial frame): every header is a name, a space and its unit in brackets (:func:`csv_columns`);
  numbers written with 17 significant digits, so they read back exactly. A flagged plan (its
  ``warnings``) starts with one comment line ``# warning: ...`` per flag, before the header.
- ``jtraj``: the JSON of ROS ``trajectory_msgs/JointTrajectory`` (``header``, ``joint_names``,
  ``points`` with ``positions``, ``velocities``, ``accelerations``, ``effort`` and
  ``time_from_start`` {``sec``, ``nanosec``}). The joints only: the base is not actuated. A
  flagged plan's message has one more top-level key, ``warnings`` (a list of str).
- ``rosbag2``: a ROS 2 bag (a folder) with that JointTrajectory and the base pose as a
  ``trajectory_msgs/msg/MultiDOFJointTrajectory`` at the same times (:mod:`.rosbag`); a flagged
  plan's warnings are in its metadata's ``custom_data``.

The times are ``k / rate`` rounded to whole nanoseconds (plus t_f if it is not on that grid), and
the trajectory is evaluated at exactly those times, so ``time_from_start`` is exact.

The base pose comes from a rollout (:func:`planner.dynamics.rollout.rollout` with ``record``) of
each segment on ``ceil(duration * rate)`` Magnus steps of the plan's order (at most
:data:`~planner.core.ranges.MAX_STEPS` per segment), from where the segment before left the
base; when the rate does not divide the duration (or asks more samples than steps), the pose
between two step boundaries is interpolated on SE(3) (geodesic, ``exp6``/``log6``).

Input is checked before any work: the result file is read bounded and its fields checked
(:mod:`.reading`), the rate must lie in :data:`RATE_RANGE` and give at most :data:`MAX_SAMPLES`
samples, and ``--out`` must be a new or regular file (:func:`planner.core.io.check_output_file`)
in a writable folder. No file is written with a value that is not finite.

Exit codes: 0 written, 3 written but flagged (the plan's ``warnings``, each repeated on stderr
as a ``warning:`` line and carried in the file), 2 bad input (one ``error:`` line on stderr,
nothing written).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from planner.core.errors import OutputError, PlannerError
from planner.core.io import (
    atomic_write_text,
    check_output_file,
    check_parent_folder,
    check_path_names,
)
from planner.core.lie import quaternion_wxyz_to_rotation, rotation_to_quaternion_wxyz
from planner.core.ranges import MAX_STEPS
from planner.dynamics.rollout import Discretization, rollout
from planner.export.reading import ExportError, check_result, read_result
from planner.export.rosbag import check_bag_folder, replace_rosbag2, write_rosbag2
from planner.model.chain import joint_axis
from planner.model.robot import DEFAULT_EE_FRAME, load_robot
from planner.paths.family import family_from_description
from planner.paths.retiming import Retiming
from planner.paths.segment import PLAN, Segment

FORMATS = ("csv", "jtraj", "rosbag2")
#: Exit code of an export of a flagged plan (as ``python -m planner.solve``'s).
EXIT_FLAGGED = 3
#: The formats whose output is a folder (``--out DIR``), not a file.
FOLDER_FORMATS = ("rosbag2",)
#: Sampling rate of ``python -m planner.solve --export`` [Hz].
DEFAULT_RATE = 100.0
#: Sampling rates accepted [Hz]: a controller's few kHz and far beyond, down to one sample in
#: 1000 s; the times are whole nanoseconds, so far above 1 MHz neighbours would coincide.
RATE_RANGE = (1e-3, 1e6)
#: Most samples written (per file): 1e6 rows of a 6-joint CSV are about 0.5 GB.
MAX_SAMPLES = 1_000_000
#: File (or, for a bag, folder) names ``python -m planner.solve --export`` writes next to
#: result.json, by format.
EXPORT_NAMES = {"csv": "trajectory.csv", "jtraj": "trajectory.jtraj.json",
                "rosbag2": "trajectory.rosbag2"}


@dataclass(frozen=True)
class Samples:
    """A plan resampled at fixed times.

    Attributes
    ----------
    joint_names : list of str
    nanoseconds : ndarray of int, shape (T,)
        Sample times [ns].
    t : ndarray, shape (T,)
        Sample times [s], ``nanoseconds / 1e9``.
    positions, velocities, accelerations : ndarray, shape (T, n)
        Joint angles [rad], rates [rad/s], accelerations [rad/s^2].
    base_position : ndarray, shape (T, 3)
        Base position [m] (inertial frame).
    base_quaternion_wxyz : ndarray, shape (T, 4)
        Base attitude, scalar first.
    prismatic : ndarray of bool, shape (n,)
        Per joint, True for a prismatic joint (positions in m), False for a revolute one (rad).
    base_joint : str
        Name of the free-flyer joint that carries the base (Pinocchio's ``root_joint``).
    warnings : tuple of str
        The plan's flags (result.json ``warnings``), one line each: every format carries them,
        so a flagged plan does not leave flagless.
    """

    joint_names: list
    nanoseconds: np.ndarray
    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    base_position: np.ndarray
    base_quaternion_wxyz: np.ndarray
    prismatic: np.ndarray
    base_joint: str
    warnings: tuple = ()


def plan_flags(doc: dict) -> tuple:
    """The ``warnings`` of a result document, each on one line (none when it has no field)."""
    flags = doc.get("warnings", [])
    if not isinstance(flags, list) or not all(isinstance(w, str) for w in flags):
        raise ExportError("result file field 'warnings' must be a list of strings")
    return tuple(" ".join(w.split()) for w in flags)


def _field(doc: dict, key: str):
    try:
        return doc[key]
    except (KeyError, TypeError):
        raise ExportError(f"result file has no '{key}' field (is it a planner result.json?)")


def trajectory_from_result(doc: dict) -> list:
    """The plan's motion as :class:`~planner.paths.segment.Segment` s, read from ``result.json``.

    The one place that knows how a result names its trajectory: the family of
    ``trajectory_family`` (the paper's when absent, :mod:`planner.paths.family`), rebuilt from
    ``joint_lower``, ``joint_upper``
    and, per segment of ``segments`` (when the result has them: the plan, then e.g. the paper's
    end-effector correction), ``joint_initial``, ``joint_final``, ``duration``,
    ``coefficients_normalized``, ``start_time``, ``kind`` and ``retiming`` (the time law of
    ``duration = "min"``, :class:`~planner.paths.retiming.Retiming`); without ``segments``,
    from the top-level fields of the same names (one segment from t = 0).
    """
    segments = doc.get("segments") or [dict(doc, start_time=0.0)]
    try:
        lower, upper = (np.asarray(_field(doc, k), dtype=float) for k in ("joint_lower",
                                                                          "joint_upper"))
        motions = []
        for seg in segments:
            family = family_from_description(
                seg.get("trajectory_family", doc.get("trajectory_family")),
                np.asarray(_field(seg, "joint_initial"), dtype=float),
                np.asarray(_field(seg, "joint_final"), dtype=float),
                lower, upper, float(_field(seg, "duration")))
            x = np.asarray(_field(seg, "coefficients_normalized"), dtype=float).reshape(-1)
            if x.size != family.dimension or not np.all(np.isfinite(x)):
                raise ExportError(f"coefficients_normalized must be {family.dimension} finite "
                                  "numbers")
            law = seg.get("retiming")
            motions.append(Segment(family, x, family.theta_final,
                                   float(seg.get("start_time", 0.0)), seg.get("kind", PLAN),
                                   None if law is None else Retiming.from_dict(law)))
    except ExportError:
        raise
    except (TypeError, ValueError, AttributeError, KeyError, PlannerError) as exc:
        raise ExportError(f"result file has malformed trajectory fields: {exc}") from None
    return motions


def check_rate(rate, what: str = "--rate") -> float:
    """``rate`` [Hz] as a float if it lies in :data:`RATE_RANGE`, else :class:`ExportError`."""
    try:
        value = float(rate)
    except (TypeError, ValueError):
        raise ExportError(f"{what} must be a number [Hz], got '{rate}'") from None
    low, high = RATE_RANGE
    if not (math.isfinite(value) and low <= value <= high):
        raise ExportError(f"{what} must be a sampling rate in [{low:g}, {high:g}] Hz, got "
                          f"{value:g}")
    return value


def check_sample_count(duration: float, rate: float, what: str = "--rate") -> int:
    """The number of samples of ``duration`` [s] at ``rate`` [Hz]; at most :data:`MAX_SAMPLES`."""
    rate = check_rate(rate, what)
    count = math.floor(duration * rate + 1e-9) + 2
    if count > MAX_SAMPLES:
        raise ExportError(f"{what} {rate:g} Hz gives {count} samples over {duration:g} s; at "
                          f"most {MAX_SAMPLES} are written: choose a rate of at most "
                          f"{math.floor(MAX_SAMPLES / duration * 0.999):g} Hz")
    return count


def sample_times(duration: float, rate: float) -> np.ndarray:
    """Whole-nanosecond times ``k / rate`` in [0, t_f], plus t_f: int array [ns]."""
    check_sample_count(duration, rate)
    end = round(duration * 1e9)
    count = math.floor(duration * rate + 1e-9)
    ns = np.round(np.arange(count + 1) * (1e9 / rate)).astype(np.int64)
    ns = ns[ns <= end]
    return ns if ns[-1] == end else np.append(ns, end)


def _segment_poses(robot, segment: Segment, rot0, pos0, local: np.ndarray, rate: float,
                   order: int, momentum=None):
    """Base rotations (T, 3, 3) and positions (T, 3) along one segment at local times [s].

    A rollout on ``ceil(duration * rate)`` steps (at most :data:`~planner.core.ranges.MAX_STEPS`,
    the rollout's memory bound), then SE(3) geodesics between step boundaries.
    A retimed segment's path is rolled out on its family's own time, and each local time taken
    to the family time at which the path is there (the base pose depends on the path only).
    ``momentum`` ``[P; L]`` (6,): the document's ``momentum`` (None: zero, the system at rest).
    """
    family = segment.trajectory
    steps = min(max(int(math.ceil(segment.duration * rate - 1e-9)), 1), MAX_STEPS)
    motion = rollout(robot, family, segment.shape[None], rot0, pos0,
                     Discretization(steps, order), record=True, momentum=momentum)
    rot, pos = motion.rotation[0], motion.position[0]
    h = family.duration / steps
    local = segment.family_time(local)  # a retimed segment: where its path is at those times
    out_rot, out_pos = np.empty((local.size, 3, 3)), np.empty((local.size, 3))
    for i, ti in enumerate(local):
        k = min(int(ti / h), steps - 1)
        alpha = ti / h - k
        start, end = pin.SE3(rot[k], pos[k]), pin.SE3(rot[k + 1], pos[k + 1])
        if abs(alpha) < 1e-12 or abs(alpha - 1.0) < 1e-12:
            pose = start if abs(alpha) < 1e-12 else end
        else:
            pose = start * pin.exp6(alpha * pin.log6(start.actInv(end)))
        out_rot[i], out_pos[i] = pose.rotation, pose.translation
    return out_rot, out_pos, rot[-1], pos[-1]


def resample(doc: dict, rate: float, robot=None) -> Samples:
    """Evaluate the plan of a ``result.json`` document at ``rate`` [Hz].

    ``robot`` (a :class:`planner.model.robot.FreeFlyingRobot`) is loaded from ``doc["robot"]`` when
    not given. The document's fields are checked first (:func:`.reading.check_result`).
    """
    rate = check_rate(rate, "the sampling rate")
    check_result(doc)
    motions = trajectory_from_result(doc)
    ns = sample_times(motions[-1].start_time + motions[-1].duration, rate)
    starts = np.array([round(segment.start_time * 1e9) for segment in motions], dtype=np.int64)
    which = np.searchsorted(starts, ns, side="right") - 1
    if robot is None:
        robot = load_robot(_field(doc, "robot"), doc.get("ee_frame", DEFAULT_EE_FRAME))
    base = _field(doc, "base_initial")
    rot = quaternion_wxyz_to_rotation(np.asarray(base["quaternion_wxyz"], float))
    pos = np.asarray(base["position"], float)
    order = int(doc.get("rollout", {}).get("order", 6))
    momentum = doc.get("momentum")
    if momentum is not None:  # the drifting base (schema 1.3); older documents: at rest
        momentum = np.concatenate([np.asarray(momentum["linear"], float),
                                   np.asarray(momentum["angular"], float)])
    n = motions[0].trajectory.n_joints
    theta, rates, acc = (np.empty((ns.size, n)) for _ in range(3))
    base_rot, base_pos = np.empty((ns.size, 3, 3)), np.empty((ns.size, 3))
    for k, segment in enumerate(motions):
        sel = which == k
        local = (ns[sel] - starts[k]) / 1e9
        theta[sel], rates[sel], acc[sel] = segment.evaluate(local)
        base_rot[sel], base_pos[sel], rot, pos = _segment_poses(robot, segment, rot, pos,
                                                                local, rate, order,
                                                                momentum)
    names = list(_field(doc, "joint_names"))
    return Samples(joint_names=names, nanoseconds=ns, t=ns / 1e9,
                   positions=theta, velocities=rates, accelerations=acc,
                   base_position=base_pos,
                   base_quaternion_wxyz=rotation_to_quaternion_wxyz(base_rot),
                   prismatic=_prismatic(robot.model, names), base_joint=robot.model.names[1],
                   warnings=plan_flags(doc))


def _prismatic(model, names) -> np.ndarray:
    """Per joint name, whether ``model`` has it as a prismatic joint."""
    kinds = [model.existJointName(name)
             and (joint_axis(model.joints[model.getJointId(name)]) or "R")[0] == "P"
             for name in names]
    return np.array(kinds, dtype=bool)


def csv_columns(joint_names, prismatic=None) -> list:
    """Header of the CSV export: ``name [unit]`` per column.

    ``prismatic`` (one bool per joint, all False when not given) gives a joint lengths [m]
    instead of angles [rad]. The name before the space is the column's name without the unit.
    """
    prismatic = [False] * len(joint_names) if prismatic is None else list(prismatic)
    units = {False: ("rad", "rad/s", "rad/s^2"), True: ("m", "m/s", "m/s^2")}
    joints = [f"{name}.{kind} [{units[bool(p)][k]}]"
              for k, kind in enumerate(("position", "velocity", "acceleration"))
              for name, p in zip(joint_names, prismatic)]
    return ["t [s]", *joints, "base.x [m]", "base.y [m]", "base.z [m]", "base.qw [1]",
            "base.qx [1]", "base.qy [1]", "base.qz [1]"]


def check_finite(samples: Samples) -> Samples:
    """``samples`` if every value is finite and has the rows and columns its names call for.

    One row per time; a column per joint name (and 3 + 4 for the base pose): else
    :class:`ExportError`, and nothing is written.
    """
    n, count = len(samples.joint_names), samples.t.size
    shapes = {"positions": (count, n), "velocities": (count, n), "accelerations": (count, n),
              "base_position": (count, 3), "base_quaternion_wxyz": (count, 4)}
    for name, shape in shapes.items():
        values = getattr(samples, name)
        if values.shape != shape:
            raise ExportError(f"the resampled {name} have shape {values.shape}, not {shape}: "
                              "the result file's fields disagree")
        if not np.all(np.isfinite(values)):
            k = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
            raise ExportError(f"the resampled {name} are not finite at t = {samples.t[k]:.9g} s "
                              "(the result file's coefficients overflow); nothing written")
    return samples


def to_csv(samples: Samples) -> str:
    """The CSV text of resampled points (see the module docstring).

    A flagged plan's warnings come first, one ``# warning: ...`` comment line each, double
    quotes written as single ones (a CSV reader never sees a quoted field there).
    """
    check_finite(samples)
    buffer = io.StringIO()
    for warning in samples.warnings:
        buffer.write(f"# warning: {warning.replace(chr(34), chr(39))}\n")
    writer = csv.writer(buffer, lineterminator="\n")
    header = csv_columns(samples.joint_names, samples.prismatic)
    writer.writerow(header)
    table = np.column_stack([samples.t, samples.positions, samples.velocities,
                             samples.accelerations, samples.base_position,
                             samples.base_quaternion_wxyz])
    if table.shape[1] != len(header):  # check_finite checked the shapes: a guard for edits
        raise ExportError(f"{table.shape[1]} columns for a header of {len(header)}")
    writer.writerows([[f"{v:.17g}" for v in row] for row in table])
    return buffer.getvalue()


def to_joint_trajectory(samples: Samples) -> dict:
    """The ``trajectory_msgs/JointTrajectory`` message of resampled points, as a dict."""
    check_finite(samples)
    points = [{"positions": p.tolist(), "velocities": v.tolist(), "accelerations": a.tolist(),
               "effort": [], "time_from_start": {"sec": int(ns // 10**9),
                                                 "nanosec": int(ns % 10**9)}}
              for p, v, a, ns in zip(samples.positions, samples.velocities,
                                     samples.accelerations, samples.nanoseconds)]
    message = {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
               "joint_names": list(samples.joint_names), "points": points}
    if samples.warnings:  # a flagged plan: the message's one key beyond ROS's
        message["warnings"] = list(samples.warnings)
    return message


def export_text(samples: Samples, fmt: str) -> str:
    """The file text of ``samples`` in format ``csv`` or ``jtraj``."""
    if fmt == "csv":
        return to_csv(samples)
    if fmt == "jtraj":
        return json.dumps(to_joint_trajectory(samples), indent=1, allow_nan=False) + "\n"
    if fmt in FOLDER_FORMATS:
        raise ExportError(f"format '{fmt}' is a folder, not a file's text: write it with "
                          "planner.export.rosbag.write_rosbag2")
    raise ExportError(f"unknown format '{fmt}'; choose one of {', '.join(FORMATS)}")


def write_exports(doc: dict, folder, rate: float = DEFAULT_RATE, robot=None) -> list:
    """Write every format next to result.json (``python -m planner.solve --export``).

    ``folder`` is the run's staging folder: the bag is written as a new folder in it.
    Returns the paths written.
    """
    samples = resample(doc, rate, robot)
    paths = [atomic_write_text(Path(folder) / name, export_text(samples, fmt))
             for fmt, name in EXPORT_NAMES.items() if fmt not in FOLDER_FORMATS]
    return paths + [write_rosbag2(samples, Path(folder) / EXPORT_NAMES["rosbag2"])]


def export_outputs() -> list:
    """What ``--export`` writes in the output folder, for its check before the search.

    Names as :func:`planner.core.io.check_output_dir` takes them (a folder's ends in ``/``).
    """
    return [name + "/" if fmt in FOLDER_FORMATS else name for fmt, name in EXPORT_NAMES.items()]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise ExportError(f"{message} (see --help)")


def run(argv=None) -> int:
    """Run the command line; returns the exit code."""
    p = _Parser(prog="python -m planner.export", description=__doc__.splitlines()[0])
    p.add_argument("result", metavar="RESULT.json")
    p.add_argument("--format", choices=FORMATS, default="csv",
                   help="csv (default), jtraj or rosbag2 (a ROS 2 bag: a folder)")
    p.add_argument("--rate", default=str(DEFAULT_RATE), metavar="HZ",
                   help=f"sampling rate [Hz] (default {DEFAULT_RATE:g})")
    p.add_argument("--out", required=True, metavar="FILE|DIR",
                   help="file to write; for rosbag2 the bag's folder (a new one, or an old bag "
                        "that it replaces)")
    args = p.parse_args(argv)
    rate = check_rate(args.rate)
    out = check_output(args.out, args.format)
    doc = read_result(args.result)
    motions = trajectory_from_result(doc)
    check_sample_count(motions[-1].start_time + motions[-1].duration, rate)
    samples = resample(doc, rate)
    if args.format in FOLDER_FORMATS:
        replace_rosbag2(samples, out)
    else:
        check_output_file(out)  # still a regular file (or none) after the work
        atomic_write_text(out, export_text(samples, args.format))
    for warning in samples.warnings:  # the plan's flags travel with it
        print(f"warning: {warning}", file=sys.stderr)
    return EXIT_FLAGGED if samples.warnings else 0


def check_output(path, fmt: str) -> Path:
    """Check, before any work, that ``--out`` can receive the export of format ``fmt``.

    A file format replaces only a regular file (never a symlink, FIFO, device or folder:
    :func:`planner.core.io.check_output_file`), a bag only an old bag or an empty folder; the
    names must fit NAME_MAX and the folder must exist and be writable.

    Raises
    ------
    OutputError
        One line naming ``--out`` and the problem.
    """
    out = Path(path)
    try:
        check_path_names(out, "output file")
        if fmt in FOLDER_FORMATS:
            check_bag_folder(out, "--out")
        elif out.is_dir() and not out.is_symlink():
            raise OutputError(f"{out} is a folder; give a file name")
        else:
            check_output_file(out)
    except OutputError as exc:
        text = str(exc)
        raise OutputError(text if text.startswith("--out") else f"--out {text}") from None
    return check_parent_folder(out, f"--out {out}")


def main(argv=None) -> int:
    """Entry point: bad input becomes one ``error:`` line on stderr and exit code 2."""
    try:
        return run(argv)
    except PlannerError as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
