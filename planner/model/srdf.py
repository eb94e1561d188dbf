"""The semantic description beside a URDF: the collision pairs an SRDF disables.

MoveIt keeps what a URDF cannot say in an SRDF file (``robot_description_semantic``); the
planner reads one part of it, the ``<disable_collisions link1="..." link2="..."/>`` entries
(``[robot] srdf``). Pinocchio's own reader (``pin.removeCollisionPairs``, used by
:func:`planner.collision.geometry.build_collision_model`) skips a link it does not know with a
console message; :func:`read_disabled_pairs` checks the file first, so that a missing file,
malformed XML or a misspelt link is an error naming it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from planner.core.errors import RobotDescriptionError
from planner.core.io import read_bytes


def read_disabled_pairs(srdf_path, model: pin.Model) -> tuple:
    """The ``(link1, link2)`` pairs an SRDF's ``<disable_collisions>`` lists, checked.

    Parameters
    ----------
    srdf_path : str or Path
        The SRDF file.
    model : pinocchio.Model
        The robot it describes: every named link must be one of its links (body frames).

    Raises
    ------
    RobotDescriptionError
        If the file is missing or is not XML, its root is not ``<robot>``, an entry lacks
        ``link1`` / ``link2``, or names a link the model does not have.
    """
    path = Path(srdf_path)
    data = read_bytes(path, "SRDF", RobotDescriptionError)
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise RobotDescriptionError(f"SRDF {path} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise RobotDescriptionError(f"SRDF {path}: the root element is <{root.tag}>, "
                                    "not <robot>")
    links = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    pairs = []
    for entry in root.iter("disable_collisions"):
        names = (entry.get("link1"), entry.get("link2"))
        if None in names:
            raise RobotDescriptionError(f"SRDF {path}: a <disable_collisions> needs link1 and "
                                        f"link2, got {dict(entry.attrib)}")
        unknown = [name for name in names if name not in links]
        if unknown:
            raise RobotDescriptionError(
                f"SRDF {path}: <disable_collisions> names link {unknown[0]!r}, which the URDF "
                f"does not have; its links are: {', '.join(sorted(links))}")
        pairs.append(names)
    return tuple(pairs)
