"""The standard arms: example-robot-data arms the planner mounts on the paper's satellite.

One list, used by ``--robot NAME`` / ``[robot] urdf = NAME`` (:mod:`planner.config.files`), by the
composition of the URDF (:mod:`planner.model.mount`) and by the shipped ``configs/NAME.toml``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ArmSpec:
    """How to mount one example-robot-data arm.

    Attributes
    ----------
    urdf : str
        Path of the arm's URDF inside example-robot-data's ``robots`` folder.
    mount_link : str
        The arm link fixed to the satellite.
    tool_link : str
        The link at which ``end_effector`` is attached.
    drop_links : tuple of str
        Links removed with the joints attached to them (e.g. a ``world`` link).
    fix_joints : tuple of str
        Movable joints turned into fixed joints (not planned).
    """

    urdf: str
    mount_link: str
    tool_link: str
    drop_links: tuple = ()
    fix_joints: tuple = ()


STANDARD_ARMS = {
    "ur5": ArmSpec(urdf="ur_description/urdf/ur5_robot.urdf", mount_link="base_link",
                   tool_link="tool0", drop_links=("world",)),
    "panda": ArmSpec(urdf="panda_description/urdf/panda.urdf", mount_link="panda_link0",
                     tool_link="panda_hand_tcp",
                     fix_joints=("panda_finger_joint1", "panda_finger_joint2")),
}
