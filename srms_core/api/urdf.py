"""URDF of the arm from an :class:`~srms_core.model.arm.ArmModel` (``robot_description``).

The rigid-body skeleton of the model, for RViz, robot_state_publisher, MoveIt and
ros2_control: joint angles from ``joint_states`` give the rigid arm's TF; the elastic
deflection is not in a URDF (the simulator publishes it on ``tip_deflection``).

Frames (the model's, planar in x-y, every joint about +z):

* ``base`` (default ``srms_base``): origin at the shoulder O1, x along the Shuttle axis,
  y in the arm plane. The Shuttle hangs off it as the fixed link ``shuttle`` at its
  centre of mass (Delta_y, 0, 0).
* joint 1 (``shoulder_pitch``) at O1 -> ``upper_arm`` (link 1, along its +x, length L1);
  joint 2 (``elbow_pitch``) at x = L1 -> ``lower_arm`` (link 2, length L2);
  joint 3 (``wrist_pitch``) at x = L2 -> ``end_effector`` (rigid, massless, length L3);
  fixed joint at x = L3 + a -> ``payload`` (its centre of mass G).

A joint position is the model's joint angle theta_j [rad] (``configuration.theta_deg``
in radians, the simulator's ``joint_states``), so the rest pose theta = 0 is the arm
stretched along the Shuttle axis.

Mass properties follow the model: the links are uniform line masses (mass m_b L at
mid-length, inertia m_b L^2 / 12 about it, no rotary inertia about their own axis:
Euler-Bernoulli beams), the payload and the Shuttle rigid bodies with the data set's
mass and in-plane inertia. The model is planar and gives no out-of-plane inertia; the
URDF completes each body as a planar lamina in the arm plane (perpendicular-axis
theorem: ixx + iyy = izz), the physically admissible completion closest to the model.
Joint limits are the drives' (:class:`srms_core.reduced.joints.DriveParams`): effort = torque
limit, velocity = rate limit, position +-2 pi. Visual geometry is for display only
(the model has no cross-section; the links are drawn as 0.33 m tubes, see
msg_docs/dataset.md); there is no collision geometry.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import Sequence

from ..model.arm import ArmModel
from ..model.validation import choice
from ..reduced.joints import DriveParams

__all__ = ["DEFAULT_JOINT_NAMES", "DEFAULT_BASE_LINK", "LINK_NAMES", "ROS2_CONTROL", "COMMAND_INTERFACES", "arm_urdf"]

#: Joint names of joints 1-3 (the simulator node's ``joints`` parameter default).
DEFAULT_JOINT_NAMES = ("shoulder_pitch", "elbow_pitch", "wrist_pitch")
#: Root link: the simulator's ``frame_id`` default (Shuttle body frame, origin O1).
DEFAULT_BASE_LINK = "srms_base"
#: Child links of joints 1-3, then the payload.
LINK_NAMES = ("upper_arm", "lower_arm", "end_effector", "payload")

#: ``<ros2_control>`` hardware of each ``ros2_control`` choice: the plugin and its parameters.
#: ``topic_based``: topic_based_ros2_control's TopicBasedSystem, which publishes the commands
#: on the simulator's ``joint_commands`` and reads its ``joint_states``.
ROS2_CONTROL = {"topic_based": ("topic_based_ros2_control/TopicBasedSystem",
                                {"joint_commands_topic": "/joint_commands", "joint_states_topic": "/joint_states"})}
#: the command interfaces the simulator takes on joint_commands (its ``command_interface``)
COMMAND_INTERFACES = ("effort", "velocity", "position")

TUBE_RADIUS = 0.165  # m, display only: the 0.33 m tube of msg_docs/dataset.md
PAYLOAD_RADIUS = 0.5  # m, display only


def _num(v: float) -> str:
    return repr(float(v))  # shortest exact round trip


def _xyz(x: float, y: float = 0.0, z: float = 0.0) -> str:
    return f"{_num(x)} {_num(y)} {_num(z)}"


def _inertial(parent, mass: float, com_x: float, ixx: float, iyy: float, izz: float) -> None:
    el = ET.SubElement(parent, "inertial")
    ET.SubElement(el, "origin", xyz=_xyz(com_x), rpy="0 0 0")
    ET.SubElement(el, "mass", value=_num(mass))
    ET.SubElement(el, "inertia", ixx=_num(ixx), ixy="0", ixz="0", iyy=_num(iyy), iyz="0", izz=_num(izz))


def _visual_tube(parent, length: float, radius: float, rgba: str) -> None:
    if length <= 0.0:
        return
    vis = ET.SubElement(parent, "visual")
    ET.SubElement(vis, "origin", xyz=_xyz(length / 2), rpy=f"0 {_num(math.pi / 2)} 0")
    geo = ET.SubElement(vis, "geometry")
    ET.SubElement(geo, "cylinder", radius=_num(radius), length=_num(length))
    mat = ET.SubElement(vis, "material", name=f"srms_{parent.get('name')}")
    ET.SubElement(mat, "color", rgba=rgba)


def _check_names(joint_names: Sequence[str], base_link: str) -> tuple[str, str, str]:
    names = tuple(joint_names)
    if len(names) != 3 or not all(isinstance(n, str) and n for n in names) or len(set(names)) != 3:
        raise ValueError(f"joint names must be 3 distinct non-empty strings (shoulder, elbow, wrist), "
                         f"got {list(joint_names)!r}")
    if not isinstance(base_link, str) or not base_link or base_link in LINK_NAMES + ("shuttle",):
        raise ValueError(f"base link must be a non-empty name other than {', '.join(LINK_NAMES + ('shuttle',))}, "
                         f"got {base_link!r}")
    return names


def _ros2_control(robot, kind: str, names, command_interface: str) -> None:
    """The ``<ros2_control>`` block of ``kind`` (:data:`ROS2_CONTROL`): one command interface
    per joint (the simulator's ``command_interface``), position, velocity and effort states."""
    plugin, params = ROS2_CONTROL[kind]
    rc = ET.SubElement(robot, "ros2_control", name=robot.get("name"), type="system")
    hw = ET.SubElement(rc, "hardware")
    ET.SubElement(hw, "plugin").text = plugin
    for key, value in params.items():
        ET.SubElement(hw, "param", name=key).text = value
    for joint in names:
        el = ET.SubElement(rc, "joint", name=joint)
        ET.SubElement(el, "command_interface", name=command_interface)
        for state in ("position", "velocity", "effort"):
            ET.SubElement(el, "state_interface", name=state)


def arm_urdf(arm: ArmModel, joint_names: Sequence[str] = DEFAULT_JOINT_NAMES,
             base_link: str = DEFAULT_BASE_LINK, drive_params=None, name: str = "srms",
             ros2_control: str | None = None, command_interface: str = "velocity") -> str:
    """URDF text (UTF-8 XML) of ``arm``'s rigid skeleton; see the module docstring.

    ``drive_params``: a :class:`srms_core.reduced.joints.DriveParams` for the joint limits
    (default: its defaults, the simulator's). ``ros2_control``: None, or a key of
    :data:`ROS2_CONTROL` to add the ``<ros2_control>`` block of that hardware interface, with
    ``command_interface`` (one of :data:`COMMAND_INTERFACES`, as the simulator node's
    parameter) on every joint. Raises ValueError for bad names or choices."""
    names = _check_names(joint_names, base_link)
    if ros2_control is not None:
        choice("ros2_control", ros2_control, tuple(ROS2_CONTROL))
    choice("command_interface", command_interface, COMMAND_INTERFACES)
    drives = drive_params if drive_params is not None else DriveParams()
    robot = ET.Element("robot", name=name)
    robot.append(ET.Comment(
        " Generated by srms_core.api.urdf from the arm parameters (python -m srms_core urdf); do not edit. "
        "Rigid skeleton of the planar model, joints about z; elastic deflection is not represented. "))

    base = ET.SubElement(robot, "link", name=base_link)  # no inertial: the root (KDL ignores it)
    shuttle = ET.SubElement(robot, "link", name="shuttle")
    _inertial(shuttle, arm.Ms, 0.0, arm.Is / 2, arm.Is / 2, arm.Is)
    j = ET.SubElement(robot, "joint", name="shuttle_joint", type="fixed")
    ET.SubElement(j, "parent", link=base.get("name"))
    ET.SubElement(j, "child", link="shuttle")
    ET.SubElement(j, "origin", xyz=_xyz(arm.dy), rpy="0 0 0")

    bodies = ((arm.L1, arm.m1 * arm.L1, "0.75 0.75 0.75 1"), (arm.L2, arm.m2 * arm.L2, "0.75 0.75 0.75 1"),
              (arm.L3, 0.0, "0.4 0.4 0.4 1"))
    parent, offset = base_link, 0.0
    for k, (joint, link, (length, mass, rgba)) in enumerate(zip(names, LINK_NAMES, bodies)):
        el = ET.SubElement(robot, "link", name=link)
        if mass > 0.0:
            i_mid = mass * length ** 2 / 12.0
            _inertial(el, mass, length / 2, 0.0, i_mid, i_mid)
        _visual_tube(el, length, TUBE_RADIUS if k < 2 else 0.6 * TUBE_RADIUS, rgba)
        j = ET.SubElement(robot, "joint", name=joint, type="revolute")
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=link)
        ET.SubElement(j, "origin", xyz=_xyz(offset), rpy="0 0 0")
        ET.SubElement(j, "axis", xyz="0 0 1")
        ET.SubElement(j, "limit", lower=_num(-2 * math.pi), upper=_num(2 * math.pi),
                      effort=_num(drives.torque_limit[k]), velocity=_num(drives.rate_limit[k]))
        parent, offset = link, length

    payload = ET.SubElement(robot, "link", name=LINK_NAMES[3])
    _inertial(payload, arm.Mp, 0.0, arm.Ip / 2, arm.Ip / 2, arm.Ip)
    vis = ET.SubElement(payload, "visual")
    ET.SubElement(vis, "origin", xyz="0 0 0", rpy="0 0 0")
    ET.SubElement(ET.SubElement(vis, "geometry"), "sphere", radius=_num(PAYLOAD_RADIUS))
    ET.SubElement(ET.SubElement(vis, "material", name="srms_payload"), "color", rgba="0.8 0.8 0.2 1")
    j = ET.SubElement(robot, "joint", name="payload_joint", type="fixed")
    ET.SubElement(j, "parent", link=LINK_NAMES[2])
    ET.SubElement(j, "child", link=LINK_NAMES[3])
    ET.SubElement(j, "origin", xyz=_xyz(arm.L3 + arm.a), rpy="0 0 0")
    if ros2_control is not None:
        _ros2_control(robot, ros2_control, names, command_interface)

    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
