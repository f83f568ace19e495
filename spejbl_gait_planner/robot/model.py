"""Pinocchio model of the 13-link biped rooted at the stance foot, as in the paper.

The stance foot (link 0) hangs on a free-flyer joint so that the Newton-Euler algorithm
returns the ground reaction wrench as the first six generalised forces (paper eq. 4). The
world frame is the stance sole frame ``r_sole`` (origin R0 at the right toe tip on the sole
plane, REP 103 axes) and gravity points along -z. Joints 1..12 follow Table 1; the joint
values are the paper's q1..q12 and the joint names are the URDF names.

Mass properties of the left leg are the sagittal mirror of the right leg's, so the model is
exactly symmetric, which the leg exchange E relies on.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.config import JOINT_KINDS, RobotConfig
from spejbl_gait_planner.robot.frames import homogeneous, invert, R_REP_FROM_PAPER, SAGITTAL_MIRROR
from spejbl_gait_planner.robot.mdh import mdh_forward_kinematics, mdh_table

#: URDF joint names in the paper's order q1..q12.
JOINT_NAMES: tuple[str, ...] = (
    "r_ankle_roll", "r_ankle_pitch", "r_knee", "r_hip_pitch", "r_hip_roll", "r_hip_yaw",
    "l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch", "l_ankle_roll")

#: Sign of each joint under the leg exchange: q'_k = s_k q_(13-k) (pitch joints flip).
EXCHANGE_SIGNS: np.ndarray = np.array([1, -1, -1, -1, 1, 1, 1, 1, -1, -1, -1, 1], float)

#: Segment carried by each link 0..12 (link k follows joint k).
LINK_SEGMENTS: tuple[str, ...] = (
    "foot", "ankle", "shin", "thigh", "hip_pitch_roll", "hip_roll_yaw", "pelvis",
    "hip_roll_yaw", "hip_pitch_roll", "thigh", "shin", "ankle", "foot")

#: Link names 0..12 (URDF link names of the bodies).
LINK_NAMES: tuple[str, ...] = (
    "r_foot", "r_ankle_link", "r_shin", "r_thigh", "r_hip_pitch_roll", "r_hip_roll_yaw",
    "pelvis", "l_hip_roll_yaw", "l_hip_pitch_roll", "l_thigh", "l_shin", "l_ankle_link",
    "l_foot")


def mdh_frame_name(link: int) -> str:
    """Name of the Pinocchio body frame of link ``link`` (the paper's MDH frame j = link)."""
    return f"mdh_frame_{link}"


#: Order of the four sole corners: toe-left, toe-right, heel-right, heel-left.
CORNER_NAMES: tuple[str, ...] = ("toe_left", "toe_right", "heel_right", "heel_left")


def leg_exchange_matrix() -> np.ndarray:
    """Build the leg exchange E of eq. (14): reverse the joint order, flip pitch joints.

    Returns:
        E (12, 12) with E @ E = I. Applied to a configuration seen from the right foot it
        gives the mirrored configuration seen from the left foot (and vice versa).
    """
    exchange = np.zeros((12, 12))
    for k in range(12):
        exchange[k, 11 - k] = EXCHANGE_SIGNS[k]
    return exchange


@dataclass
class JointLimitArrays:
    """Per-joint limits in the order q1..q12 (left leg mirrored from the right leg).

    Attributes:
        lower, upper: position limits [rad], shape (12,).
        torque: |torque| limits [N m], shape (12,).
        velocity: |velocity| limits [rad/s], shape (12,).
        armature: reflected rotor inertias [kg m^2], shape (12,).
    """

    lower: np.ndarray
    upper: np.ndarray
    torque: np.ndarray
    velocity: np.ndarray
    armature: np.ndarray


def joint_limit_arrays(config: RobotConfig) -> JointLimitArrays:
    """Expand the right-leg limits of ``config`` to all 12 joints through the mirror."""
    lower, upper, torque, velocity, armature = (np.zeros(12) for _ in range(5))
    for k, kind in enumerate(JOINT_KINDS):
        limits = config.joints[kind]
        for index, sign in ((k, 1.0), (11 - k, EXCHANGE_SIGNS[k])):
            if sign > 0:
                lower[index], upper[index] = limits.lower, limits.upper
            else:
                lower[index], upper[index] = -limits.upper, -limits.lower
            torque[index] = limits.torque_limit
            velocity[index] = limits.velocity_limit
            armature[index] = limits.armature
    return JointLimitArrays(lower, upper, torque, velocity, armature)


@dataclass
class RobotModel:
    """The biped: Pinocchio model, frame ids, sole geometry and limits.

    Attributes:
        config: the validated robot description.
        model: Pinocchio model (nq = 19, nv = 18: free-flyer stance foot + 12 joints). It
            is never modified after :func:`build_robot_model`; the model holds no
            ``pin.Data``: whoever computes with it owns one (:meth:`new_data`), so one
            model can serve several threads.
        limits: joint limits in q1..q12 order.
        exchange: leg exchange matrix E (12, 12).
        sole_corners: (4, 3) corners of a sole in its sole frame [m] (CORNER_NAMES order).
        frame_ids: Pinocchio frame id by name (r_sole, l_sole, r_ankle, l_ankle, r_knee,
            l_knee, r_hip, l_hip, pelvis, torso_com, and the sole corners
            ``<sole>_<corner>`` for corner in CORNER_NAMES).
        zero_pose_world: 4x4 pose in r_sole of every named frame and of the MDH frames
            ``mdh_frame_0`` .. ``mdh_frame_13`` at q = 0.
    """

    config: RobotConfig
    model: pin.Model
    limits: JointLimitArrays
    exchange: np.ndarray
    sole_corners: np.ndarray
    frame_ids: dict[str, int] = field(default_factory=dict)
    zero_pose_world: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def total_mass(self) -> float:
        """Mass of the model [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def weight(self) -> float:
        """Weight of the robot [N]."""
        return self.total_mass * self.config.gravity

    def pin_configuration(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (19,) for joint values q (12,): stance foot at the origin."""
        configuration = np.zeros(19)
        configuration[6] = 1.0
        configuration[7:] = q
        return configuration

    def new_data(self) -> pin.Data:
        """Create a fresh Pinocchio data object, owned by the caller."""
        return self.model.createData()


def _segment_origins_zero_pose(config: RobotConfig,
                               paper_frames: list[np.ndarray]) -> dict[str, np.ndarray]:
    """World positions (REP 103, r_sole frame) of the right-leg segment origins at q = 0."""
    def position(frame_index: int) -> np.ndarray:
        return R_REP_FROM_PAPER @ paper_frames[frame_index][:3, 3]

    hip = position(4)
    left_hip = position(7)
    return {
        "foot": np.zeros(3),
        "ankle": position(1),
        "shin": position(2),
        "thigh": position(3),
        "hip_pitch_roll": hip,
        "hip_roll_yaw": hip,
        "pelvis": 0.5 * (hip + left_hip),
    }


def build_robot_model(config: RobotConfig) -> RobotModel:
    """Build the Pinocchio model of the biped from a validated configuration."""
    paper_zero = mdh_forward_kinematics(config, np.zeros(12))
    rep_from_paper = homogeneous(R_REP_FROM_PAPER, np.zeros(3))
    world_zero = [rep_from_paper @ pose for pose in paper_zero]  # frames 0..13 in r_sole
    origins = _segment_origins_zero_pose(config, paper_zero)
    mid_y = origins["pelvis"][1]

    def mirrored_point(point: np.ndarray) -> np.ndarray:
        return np.array([point[0], 2.0 * mid_y - point[1], point[2]])

    model = pin.Model()
    model.name = config.name
    model.gravity = pin.Motion(np.array([0.0, 0.0, -config.gravity]), np.zeros(3))
    limits = joint_limit_arrays(config)

    def body_inertia(link: int) -> pin.Inertia:
        segment = config.segments[LINK_SEGMENTS[link]]
        com_world = origins[LINK_SEGMENTS[link]] + segment.com
        inertia_world = segment.inertia
        if link > 6:  # left leg: mirror image of the right leg's segment
            origin = mirrored_point(origins[LINK_SEGMENTS[link]])
            com_world = origin + SAGITTAL_MIRROR @ segment.com
            inertia_world = SAGITTAL_MIRROR @ segment.inertia @ SAGITTAL_MIRROR
        frame = world_zero[link]
        rotation = frame[:3, :3]
        com_local = rotation.T @ (com_world - frame[:3, 3])
        return pin.Inertia(segment.mass, com_local, rotation.T @ inertia_world @ rotation)

    stance_placement = pin.SE3(R_REP_FROM_PAPER.copy(), np.zeros(3))
    parent = model.addJoint(0, pin.JointModelFreeFlyer(), stance_placement, "stance_foot")
    model.appendBodyToJoint(parent, body_inertia(0), pin.SE3.Identity())
    model.addFrame(pin.Frame(mdh_frame_name(0), parent, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    rows = mdh_table(config)
    joint_ids = [parent]
    for k in range(12):
        row = rows[k]
        placement_matrix = invert(paper_zero[k]) @ paper_zero[k + 1]
        placement = pin.SE3(placement_matrix[:3, :3].copy(), placement_matrix[:3, 3].copy())
        assert row.is_joint
        joint_id = model.addJoint(
            joint_ids[-1], pin.JointModelRZ(), placement, JOINT_NAMES[k],
            max_effort=np.array([limits.torque[k]]), max_velocity=np.array([limits.velocity[k]]),
            min_config=np.array([limits.lower[k]]), max_config=np.array([limits.upper[k]]))
        model.appendBodyToJoint(joint_id, body_inertia(k + 1), pin.SE3.Identity())
        model.addFrame(pin.Frame(mdh_frame_name(k + 1), joint_id, 0, pin.SE3.Identity(),
                                 pin.FrameType.BODY))
        joint_ids.append(joint_id)
    # Rotor inertias on the joints' diagonal of the mass matrix (used by rnea, crba and
    # the impulse dynamics); the free-flyer stance foot has none.
    model.armature = np.concatenate([np.zeros(6), limits.armature])

    # Named operational frames, defined by their world pose at q = 0 (REP 103 axes).
    named_world = {
        "r_sole": np.eye(4),
        "l_sole": homogeneous(np.eye(3), world_zero[13][:3, 3]),
        "r_ankle": homogeneous(np.eye(3), world_zero[1][:3, 3]),
        "l_ankle": homogeneous(np.eye(3), world_zero[11][:3, 3]),
        "r_knee": homogeneous(np.eye(3), world_zero[3][:3, 3]),
        "l_knee": homogeneous(np.eye(3), world_zero[10][:3, 3]),
        "r_hip": homogeneous(np.eye(3), world_zero[4][:3, 3]),
        "l_hip": homogeneous(np.eye(3), world_zero[7][:3, 3]),
        "pelvis": homogeneous(np.eye(3), origins["pelvis"]),
        "torso_com": homogeneous(np.eye(3), origins["pelvis"] + config.segments["pelvis"].com),
    }
    named_link = {"r_sole": 0, "l_sole": 12, "r_ankle": 1, "l_ankle": 11, "r_knee": 3,
                  "l_knee": 9, "r_hip": 4, "l_hip": 8, "pelvis": 6, "torso_com": 6}
    frame_ids: dict[str, int] = {}
    for name, pose in named_world.items():
        link = named_link[name]
        local = invert(world_zero[link]) @ pose
        frame_ids[name] = model.addFrame(pin.Frame(
            name, joint_ids[link], 0, pin.SE3(local[:3, :3].copy(), local[:3, 3].copy()),
            pin.FrameType.OP_FRAME))
    half_width, length = 0.5 * config.foot_width, config.foot_length
    corners = np.array([[0.0, half_width, 0.0], [0.0, -half_width, 0.0],
                        [-length, -half_width, 0.0], [-length, half_width, 0.0]])
    for sole in ("r_sole", "l_sole"):  # the four corners of each sole as named frames
        sole_frame = model.frames[frame_ids[sole]]
        for corner_name, corner in zip(CORNER_NAMES, corners):
            placement = sole_frame.placement * pin.SE3(np.eye(3), corner)
            name = f"{sole}_{corner_name}"
            frame_ids[name] = model.addFrame(pin.Frame(
                name, sole_frame.parentJoint, 0, placement, pin.FrameType.OP_FRAME))
            named_world[name] = named_world[sole] @ homogeneous(np.eye(3), corner)
    zero_pose = dict(named_world)
    zero_pose.update({mdh_frame_name(k): world_zero[k] for k in range(14)})
    return RobotModel(config=config, model=model, limits=limits,
                      exchange=leg_exchange_matrix(), sole_corners=corners,
                      frame_ids=frame_ids, zero_pose_world=zero_pose)
