"""A ROS 2 bag of a resampled plan: ``python -m planner.export --format rosbag2 --out DIR``.

Written with the pure-Python ``rosbags`` library (no ROS install): a rosbag2 folder of format
version 8, sqlite3 storage (the storage every ROS 2 distribution reads without a plug-in), CDR
messages of the ROS 2 Humble definitions (the two types' hashes are the same in Jazzy and
Kilted). Two topics, one message each, both at bag time 0 with ``header.stamp`` 0 (run when
received, as a controller takes a trajectory):

- ``/joint_trajectory``: ``trajectory_msgs/msg/JointTrajectory``, the points of the ``jtraj``
  export (positions, velocities, accelerations, empty effort, ``time_from_start``).
- ``/base_trajectory``: ``trajectory_msgs/msg/MultiDOFJointTrajectory`` in the frame ``world``
  (the inertial frame): one joint, the free flyer (Pinocchio's ``root_joint``), whose transform
  at each point is the base pose at the same ``time_from_start`` as the joint point of the same
  index; its twists are left empty (the message makes them optional).

Why one MultiDOFJointTrajectory rather than a PoseStamped per sample: the base of a free-floating
robot is a floating joint, and MoveIt describes such a motion as the pair JointTrajectory +
MultiDOFJointTrajectory (``moveit_msgs/msg/RobotTrajectory``) on one ``time_from_start`` axis;
per-sample PoseStamped messages would put the base on a second time axis (the bag's stamps)
and split one plan into hundreds of messages.

A flagged plan's warnings are in the bag's metadata (``metadata.yaml`` ``custom_data``, the
rosbag2 map of strings for what the recorder knows): :data:`WARNINGS_KEY`, a JSON list.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np

from planner.core.errors import OutputError
from planner.core.io import check_path_names, replaced_folder

#: Topic and message type of each message in the bag.
TOPICS = {"/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
          "/base_trajectory": "trajectory_msgs/msg/MultiDOFJointTrajectory"}
#: ``header.frame_id`` of the base trajectory: the inertial frame.
INERTIAL_FRAME = "world"
#: The rosbag2 format version written (rosbags writes 8 or 9; 8 keeps the QoS as a YAML string).
BAG_VERSION = 8
#: Key of the plan's warnings (a JSON list of str) in the metadata's ``custom_data``.
WARNINGS_KEY = "ffplanner.warnings"
#: What a rosbag2 folder holds: its metadata and storage files.
_BAG_FILES = (".db3", ".mcap", ".db3.zstd", ".mcap.zstd")


def typestore():
    """The ``rosbags`` type store the bag's messages are built and read with (ROS 2 Humble)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def check_bag_folder(path, what: str = "the bag") -> Path:
    """Check that a bag may be written at ``path``; return it.

    ``path`` may be missing, an empty folder or a rosbag2 folder (a ``metadata.yaml`` and its
    storage files), which the bag replaces whole; anything else (a file, a symlink, a folder
    holding other files) is refused, so nothing but an old bag is ever removed.

    Raises
    ------
    OutputError
        Naming ``what`` and the path.
    """
    check_path_names(path, "output folder")
    path = Path(path)
    if path.is_symlink():
        raise OutputError(f"{what} {path} is a symlink; give a folder name (the bag replaces "
                          "it whole)")
    if not path.exists():
        return path
    if not path.is_dir():
        raise OutputError(f"{what} {path} is a file, not a folder: a rosbag2 bag is a folder; "
                          "give a new folder name")
    entries = list(path.iterdir())
    others = [e.name for e in entries if e.name != "metadata.yaml" and not (
        e.is_file() and not e.is_symlink() and e.name.endswith(_BAG_FILES))]
    if entries and (others or not (path / "metadata.yaml").is_file()):
        raise OutputError(f"{what} {path} is a folder that is not a rosbag2 bag (it holds "
                          f"{', '.join(sorted(others)[:3]) or 'no metadata.yaml'}); give a new "
                          "folder name or an old bag to replace")
    return path


def messages(samples, store=None) -> dict:
    """The bag's messages by topic (rosbags message objects) of a resampled plan.

    Parameters
    ----------
    samples : planner.export.formats.Samples
    store : rosbags Typestore, optional
        :func:`typestore` when not given.
    """
    store = typestore() if store is None else store
    t = store.types
    duration, time = t["builtin_interfaces/msg/Duration"], t["builtin_interfaces/msg/Time"]
    header = t["std_msgs/msg/Header"]
    sec = [int(ns // 10**9) for ns in samples.nanoseconds]
    nanosec = [int(ns % 10**9) for ns in samples.nanoseconds]
    point = t["trajectory_msgs/msg/JointTrajectoryPoint"]
    joints = t["trajectory_msgs/msg/JointTrajectory"](
        header=header(stamp=time(sec=0, nanosec=0), frame_id=""),
        joint_names=list(samples.joint_names),
        points=[point(positions=np.array(p, dtype=np.float64),
                      velocities=np.array(v, dtype=np.float64),
                      accelerations=np.array(a, dtype=np.float64),
                      effort=np.empty(0, dtype=np.float64),
                      time_from_start=duration(sec=s, nanosec=n))
                for p, v, a, s, n in zip(samples.positions, samples.velocities,
                                         samples.accelerations, sec, nanosec)])
    vector, quaternion = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Quaternion"]
    transform = t["geometry_msgs/msg/Transform"]
    multi = t["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"]
    base = t["trajectory_msgs/msg/MultiDOFJointTrajectory"](
        header=header(stamp=time(sec=0, nanosec=0), frame_id=INERTIAL_FRAME),
        joint_names=[samples.base_joint],
        points=[multi(transforms=[transform(
                    translation=vector(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    rotation=quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]),
                                        w=float(q[0])))],
                      velocities=[], accelerations=[], time_from_start=duration(sec=s, nanosec=n))
                for p, q, s, n in zip(samples.base_position, samples.base_quaternion_wxyz, sec,
                                      nanosec)])
    return dict(zip(TOPICS, (joints, base)))


def write_rosbag2(samples, path) -> Path:
    """Write the bag of ``samples`` as the new folder ``path`` (which must not exist)."""
    from rosbags.rosbag2 import Writer, WriterError

    store = typestore()
    try:
        with Writer(path, version=BAG_VERSION) as writer:
            if samples.warnings:
                writer.set_custom_data(WARNINGS_KEY, json.dumps(list(samples.warnings)))
            for topic, message in messages(samples, store).items():
                connection = writer.add_connection(topic, TOPICS[topic], typestore=store)
                writer.write(connection, 0, store.serialize_cdr(message, TOPICS[topic]))
    except (WriterError, OSError, sqlite3.Error) as exc:
        raise OutputError(f"cannot write the bag {path}: {exc}") from None
    return Path(path)


def replace_rosbag2(samples, path) -> Path:
    """Write the bag of ``samples`` at ``path``, replacing an old bag there whole.

    Built beside ``path`` and renamed into place (:func:`planner.core.io.replaced_folder`):
    nothing is half-written on failure. ``path`` is checked by :func:`check_bag_folder` first.
    """
    check_bag_folder(path)
    try:
        with replaced_folder(path) as stage:
            write_rosbag2(samples, stage)
    except OutputError as exc:  # name the bag as the user knows it
        raise OutputError(str(exc).replace(str(stage), str(path))) from None
    return Path(path)
