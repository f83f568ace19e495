"""Export the biped as a URDF rooted at the pelvis, in REP 103 axes.

The internal model (:mod:`spejbl_gait_planner.robot.model`) is the paper's open chain rooted at
the right (stance) foot. For ROS the robot is described the usual way instead: the root
link is the ``pelvis`` (frame at the middle of the two hip centres, REP 103 axes at the zero
pose, i.e. the model's ``pelvis`` frame) and two chains hang from it::

    pelvis -> l_hip_yaw -> l_hip_roll -> l_hip_pitch -> l_knee -> l_ankle_pitch
           -> l_ankle_roll -> l_foot -> (fixed) l_sole
    pelvis -> r_hip_yaw -> r_hip_roll -> r_hip_pitch -> r_knee -> r_ankle_pitch
           -> r_ankle_roll -> r_foot -> (fixed) r_sole

Joint values are the paper's q1..q12 in both chains. The left chain runs in the paper's
direction (joint k moves link k relative to link k - 1 about +z_k), the right chain runs
against it (URDF joint k moves link k - 1 relative to link k), so a right-leg URDF axis is
the negated paper axis -z_k. A ``trajectory_msgs/JointTrajectory`` can therefore carry q
unchanged, joint by joint, under the names of ``JOINT_NAMES``.

URDF link frames: the frame of a link sits on the axis of the joint that moves it (at the
origin of the paper's MDH frame of that joint) with REP 103 axes (x forward, y left, z up)
at the zero pose, so every joint origin is a pure translation and every axis is +-x, +-y or
+-z for SPEJBL. The ``r_sole`` and ``l_sole`` links are the paper's frames R0 and R13 with
REP 103 axes (the model's ``r_sole`` and ``l_sole`` frames). Link names are the model's
``LINK_NAMES`` (``r_foot``, ``r_ankle_link``, ``r_shin``, ``r_thigh``, ``r_hip_pitch_roll``,
``r_hip_roll_yaw``, ``pelvis`` and their ``l_`` mirrors). Inertials are the internal
model's body inertias moved to the URDF link frames, so both models have the same dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import tempfile
from typing import Sequence
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.frames import invert, rotation_from_z
from spejbl_gait_planner.robot.model import (JOINT_NAMES, LINK_NAMES, LINK_SEGMENTS,
                                             mdh_frame_name, RobotModel)

#: Name of the URDF root link.
ROOT_LINK = "pelvis"
#: Fixed joints that attach the sole frames to the feet: (joint, parent link, child link).
SOLE_JOINTS: tuple[tuple[str, str, str], ...] = (
    ("r_sole_joint", "r_foot", "r_sole"), ("l_sole_joint", "l_foot", "l_sole"))

#: Namespace of Drake's URDF extensions; ``drake:rotor_inertia`` carries the armature.
DRAKE_NAMESPACE = "http://drake.mit.edu"
ET.register_namespace("drake", DRAKE_NAMESPACE)

#: Sole plate thickness drawn in RViz [m] (the plate lies on top of the sole plane).
SOLE_VISUAL_THICKNESS = 0.005
#: Radius of the shin and thigh cylinders drawn in RViz [m].
LIMB_VISUAL_RADIUS = 0.012
#: Edge of the cubes drawn at the ankle and hip servo links [m].
SERVO_VISUAL_SIZE = 0.03
#: Pelvis bar drawn between the hip centres: depth (x) and height (z) [m]; its width is the
#: hip distance plus ``PELVIS_VISUAL_OVERHANG`` on each side.
PELVIS_VISUAL_DEPTH = 0.05
PELVIS_VISUAL_HEIGHT = 0.03
PELVIS_VISUAL_OVERHANG = 0.02
#: Smallest edge of the torso box drawn from the pelvis segment's inertia [m].
MIN_VISUAL_SIZE = 0.001

#: Lengths and direction components smaller than this are written as 0 [m] or [1].
_LENGTH_ZERO = 1e-12
#: Inertia entries smaller than this fraction of the largest entry are written as 0.
_INERTIA_RELATIVE_ZERO = 1e-12
#: Numbers are written with the fewest digits that keep them within this relative error
#: (1e-14 removes floating-point noise such as 0.05999999999999997 and keeps the models
#: equal far below the 1e-10 tolerance of the tests).
_RELATIVE_ROUNDING = 1e-14

_MATERIALS: dict[str, tuple[float, float, float, float]] = {
    "spejbl_body": (0.55, 0.55, 0.6, 1.0),
    "spejbl_right": (0.8, 0.3, 0.3, 1.0),
    "spejbl_left": (0.3, 0.45, 0.85, 1.0),
    "spejbl_sole": (0.15, 0.15, 0.15, 1.0),
}


@dataclass(frozen=True)
class _UrdfJoint:
    """One revolute URDF joint.

    Attributes:
        index: paper joint index k (1..12); the joint value is q_k.
        parent, child: URDF link names.
        sign: +1 when the URDF axis is the paper axis z_k (left chain), -1 when negated.
    """

    index: int
    parent: str
    child: str
    sign: float

    @property
    def name(self) -> str:
        """Joint name in the URDF: ``JOINT_NAMES[index - 1]``."""
        return JOINT_NAMES[self.index - 1]


def _urdf_joints() -> list[_UrdfJoint]:
    """List the 12 revolute joints from the pelvis down: left chain, then right chain."""
    left = [_UrdfJoint(k, LINK_NAMES[k - 1], LINK_NAMES[k], 1.0) for k in range(7, 13)]
    right = [_UrdfJoint(k, LINK_NAMES[k], LINK_NAMES[k - 1], -1.0) for k in range(6, 0, -1)]
    return left + right


def _body_of_link() -> dict[str, int]:
    """Paper link (body) index 0..12 of every URDF link that carries mass."""
    return {name: body for body, name in enumerate(LINK_NAMES)}


def link_frames_zero_pose(robot: RobotModel) -> dict[str, np.ndarray]:
    """Poses (4x4) in the r_sole frame of every URDF link frame at q = 0.

    Args:
        robot: the internal model; its ``zero_pose_world`` gives the frames.

    Returns:
        Link name -> pose [m] in r_sole (REP 103 axes). Body links sit on the axis of the
        joint that moves them (from the pelvis) with REP 103 axes; ``pelvis``, ``r_sole``
        and ``l_sole`` are the model's frames of the same names.
    """
    zero = robot.zero_pose_world
    frames = {name: zero[name].copy() for name in (ROOT_LINK, "r_sole", "l_sole")}
    for joint in _urdf_joints():
        frame = np.eye(4)
        frame[:3, 3] = zero[mdh_frame_name(joint.index)][:3, 3]
        frames[joint.child] = frame
    return frames


def _clean(values: np.ndarray, tolerance: float) -> np.ndarray:
    """Set entries with |value| < tolerance to 0 (and turn -0.0 into 0.0)."""
    values = np.array(values, dtype=float)
    values[np.abs(values) < tolerance] = 0.0
    return values + 0.0


def _short(value: float) -> str:
    """Shortest decimal text within 1e-14 (relative) of ``value``: drops rounding noise."""
    value = float(value) + 0.0
    for digits in range(1, 17):
        text = f"{value:.{digits}g}"
        if abs(float(text) - value) <= _RELATIVE_ROUNDING * abs(value):
            return text
    return repr(value)


def _format(values: Sequence[float] | np.ndarray) -> str:
    """Space-separated short decimal text of floats (see :func:`_short`)."""
    return " ".join(_short(v) for v in np.ravel(values))


def _origin_element(parent: ET.Element, transform: np.ndarray) -> ET.Element:
    """Append ``<origin xyz rpy>`` for a 4x4 transform [m, rad]."""
    return ET.SubElement(parent, "origin", {
        "xyz": _format(_clean(transform[:3, 3], _LENGTH_ZERO)),
        "rpy": _format(_clean(pin.rpy.matrixToRpy(transform[:3, :3]), _LENGTH_ZERO))})


def _inertial_element(link: ET.Element, mass: float, com: np.ndarray,
                      inertia: np.ndarray) -> None:
    """Append ``<inertial>``: mass [kg], CoM [m] and inertia about the CoM [kg m^2]."""
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", {"xyz": _format(_clean(com, _LENGTH_ZERO)),
                                       "rpy": "0 0 0"})
    ET.SubElement(inertial, "mass", {"value": _format([mass])})
    inertia = 0.5 * (inertia + inertia.T)
    inertia = _clean(inertia, _INERTIA_RELATIVE_ZERO * float(np.abs(inertia).max()))
    ET.SubElement(inertial, "inertia", {
        "ixx": _format([inertia[0, 0]]), "ixy": _format([inertia[0, 1]]),
        "ixz": _format([inertia[0, 2]]), "iyy": _format([inertia[1, 1]]),
        "iyz": _format([inertia[1, 2]]), "izz": _format([inertia[2, 2]])})


def _link_inertia(robot: RobotModel, body: int, link_frame: np.ndarray
                  ) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass properties of paper link ``body`` in a URDF link frame.

    Args:
        robot: the internal model.
        body: paper link index 0..12.
        link_frame: pose (4x4) of the URDF link frame in r_sole at q = 0.

    Returns:
        mass [kg], CoM [m] and rotational inertia about the CoM [kg m^2], both in the URDF
        link frame.
    """
    model = robot.model
    frame = model.frames[model.getFrameId(mdh_frame_name(body))]
    inertia = model.inertias[frame.parentJoint]  # expressed in the joint frame
    # Pose of the Pinocchio joint frame in r_sole at q = 0: MDH frame * placement^-1.
    joint_world = robot.zero_pose_world[mdh_frame_name(body)] @ invert(
        frame.placement.homogeneous)
    link_from_joint = invert(link_frame) @ joint_world
    rotation, translation = link_from_joint[:3, :3], link_from_joint[:3, 3]
    com = rotation @ inertia.lever + translation
    return float(inertia.mass), com, rotation @ inertia.inertia @ rotation.T


def _material(link_name: str) -> str:
    """Material of a link: one colour per leg, grey for the pelvis."""
    if link_name.startswith("l_"):
        return "spejbl_left"
    if link_name.startswith("r_"):
        return "spejbl_right"
    return "spejbl_body"


def _visual_element(link: ET.Element, transform: np.ndarray, shape: str,
                    attributes: dict[str, str], material: str) -> None:
    """Append one ``<visual>`` with its origin (4x4 in the link frame) and geometry."""
    visual = ET.SubElement(link, "visual")
    _origin_element(visual, transform)
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, shape, attributes)
    ET.SubElement(visual, "material", {"name": material})


def _collision_element(link: ET.Element, transform: np.ndarray, shape: str,
                       attributes: dict[str, str]) -> None:
    """Append one ``<collision>`` with its origin (4x4 in the link frame) and geometry."""
    collision = ET.SubElement(link, "collision")
    _origin_element(collision, transform)
    geometry = ET.SubElement(collision, "geometry")
    ET.SubElement(geometry, shape, attributes)


def _equivalent_box(mass: float, inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Uniform box with the given mass [kg] and inertia about its centre [kg m^2].

    Returns:
        rotation (3, 3) of the box axes (principal axes, a proper rotation) and its edge
        lengths (3,) [m], at least ``MIN_VISUAL_SIZE``.
    """
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    dominant = np.argmax(np.abs(axes), axis=0)
    if sorted(dominant) == [0, 1, 2]:  # keep the box close to the link axes (no 90 deg turns)
        order = np.argsort(dominant)
        moments, axes = moments[order], axes[:, order]
        axes = axes * np.sign(np.diag(axes))
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    total = moments.sum()
    squares = 6.0 / mass * (total - 2.0 * moments)  # a^2 = 6 (Iyy + Izz - Ixx) / m ...
    return axes, np.sqrt(np.maximum(squares, MIN_VISUAL_SIZE ** 2))


def _add_visuals(robot: RobotModel, link: ET.Element, name: str,
                 frames: dict[str, np.ndarray]) -> None:
    """Add RViz visuals (sole plates, shin/thigh cylinders, servo cubes, pelvis, torso).

    The sole plates are also the feet's only ``<collision>`` boxes: foot length x width,
    their lower face on the sole plane (what a simulator's ground contact needs).
    """
    body = _body_of_link()[name]
    segment = LINK_SEGMENTS[body]
    zero = robot.zero_pose_world
    link_frame = frames[name]
    to_link = invert(link_frame)
    material = _material(name)
    if segment == "foot":
        sole = zero["r_sole" if body == 0 else "l_sole"]
        plate = np.eye(4)
        plate[:3, 3] = [-0.5 * robot.config.foot_length, 0.0, 0.5 * SOLE_VISUAL_THICKNESS]
        size = {"size": _format([robot.config.foot_length, robot.config.foot_width,
                                 SOLE_VISUAL_THICKNESS])}
        _visual_element(link, to_link @ sole @ plate, "box", size, "spejbl_sole")
        _collision_element(link, to_link @ sole @ plate, "box", size)
    elif segment in ("shin", "thigh"):
        ends = [zero[mdh_frame_name(body)][:3, 3], zero[mdh_frame_name(body + 1)][:3, 3]]
        axis = ends[1] - ends[0]
        cylinder = np.eye(4)
        cylinder[:3, :3] = link_frame[:3, :3].T @ rotation_from_z(axis)
        cylinder[:3, 3] = (to_link @ np.append(0.5 * (ends[0] + ends[1]), 1.0))[:3]
        _visual_element(link, cylinder, "cylinder", {
            "radius": _format([LIMB_VISUAL_RADIUS]),
            "length": _format([float(np.linalg.norm(axis))])}, material)
    elif segment == "pelvis":
        hips = [zero[mdh_frame_name(6)][:3, 3], zero[mdh_frame_name(7)][:3, 3]]
        bar = np.eye(4)
        bar[:3, 3] = (to_link @ np.append(0.5 * (hips[0] + hips[1]), 1.0))[:3]
        width = float(np.linalg.norm(hips[1] - hips[0])) + 2.0 * PELVIS_VISUAL_OVERHANG
        _visual_element(link, bar, "box", {"size": _format(
            [PELVIS_VISUAL_DEPTH, width, PELVIS_VISUAL_HEIGHT])}, material)
        torso = robot.config.segments["pelvis"]
        rotation, size = _equivalent_box(torso.mass, torso.inertia)
        box = np.eye(4)
        box[:3, :3] = link_frame[:3, :3].T @ rotation
        box[:3, 3] = (to_link @ np.append(zero["torso_com"][:3, 3], 1.0))[:3]
        _visual_element(link, box, "box", {"size": _format(size)}, "spejbl_body")
    else:  # ankle and hip servo links
        _visual_element(link, np.eye(4), "box", {"size": _format([SERVO_VISUAL_SIZE] * 3)},
                        material)


def _add_rotor_inertias(root: ET.Element, joints: list[_UrdfJoint],
                        armature: np.ndarray) -> None:
    """Append a ``<transmission>`` per joint with a rotor inertia (armature > 0).

    URDF has no armature element; Drake's ``drake:rotor_inertia`` [kg m^2] (with gear
    ratio 1 it is the reflected inertia itself) is the established extension, and URDF
    readers that do not know it ignore transmissions.
    """
    for joint in joints:
        value = armature[joint.index - 1]
        if value <= 0.0:
            continue
        transmission = ET.SubElement(root, "transmission", {"name": f"{joint.name}_trans"})
        ET.SubElement(transmission, "type").text = "transmission_interface/SimpleTransmission"
        ET.SubElement(transmission, "joint", {"name": joint.name})
        actuator = ET.SubElement(transmission, "actuator", {"name": f"{joint.name}_motor"})
        ET.SubElement(actuator, "mechanicalReduction").text = "1"
        ET.SubElement(actuator, f"{{{DRAKE_NAMESPACE}}}rotor_inertia", {
            "value": _format([value])})
        ET.SubElement(actuator, f"{{{DRAKE_NAMESPACE}}}gear_ratio", {"value": "1"})


def robot_to_urdf(robot: RobotModel) -> str:
    """Describe the biped as URDF text (root ``pelvis``, REP 103 axes, SI units).

    Args:
        robot: the internal model built by
            :func:`~spejbl_gait_planner.robot.model.build_robot_model`.

    Returns:
        The URDF document (UTF-8 XML text). The 12 revolute joints are named
        ``JOINT_NAMES``, their values are the paper's q1..q12 [rad] and their limits
        (position [rad], effort [N m], velocity [rad/s]) are ``robot.limits``. Links carry
        the internal model's mass properties, so both models have the same kinematics and
        dynamics; joints with a rotor inertia get a ``<transmission>`` carrying it as
        ``drake:rotor_inertia``. The feet's sole boxes are the only ``<collision>`` shapes.
    """
    frames = link_frames_zero_pose(robot)
    bodies = _body_of_link()
    root = ET.Element("robot", {"name": robot.config.name})
    root.append(ET.Comment(
        " Generated by spejbl_gait_planner.robot.urdf_export from the robot description. REP 103"
        " axes, SI units; joint values are the paper's q1..q12 (right-leg axes negated). "))
    for name, rgba in _MATERIALS.items():
        material = ET.SubElement(root, "material", {"name": name})
        ET.SubElement(material, "color", {"rgba": _format(rgba)})

    joints = _urdf_joints()
    link_order = [ROOT_LINK] + [joint.child for joint in joints]
    for name in link_order:
        link = ET.SubElement(root, "link", {"name": name})
        _inertial_element(link, *_link_inertia(robot, bodies[name], frames[name]))
        _add_visuals(robot, link, name, frames)
    for _, _, sole in SOLE_JOINTS:
        ET.SubElement(root, "link", {"name": sole})

    limits = robot.limits
    zero = robot.zero_pose_world
    for joint in joints:
        element = ET.SubElement(root, "joint", {"name": joint.name, "type": "revolute"})
        ET.SubElement(element, "parent", {"link": joint.parent})
        ET.SubElement(element, "child", {"link": joint.child})
        _origin_element(element, invert(frames[joint.parent]) @ frames[joint.child])
        axis_world = joint.sign * zero[mdh_frame_name(joint.index)][:3, 2]
        axis = frames[joint.child][:3, :3].T @ axis_world
        ET.SubElement(element, "axis", {
            "xyz": _format(_clean(axis / np.linalg.norm(axis), _LENGTH_ZERO))})
        k = joint.index - 1
        ET.SubElement(element, "limit", {
            "lower": _format([limits.lower[k]]), "upper": _format([limits.upper[k]]),
            "effort": _format([limits.torque[k]]), "velocity": _format([limits.velocity[k]])})
    _add_rotor_inertias(root, joints, limits.armature)
    for name, parent, child in SOLE_JOINTS:
        element = ET.SubElement(root, "joint", {"name": name, "type": "fixed"})
        ET.SubElement(element, "parent", {"link": parent})
        ET.SubElement(element, "child", {"link": child})
        _origin_element(element, invert(frames[parent]) @ frames[child])

    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(
        root, encoding="unicode") + "\n"


def write_urdf(robot: RobotModel, path: str | os.PathLike[str]) -> Path:
    """Write :func:`robot_to_urdf` to ``path`` atomically, creating parent directories.

    The text goes to a temporary file in the target directory, which is flushed, synced
    and renamed over ``path``: readers see either the old file or the complete new one.

    Args:
        robot: the internal model.
        path: destination file.

    Returns:
        The path written.

    Raises:
        OSError: the directory cannot be created or the file cannot be written; no
            temporary file is left behind.
    """
    path = Path(path)
    text = robot_to_urdf(robot)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                                             suffix=".tmp")
    try:
        with os.fdopen(descriptor, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        raise
    return path
