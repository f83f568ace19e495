"""Forward kinematics of named frames and leg inverse kinematics in double support.

All poses are 4x4 transforms in the stance sole frame ``r_sole`` (REP 103 axes). The double
support configuration is defined by seven numbers (paper section 4.2), named here in REP 103
terms; the paper's names are given in brackets (paper axes: x up, y right, z forward):

==================  ============================================  ==============
name                meaning                                       paper
==================  ============================================  ==============
swing_foot_x        left sole origin, forward of the right toe     z_lf
swing_foot_y        left sole origin, to the left                  -y_lf
swing_foot_yaw      yaw of the left sole relative to the right     phi_lf
pelvis_x            middle of the hips, forward                    z_h
pelvis_y            middle of the hips, to the left                -y_h
pelvis_z            middle of the hips, height above the ground    x_h
pelvis_pitch        pitch of the pelvis (+ = leaning forward)      theta_h
==================  ============================================  ==============

The pelvis roll and yaw are fixed to zero, as in the paper.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass
import weakref

import numpy as np
import pinocchio as pin

from .errors import InverseKinematicsError
from .frames import homogeneous, invert, mirror_transform, R_REP_FROM_PAPER, rot_y, rot_z
from .model import EXCHANGE_SIGNS, RobotModel


@dataclass(frozen=True)
class DoubleSupportPose:
    """Seven numbers that fix a double-support configuration (see module docstring).

    Lengths in metres, angles in radians, in the right sole frame (REP 103).
    """

    swing_foot_x: float
    swing_foot_y: float
    swing_foot_yaw: float
    pelvis_x: float
    pelvis_y: float
    pelvis_z: float
    pelvis_pitch: float

    def as_array(self) -> np.ndarray:
        """Return the seven values as an array in declaration order."""
        return np.array(astuple(self), dtype=float)

    @classmethod
    def from_array(cls, values: np.ndarray) -> "DoubleSupportPose":
        """Build from seven values in declaration order."""
        values = np.asarray(values, dtype=float)
        if values.shape != (7,):
            raise ValueError(f"expected 7 pose values, got {values.shape=}")
        return cls(*map(float, values))

    def swing_foot_pose(self) -> np.ndarray:
        """Pose of the left sole in the right sole frame (on the ground)."""
        return homogeneous(rot_z(self.swing_foot_yaw),
                           np.array([self.swing_foot_x, self.swing_foot_y, 0.0]))

    def pelvis_pose(self) -> np.ndarray:
        """Pose of the pelvis frame (middle of the hips) in the right sole frame."""
        return homogeneous(rot_y(self.pelvis_pitch),
                           np.array([self.pelvis_x, self.pelvis_y, self.pelvis_z]))


def frame_placements(robot: RobotModel, q: np.ndarray, names: list[str],
                     data: pin.Data | None = None) -> dict[str, np.ndarray]:
    """World poses (4x4, r_sole frame) of the named frames for joint values q (12,)."""
    data = data if data is not None else robot.new_data()
    pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(q))
    return {name: data.oMf[robot.model.getFrameId(name)].homogeneous.copy() for name in names}


def _right_leg_angles(robot: RobotModel, pelvis_in_sole: np.ndarray,
                      clamp: bool = False) -> np.ndarray:
    """Analytic IK of the right leg: q1..q6 [rad] placing the pelvis at the given pose.

    Args:
        pelvis_in_sole: pose of the pelvis frame in the right sole frame (4x4).
        clamp: for an out-of-reach hip, return the nearest stretched (or folded) leg instead
            of raising (the optimiser's line search may probe such poses; the hip-ankle
            distance constraint keeps solutions reachable).

    Raises:
        InverseKinematicsError: when the hip is out of the leg's reach, or the robot has a
            lateral knee offset l4 != 0 (the closed-form solution assumes l4 = 0).
    """
    config = robot.config
    if config.l4 != 0.0:
        raise InverseKinematicsError(
            f"the analytic leg IK assumes l4 = 0, got geometry.l4 = {config.l4!r}")
    constants = _leg_constants(robot)
    link6_in_sole = pelvis_in_sole @ constants.link6_from_pelvis
    # frame 0 has paper axes, same origin
    link6_in_frame0 = constants.paper_from_rep @ link6_in_sole
    hip = link6_in_frame0[:3, 3]
    ankle_to_hip = hip - constants.ankle
    q1 = np.arctan2(ankle_to_hip[1], ankle_to_hip[0])
    c1, s1 = np.cos(q1), np.sin(q1)
    u = c1 * ankle_to_hip[0] + s1 * ankle_to_hip[1]
    w = ankle_to_hip[2]
    reach_sq = u * u + w * w
    cos_knee = (reach_sq - config.d3 ** 2 - config.d4 ** 2) / (2.0 * config.d3 * config.d4)
    if clamp:
        cos_knee = min(1.0, max(-1.0, cos_knee))
    if not -1.0 <= cos_knee <= 1.0:
        raise InverseKinematicsError(
            f"hip out of reach: ankle-hip distance {np.sqrt(reach_sq):.4f} m outside "
            f"[{abs(config.d3 - config.d4):.4f}, {config.d3 + config.d4:.4f}] m")
    q3 = -np.arccos(cos_knee)  # knee bent forward (human-like)
    s3, c3 = np.sin(q3), np.cos(q3)
    q2 = np.arctan2(w, u) - np.arctan2(config.d4 * s3, config.d3 + config.d4 * c3)
    rotation_03 = (rot_z(q1) @ constants.rot_x_half_pi @ rot_z(q2) @ rot_z(q3))
    m = rotation_03.T @ link6_in_frame0[:3, :3]
    q4 = np.arctan2(m[1, 2], m[0, 2])
    q5 = np.arctan2(-np.hypot(m[0, 2], m[1, 2]), -m[2, 2]) + np.pi / 2
    q6 = np.arctan2(-m[2, 1], m[2, 0])
    return np.array([q1, q2, q3, q4, q5, q6])


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@dataclass(frozen=True)
class _LegConstants:
    """Constant transforms of the leg IK and of eq. (19), computed once per robot model.

    They are the very products the functions used to recompute on every call, so caching
    them leaves every result bit-for-bit unchanged.
    """

    link6_from_pelvis: np.ndarray
    paper_from_rep: np.ndarray
    ankle: np.ndarray
    rot_x_half_pi: np.ndarray
    hips_in_pelvis: tuple[np.ndarray, np.ndarray]
    ankles_in_sole: tuple[np.ndarray, np.ndarray]


_LEG_CONSTANTS: dict[int, tuple[weakref.ref, _LegConstants]] = {}


def _leg_constants(robot: RobotModel) -> _LegConstants:
    """Return the cached :class:`_LegConstants` of ``robot`` (built on first use)."""
    key = id(robot)
    entry = _LEG_CONSTANTS.get(key)
    if entry is not None and entry[0]() is robot:
        return entry[1]
    zero, config = robot.zero_pose_world, robot.config
    pelvis_in_link6 = invert(zero["mdh_frame_6"]) @ zero["pelvis"]
    constants = _LegConstants(
        link6_from_pelvis=invert(pelvis_in_link6),
        paper_from_rep=homogeneous(R_REP_FROM_PAPER.T, np.zeros(3)),
        ankle=np.array([config.d1, 0.0, config.l1]), rot_x_half_pi=_rot_x(np.pi / 2),
        hips_in_pelvis=tuple(invert(zero["pelvis"]) @ zero[name]
                             for name in ("r_hip", "l_hip")),
        ankles_in_sole=(zero["r_ankle"], invert(zero["l_sole"]) @ zero["l_ankle"]))
    _LEG_CONSTANTS[key] = (weakref.ref(robot, lambda _, key=key: _LEG_CONSTANTS.pop(key, None)),
                           constants)
    return constants


def whole_body_configuration(robot: RobotModel, pelvis: np.ndarray, left_sole: np.ndarray,
                             check: bool = True, clamp: bool = False) -> np.ndarray:
    """Joint values q (12,) [rad] placing the pelvis and the left sole at the given poses.

    The right sole is the world frame. The right leg is solved directly; the left leg is
    solved as the mirror image of a right leg (pelvis seen from the left sole, reflected
    about the sagittal plane), then mapped back with the leg-exchange signs.

    Args:
        pelvis: 4x4 pose of the pelvis frame in r_sole.
        left_sole: 4x4 pose of the left sole frame in r_sole (on the ground or in the air).
        check: verify the solution by forward kinematics.
        clamp: return a stretched leg instead of raising when a hip is out of reach.

    Raises:
        InverseKinematicsError: when either leg cannot reach, or (with ``check``) the
            forward kinematics of the solution misses the target by more than 1e-9.
    """
    q = np.zeros(12)
    try:
        q[:6] = _right_leg_angles(robot, pelvis, clamp)
    except InverseKinematicsError as error:
        raise InverseKinematicsError(f"right (stance) leg: {error}") from None
    try:
        mirrored = _right_leg_angles(robot, mirror_transform(invert(left_sole) @ pelvis),
                                     clamp)
    except InverseKinematicsError as error:
        raise InverseKinematicsError(f"left (swing) leg: {error}") from None
    q[6:] = (EXCHANGE_SIGNS[:6] * mirrored)[::-1]
    q = (q + np.pi) % (2.0 * np.pi) - np.pi
    if check:
        placements = frame_placements(robot, q, ["pelvis", "l_sole"])
        error = max(np.abs(placements["pelvis"] - pelvis).max(),
                    np.abs(placements["l_sole"] - left_sole).max())
        if error > 1e-9:
            raise InverseKinematicsError(f"IK residual {error:.3e} m")
    return q


def double_support_configuration(robot: RobotModel, pose: DoubleSupportPose,
                                 check: bool = True, clamp: bool = False) -> np.ndarray:
    """Joint values q (12,) [rad] of the double-support configuration ``pose``.

    Raises:
        InverseKinematicsError: when a leg cannot reach; the message holds the pose.
    """
    try:
        return whole_body_configuration(robot, pose.pelvis_pose(), pose.swing_foot_pose(),
                                        check, clamp)
    except InverseKinematicsError as error:
        raise InverseKinematicsError(f"{error}; pose {pose}") from None


def hip_ankle_distances(robot: RobotModel, pose: DoubleSupportPose) -> np.ndarray:
    """Target distances [m] hip centre to ankle centre of the right and left leg (eq. 19).

    Computed from the pose itself (not from the IK), so it is defined and smooth even where
    the pose is out of reach.
    """
    constants = _leg_constants(robot)
    pelvis = pose.pelvis_pose()
    left_sole = pose.swing_foot_pose()
    hips_in_pelvis = constants.hips_in_pelvis
    ankles_in_sole = constants.ankles_in_sole
    right = (pelvis @ hips_in_pelvis[0])[:3, 3] - ankles_in_sole[0][:3, 3]
    left = (pelvis @ hips_in_pelvis[1])[:3, 3] - (left_sole @ ankles_in_sole[1])[:3, 3]
    return np.array([np.linalg.norm(right), np.linalg.norm(left)])


def step_transform(robot: RobotModel, q_final: np.ndarray) -> np.ndarray:
    """Pose (4x4) of the new stance (left) sole in the old stance sole frame at q_final."""
    return frame_placements(robot, q_final, ["l_sole"])["l_sole"]
