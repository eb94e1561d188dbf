"""Physical validation of a URDF before Pinocchio (urdfdom) reads it.

urdfdom accepts physically meaningless robots: it turns ``mass="nan"`` or ``"inf"`` into 0 with a
C++ message, keeps negative masses and non-positive-definite inertias, and Pinocchio turns a zero
joint axis into a joint that does not rotate. The planner would then return a meaningless plan
(F null, the base correction not converging) with exit code 0. These checks read the XML
themselves and raise a one-line :class:`RobotDescriptionError` naming the link or joint.

What is accepted:

- a link without ``<inertial>``, or with ``mass = 0`` and a zero inertia, is a massless frame (the
  example-robot-data arms have such links); the base (the root link) must have a mass;
- every other mass is finite and > 0, its inertia (about the centre of mass) symmetric positive
  definite with principal moments that satisfy the triangle inequality
  ``I_1 + I_2 >= I_3`` (any real body does);
- joint axes are finite and non-zero, every ``origin`` is finite;
- ``<mimic>`` joints are rejected: the planner gives every joint its own trajectory, so honouring a
  mimic would silently change the task;
- every ``<collision>`` has exactly one ``<geometry>`` holding exactly one shape: a ``<box>`` whose
  three sizes, a ``<cylinder>`` whose radius and length, a ``<sphere>`` whose radius are finite
  and > 0, or a ``<mesh>`` with a file name (and a finite scale > 0), and so does every
  ``<visual>``. urdfdom drops a ``<collision>`` it cannot parse (and the link's collisions with a
  ``<visual>`` it cannot parse) with a C++ message and no error, and keeps a negative box size: the
  link would then be left out of the clearance check in silence.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from planner.core.errors import RobotDescriptionError

#: Relative slack of the triangle inequality (URDF values are often rounded to 4 digits).
TRIANGLE_TOLERANCE = 1e-6
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _numbers(text, count: int, default: str):
    """Parse ``count`` whitespace-separated numbers; None if malformed."""
    parts = (default if text is None else text).split()
    if len(parts) != count:
        return None
    try:
        return [float(p) for p in parts]
    except ValueError:
        return None


def _check_origin(element: ET.Element, what: str, path: Path) -> None:
    origin = element.find("origin")
    if origin is None:
        return
    for attribute in ("xyz", "rpy"):
        values = _numbers(origin.get(attribute), 3, "0 0 0")
        if values is None or not all(math.isfinite(v) for v in values):
            raise RobotDescriptionError(
                f"{what} in {path} has <origin {attribute}=\"{origin.get(attribute)}\">; need "
                "three finite numbers")


def _inertia_matrix(inertia: ET.Element | None, link: str, path: Path) -> np.ndarray:
    if inertia is None:
        raise RobotDescriptionError(f"link '{link}' in {path} has a mass but no <inertia>")
    values = {}
    for key in _INERTIA_KEYS:
        try:
            values[key] = float(inertia.get(key, "0"))
        except ValueError:
            values[key] = math.nan
        if not math.isfinite(values[key]):
            raise RobotDescriptionError(
                f"link '{link}' in {path} has inertia {key}=\"{inertia.get(key)}\"; need a "
                "finite number [kg m^2]")
    v = values
    return np.array([[v["ixx"], v["ixy"], v["ixz"]],
                     [v["ixy"], v["iyy"], v["iyz"]],
                     [v["ixz"], v["iyz"], v["izz"]]])


def check_inertial(link: ET.Element, path: Path, is_base: bool) -> None:
    """Check the ``<inertial>`` of one link (see the module docstring for the rules)."""
    name = link.get("name")
    what = "base link" if is_base else "link"
    inertial = link.find("inertial")
    if inertial is None:
        if is_base:
            raise RobotDescriptionError(
                f"base link '{name}' in {path} has no <inertial>: a free-floating base needs a "
                "mass > 0 and an inertia")
        return
    _check_origin(inertial, f"the <inertial> of link '{name}'", path)
    mass_element = inertial.find("mass")
    text = None if mass_element is None else mass_element.get("value")
    try:
        mass = float(text)
    except (TypeError, ValueError):
        mass = math.nan
    if not math.isfinite(mass) or mass < 0 or (mass == 0 and is_base):
        raise RobotDescriptionError(
            f"{what} '{name}' in {path} has mass {text!r}; need a finite mass > 0 [kg]")
    matrix = _inertia_matrix(inertial.find("inertia"), name, path)
    if mass == 0:
        if np.any(matrix != 0):
            raise RobotDescriptionError(
                f"link '{name}' in {path} has mass 0 but a non-zero inertia; give it a mass > 0 "
                "(or a zero inertia for a massless frame)")
        return
    moments = np.linalg.eigvalsh(matrix)
    if moments[0] <= 0:
        raise RobotDescriptionError(
            f"{what} '{name}' in {path} has an inertia that is not positive definite "
            f"(principal moments {np.array2string(moments, precision=4)} kg m^2)")
    if moments[0] + moments[1] < moments[2] * (1 - TRIANGLE_TOLERANCE):
        raise RobotDescriptionError(
            f"{what} '{name}' in {path} has principal moments "
            f"{np.array2string(moments, precision=4)} kg m^2 that violate the triangle "
            "inequality I1 + I2 >= I3: no rigid body has this inertia")


def check_joint(joint: ET.Element, path: Path) -> None:
    """Check a joint's origin and axis and reject ``<mimic>``."""
    name = joint.get("name")
    _check_origin(joint, f"joint '{name}'", path)
    if joint.find("mimic") is not None:
        raise RobotDescriptionError(
            f"joint '{name}' in {path} has <mimic>, which the planner does not honour (every "
            "joint gets its own trajectory): remove it or make the joint fixed")
    if joint.get("type") in (None, "fixed"):
        return
    axis = joint.find("axis")
    text = None if axis is None else axis.get("xyz")
    values = _numbers(text, 3, "1 0 0")
    if values is None or not all(math.isfinite(v) for v in values):
        raise RobotDescriptionError(
            f"joint '{name}' in {path} has <axis xyz=\"{text}\">; need three finite numbers")
    if math.sqrt(sum(v * v for v in values)) < 1e-9:
        raise RobotDescriptionError(
            f"joint '{name}' in {path} has a zero axis <axis xyz=\"{text}\">; give the "
            "direction it moves about")


#: The attributes each URDF shape needs, every one finite and > 0 ([m]).
SHAPE_SIZES = {"box": (("size", 3),), "cylinder": (("radius", 1), ("length", 1)),
               "sphere": (("radius", 1),)}


def _check_shape(shape: ET.Element, where: str, path: Path) -> None:
    if shape.tag == "mesh":
        if not (shape.get("filename") or "").strip():
            raise RobotDescriptionError(f"{where} in {path} has a <mesh> without a filename")
        needs = (("scale", 3),) if shape.get("scale") is not None else ()
    elif shape.tag in SHAPE_SIZES:
        needs = SHAPE_SIZES[shape.tag]
    else:
        raise RobotDescriptionError(
            f"{where} in {path} has a <{shape.tag}> shape; need one of <box>, <cylinder>, "
            "<sphere> or <mesh>")
    for attribute, count in needs:
        text = shape.get(attribute)
        values = None if text is None else _numbers(text, count, "")
        if values is None or not all(math.isfinite(v) and v > 0 for v in values):
            numbers = "a number" if count == 1 else f"{count} numbers"
            raise RobotDescriptionError(
                f"{where} in {path} has <{shape.tag} {attribute}=\"{text}\">; need {numbers}, "
                "finite and > 0 [m]")


def check_collisions(link: ET.Element, path: Path) -> None:
    """Check that every ``<collision>`` and ``<visual>`` of a link holds one shape of finite size.

    Visuals too: urdfdom drops a link's ``<collision>`` elements along with a visual it cannot
    parse.
    """
    name = link.get("name")
    elements = [(tag, k, element) for tag in ("collision", "visual")
                for k, element in enumerate(link.findall(tag))]
    for tag, k, collision in elements:
        where = f"<{tag}> {k + 1} of link '{name}'"
        _check_origin(collision, where, path)
        geometries = collision.findall("geometry")
        if len(geometries) != 1:
            raise RobotDescriptionError(
                f"{where} in {path} has {len(geometries)} <geometry> elements; need exactly one")
        shapes = list(geometries[0])
        if len(shapes) != 1:
            raise RobotDescriptionError(
                f"{where} in {path} has {len(shapes)} shapes in its <geometry>; need exactly one "
                "(<box>, <cylinder>, <sphere> or <mesh>)")
        _check_shape(shapes[0], where, path)


def root_link(root: ET.Element) -> ET.Element | None:
    """The link that is no joint's child (the free-floating base); None if not exactly one.

    A tree without a single root is left to urdfdom, whose message names the broken joint.
    """
    children = {child.get("link") for joint in root.iter("joint")
                if (child := joint.find("child")) is not None}
    roots = [link for link in root.iter("link") if link.get("name") not in children]
    return roots[0] if len(roots) == 1 else None


def check_physics(root: ET.Element, path: Path) -> None:
    """Run every check of this module on a parsed URDF.

    Raises
    ------
    RobotDescriptionError
        Naming the first offending link or joint.
    """
    base = root_link(root)
    for link in root.iter("link"):
        check_inertial(link, path, is_base=link is base)
        check_collisions(link, path)
    for joint in root.iter("joint"):
        check_joint(joint, path)
