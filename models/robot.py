"""The composed arm + gripper description that Drake and Pinocchio both load.

UR3 kinematics and inertias come unchanged from example-robot-data's ``ur3_robot.urdf``. To them we
add a two-finger parallel gripper of our own, mounted on ``wrist_3_link`` at the flange:

* ``gripper_base`` (the palm), frame G: +z is the approach axis (out of the flange), +y the closing
  axis (fingers slide along it);
* ``left_finger`` / ``right_finger``: PD-actuated prismatic joints; the joint value is the distance of
  the finger's inner (pad) face from the gripper's mid-plane, ``0`` closed, :data:`FINGER_OPEN_M` open;
* ``tcp``: a frame midway between the fingertips' pads, :data:`TCP_OFFSET_M` along +z from the palm.

Collision geometry (documented choice): the UR3 links carry visual geometry only. The task never
needs arm–arm or arm–table contact, and contact queries dominate step cost, so the only colliders
on the robot are the palm and the two finger pads. The arm's visual meshes are the shipped collision
STLs converted to OBJ at first use (:mod:`models.meshes`); Drake cannot read the shipped ``.dae``/``.stl``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .meshes import cache_dir, stl_as_obj

ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
FINGER_JOINTS = ("left_finger_joint", "right_finger_joint")
TCP_FRAME = "tcp"
GRIPPER_FRAME = "gripper_base"
FINGER_LINKS = ("left_finger", "right_finger")

FINGER_OPEN_M = 0.045
"""Finger joint upper limit: each pad 4.5 cm from the mid-plane (9 cm opening)."""
FINGER_LENGTH_M = 0.06
FINGER_JOINT_Z_M = 0.03
TCP_OFFSET_M = FINGER_JOINT_Z_M + FINGER_LENGTH_M - 0.01
"""The TCP is 1 cm above the fingertips, on the approach axis (8 cm from the palm)."""
FINGER_EFFORT_N = 20.0
"""Finger actuator force limit: the squeeze the gripper can apply."""

HOME_Q = (0.0, -1.9, 1.9, -1.571, -1.571, 0.0)
"""A home configuration with the gripper pointing down, above the table in front of the robot."""

R_WTCP_DOWN = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""The top-down TCP orientation R_WTcp held by ``ee_delta`` control and assumed by the heuristics' waypoints:
approach axis (+z of tcp) along world −z, closing axis (+y of tcp) along world −x."""

_VERSION = "2"
_PALM = (0.04, 0.10, 0.03)
_FINGER = (0.02, 0.01, FINGER_LENGTH_M)


def _ur3_file() -> Path:
    """example-robot-data's UR3 URDF (under ``cmeel.prefix/share`` of site-packages)."""
    import site
    import sysconfig

    roots = [sysconfig.get_paths()["purelib"], *site.getsitepackages()]
    rel = "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur3_robot.urdf"
    for c in (Path(r) / rel for r in roots):
        if c.exists():
            return c
    raise FileNotFoundError("example-robot-data's ur3_robot.urdf not found; install example-robot-data==6.0.0")


def _sub(parent: ET.Element, tag: str, **attrib: str) -> ET.Element:
    return ET.SubElement(parent, tag, {k.replace("__", ":"): v for k, v in attrib.items()})


def _box_link(robot: ET.Element, name: str, mass: float, size: tuple, xyz: tuple, rgba: str, mu: float | None) -> None:
    link = _sub(robot, "link", name=name)
    inertial = _sub(link, "inertial")
    _sub(inertial, "origin", xyz=" ".join(map(str, xyz)), rpy="0 0 0")
    _sub(inertial, "mass", value=str(mass))
    sx, sy, sz = size
    i = [mass / 12 * (b * b + c * c) for b, c in ((sy, sz), (sx, sz), (sx, sy))]
    _sub(inertial, "inertia", ixx=f"{i[0]:.9g}", iyy=f"{i[1]:.9g}", izz=f"{i[2]:.9g}", ixy="0", ixz="0", iyz="0")
    for kind in ("visual", "collision"):
        el = _sub(link, kind)
        _sub(el, "origin", xyz=" ".join(map(str, xyz)), rpy="0 0 0")
        _sub(_sub(el, "geometry"), "box", size=" ".join(map(str, size)))
        if kind == "visual":
            _sub(_sub(el, "material", name=f"{name}_color"), "color", rgba=rgba)
        elif mu is not None:
            props = _sub(el, "drake:proximity_properties")
            _sub(props, "drake:rigid_hydroelastic")
            _sub(props, "drake:mu_dynamic", value=str(mu))
            _sub(props, "drake:mu_static", value=str(mu))


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, xyz: tuple, rpy=(0, 0, 0), axis=None):
    joint = _sub(robot, "joint", name=name, type=kind)
    _sub(joint, "parent", link=parent)
    _sub(joint, "child", link=child)
    _sub(joint, "origin", xyz=" ".join(map(str, xyz)), rpy=" ".join(f"{a:.12g}" for a in rpy))
    if axis is not None:
        _sub(joint, "axis", xyz=" ".join(map(str, axis)))
    return joint


def _transmission(robot: ET.Element, joint: str) -> None:
    tr = _sub(robot, "transmission", name=f"{joint}_trans")
    _sub(tr, "type").text = "transmission_interface/SimpleTransmission"
    _sub(_sub(tr, "joint", name=joint), "hardwareInterface").text = "hardware_interface/EffortJointInterface"
    _sub(_sub(tr, "actuator", name=f"{joint}_motor"), "mechanicalReduction").text = "1"


def compose_urdf() -> str:
    """The composed UR3 + gripper URDF as a string (mesh paths point into the cache)."""
    src = _ur3_file()
    robot = ET.parse(src).getroot()
    robot.set("name", "ur3_gripper")
    robot.set("xmlns:drake", "http://drake.mit.edu")
    for el in list(robot):
        if el.tag in ("gazebo", "transmission"):
            robot.remove(el)
    for link in robot.findall("link"):
        for col in link.findall("collision"):
            link.remove(col)
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            stl = src.parents[1] / "meshes" / "ur3" / "collision" / (Path(mesh.get("filename")).stem + ".stl")
            mesh.set("filename", str(stl_as_obj(stl, f"ur3_v{_VERSION}")))
            if vis.find("material") is None:
                _sub(_sub(vis, "material", name="ur_grey"), "color", rgba="0.7 0.7 0.72 1")
    _box_link(robot, GRIPPER_FRAME, 0.3, _PALM, (0, 0, _PALM[2] / 2), "0.2 0.2 0.2 1", mu=1.0)
    _joint(robot, "gripper_mount", "fixed", "wrist_3_link", GRIPPER_FRAME, (0, 0.0819, 0), (-math.pi / 2, 0, 0))
    for link, joint, sign in ((FINGER_LINKS[0], FINGER_JOINTS[0], 1), (FINGER_LINKS[1], FINGER_JOINTS[1], -1)):
        centre = (0, sign * _FINGER[1] / 2, _FINGER[2] / 2)
        _box_link(robot, link, 0.05, _FINGER, centre, "0.85 0.45 0.1 1", mu=1.0)
        j = _joint(robot, joint, "prismatic", GRIPPER_FRAME, link, (0, 0, FINGER_JOINT_Z_M), axis=(0, sign, 0))
        _sub(j, "limit", lower="0", upper=str(FINGER_OPEN_M), effort=str(FINGER_EFFORT_N), velocity="0.5")
        _sub(j, "dynamics", damping="0", friction="0")
    tcp = _sub(robot, "link", name=TCP_FRAME)
    _joint(robot, "tcp_fixed", "fixed", GRIPPER_FRAME, TCP_FRAME, (0, 0, TCP_OFFSET_M))
    del tcp
    for joint in ARM_JOINTS + FINGER_JOINTS:
        _transmission(robot, joint)
    ET.indent(robot)
    return ET.tostring(robot, encoding="unicode")


def robot_urdf_path() -> Path:
    """Path of the composed URDF in the cache, written on first use."""
    out = cache_dir() / f"ur3_gripper_v{_VERSION}.urdf"
    text = compose_urdf()
    if not out.exists() or out.read_text() != text:
        tmp = out.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(out)
    return out
