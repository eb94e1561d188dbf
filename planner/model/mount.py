"""Standard arms from example-robot-data mounted on the paper's satellite base.

:func:`mount_arm` writes a plain URDF (the user can open and edit it) in which the root link is
the paper's 500 kg base, the arm's base link is fixed on the base's top face (the point where the
paper's joint 1 sits, 2 m above the base centre of mass), and a link ``end_effector`` is fixed at
the arm's tool frame. Mesh URIs stay ``package://example-robot-data/...``; they resolve through
:func:`planner.model.robot.package_dirs`.

Collision geometry comes along unchanged: the arm's own ``<collision>`` meshes and, with the
copied base link, the satellite's ``<collision>`` cylinder (:mod:`planner.collision.geometry`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from planner.core.data import ROBOT_DIR
from planner.core.errors import RobotDescriptionError
from planner.core.io import atomic_write_text
from planner.model.arms import STANDARD_ARMS
from planner.model.robot import example_robot_data_dir

#: The paper's robot, whose base link is reused for the mounted arms.
PAPER_URDF = ROBOT_DIR / "paper_6dof.urdf"
#: Name of the satellite base link in composed URDFs.
SATELLITE_LINK = "satellite"


_MOUNT_XYZ = "0 0 2"  # top face of the paper's base: l0 / 2 above its centre of mass [m]


def compose_urdf(name: str) -> str:
    """Return the URDF text of arm ``name`` mounted on the paper's base."""
    try:
        spec = STANDARD_ARMS[name]
    except KeyError:
        raise RobotDescriptionError(
            f"unknown standard arm '{name}'; choose one of {', '.join(STANDARD_ARMS)} "
            "or give a URDF path") from None
    arm = ET.parse(example_robot_data_dir() / spec.urdf).getroot()
    paper = ET.parse(PAPER_URDF).getroot()

    for elem in list(arm):
        if elem.tag in ("gazebo", "transmission"):
            arm.remove(elem)
        elif elem.tag == "link" and elem.get("name") in spec.drop_links:
            arm.remove(elem)
        elif elem.tag == "joint":
            links = {elem.find("parent").get("link"), elem.find("child").get("link")}
            if links & set(spec.drop_links):
                arm.remove(elem)
            elif elem.get("name") in spec.fix_joints:
                elem.set("type", "fixed")
                for child in list(elem):
                    if child.tag in ("axis", "limit", "mimic", "dynamics", "safety_controller"):
                        elem.remove(child)

    base = paper.find("link[@name='base']")
    base.set("name", SATELLITE_LINK)
    for material in paper.findall("material"):
        arm.insert(0, material)
    arm.insert(len(paper.findall("material")), base)
    arm.set("name", f"{name}_on_satellite")
    mount = ET.SubElement(arm, "joint", name="satellite_mount", type="fixed")
    ET.SubElement(mount, "parent", link=SATELLITE_LINK)
    ET.SubElement(mount, "child", link=spec.mount_link)
    ET.SubElement(mount, "origin", xyz=_MOUNT_XYZ, rpy="0 0 0")
    tool = ET.SubElement(arm, "joint", name="end_effector_joint", type="fixed")
    ET.SubElement(tool, "parent", link=spec.tool_link)
    ET.SubElement(tool, "child", link="end_effector")
    ET.SubElement(tool, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(arm, "link", name="end_effector")
    ET.indent(arm)
    header = (f"<?xml version=\"1.0\"?>\n<!-- {name} from example-robot-data mounted on the "
              "paper's satellite base by planner.model.mount; edit freely. -->\n")
    return header + ET.tostring(arm, encoding="unicode") + "\n"


def composed_urdf_name(name: str) -> str:
    """The file name of arm ``name`` mounted on the satellite: ``<name>_on_satellite.urdf``."""
    return f"{name}_on_satellite.urdf"


def composed_arm(urdf_name: str) -> str | None:
    """The standard arm whose composed URDF is called ``urdf_name``; None for any other name."""
    return next((name for name in STANDARD_ARMS if composed_urdf_name(name) == urdf_name), None)


def mount_arm(name: str, out_dir) -> Path:
    """Write ``OUT_DIR/<name>_on_satellite.urdf`` and return its path."""
    path = Path(out_dir) / composed_urdf_name(name)
    atomic_write_text(path, compose_urdf(name))
    return path
