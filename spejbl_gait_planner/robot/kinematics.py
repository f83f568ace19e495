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
import math
import weakref

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.errors import InverseKinematicsError
from spejbl_gait_planner.robot.frames import (homogeneous, invert, mirror_transform,
                                              R_REP_FROM_PAPER)
from spejbl_gait_planner.robot.model import EXCHANGE_SIGNS, RobotModel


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
        """Pose of the left sole in the right sole frame (on the ground): R_z(yaw), (x, y, 0)."""
        c, s = math.cos(self.swing_foot_yaw), math.sin(self.swing_foot_yaw)
        return np.array([[c, -s, 0.0, self.swing_foot_x], [s, c, 0.0, self.swing_foot_y],
                         [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])

    def pelvis_pose(self) -> np.ndarray:
        """Pose of the pelvis frame (middle of the hips) in the right sole frame: R_y(pitch)."""
        c, s = math.cos(self.pelvis_pitch), math.sin(self.pelvis_pitch)
        return np.array([[c, 0.0, s, self.pelvis_x], [0.0, 1.0, 0.0, self.pelvis_y],
                         [-s, 0.0, c, self.pelvis_z], [0.0, 0.0, 0.0, 1.0]])


def frame_placements(robot: RobotModel, q: np.ndarray, names: list[str],
                     data: pin.Data | None = None) -> dict[str, np.ndarray]:
    """World poses (4x4, r_sole frame) of the named frames for joint values q (12,)."""
    data = data if data is not None else robot.new_data()
    pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(q))
    return {name: data.oMf[robot.model.getFrameId(name)].homogeneous.copy() for name in names}


def _right_leg_angles(robot: RobotModel, pelvis_in_sole: np.ndarray,
                      clamp: bool = False) -> list[float]:
    """Analytic IK of the right leg: q1..q6 [rad] placing the pelvis at the given pose.

    Scalar arithmetic in ``math`` (a candidate of the optimiser solves both legs, so this is
    on the hot path); R_03 = R_z(q1) R_x(pi/2) R_z(q2 + q3) is written out by its columns.
    The closed form is exact for a leg without lateral knee offset (l4 = 0); with l4 != 0 it
    is the starting point of :func:`_refine_whole_body`.

    Args:
        pelvis_in_sole: pose of the pelvis frame in the right sole frame (4x4).
        clamp: for an out-of-reach hip, return the nearest stretched (or folded) leg instead
            of raising (the optimiser's line search may probe such poses; the hip-ankle
            distance constraint keeps solutions reachable).

    Raises:
        InverseKinematicsError: when the hip is out of the leg's reach.
    """
    config = robot.config
    constants = leg_constants(robot)
    # pose of link 6 in frame 0 (paper axes, same origin as r_sole)
    (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z), _ = (
        constants.paper_from_rep @ pelvis_in_sole @ constants.link6_from_pelvis).tolist()
    ankle_x, ankle_y, ankle_z = constants.ankle_values
    hip_x, hip_y, w = x - ankle_x, y - ankle_y, z - ankle_z
    q1 = math.atan2(hip_y, hip_x)
    c1, s1 = math.cos(q1), math.sin(q1)
    u = c1 * hip_x + s1 * hip_y
    reach_sq = u * u + w * w
    d3, d4 = config.d3, config.d4
    cos_knee = (reach_sq - d3 ** 2 - d4 ** 2) / (2.0 * d3 * d4)
    if clamp:
        cos_knee = min(1.0, max(-1.0, cos_knee))
    if not -1.0 <= cos_knee <= 1.0:
        raise InverseKinematicsError(
            f"hip out of reach: ankle-hip distance {math.sqrt(reach_sq):.4f} m outside "
            f"[{abs(d3 - d4):.4f}, {d3 + d4:.4f}] m")
    q3 = -math.acos(cos_knee)  # knee bent forward (human-like)
    s3, c3 = math.sin(q3), math.cos(q3)
    q2 = math.atan2(w, u) - math.atan2(d4 * s3, d3 + d4 * c3)
    c23, s23 = math.cos(q2 + q3), math.sin(q2 + q3)
    # columns of R_03 and m = R_03^T R (only the entries the wrist angles need)
    a0, a1, a2 = c1 * c23, s1 * c23, s23
    b0, b1, b2 = -c1 * s23, -s1 * s23, c23
    m02 = a0 * r02 + a1 * r12 + a2 * r22
    m12 = b0 * r02 + b1 * r12 + b2 * r22
    m20, m21, m22 = s1 * r00 - c1 * r10, s1 * r01 - c1 * r11, s1 * r02 - c1 * r12
    q4 = math.atan2(m12, m02)
    q5 = math.atan2(-math.hypot(m02, m12), -m22) + math.pi / 2
    q6 = math.atan2(-m21, m20)
    return [q1, q2, q3, q4, q5, q6]


@dataclass(frozen=True)
class LegConstants:
    """Constant transforms and points of the leg IK and of eq. (19), once per robot model."""

    link6_from_pelvis: np.ndarray
    paper_from_rep: np.ndarray
    ankle_values: tuple[float, float, float]
    #: ((right hip, left hip) in the pelvis frame, (right, left) ankle in its sole frame) [m]
    leg_points: tuple[tuple[tuple[float, float, float], ...], ...]


_LEG_CONSTANTS: dict[int, tuple[weakref.ref, LegConstants]] = {}


def leg_constants(robot: RobotModel) -> LegConstants:
    """Return the cached :class:`LegConstants` of ``robot`` (built on first use)."""
    key = id(robot)
    entry = _LEG_CONSTANTS.get(key)
    if entry is not None and entry[0]() is robot:
        return entry[1]
    zero, config = robot.zero_pose_world, robot.config
    pelvis_in_link6 = invert(zero["mdh_frame_6"]) @ zero["pelvis"]
    hips_in_pelvis = tuple(invert(zero["pelvis"]) @ zero[name] for name in ("r_hip", "l_hip"))
    ankles_in_sole = (zero["r_ankle"], invert(zero["l_sole"]) @ zero["l_ankle"])
    constants = LegConstants(
        link6_from_pelvis=invert(pelvis_in_link6),
        paper_from_rep=homogeneous(R_REP_FROM_PAPER.T, np.zeros(3)),
        ankle_values=(float(config.d1), 0.0, float(config.l1)),
        leg_points=tuple(tuple(tuple(map(float, transform[:3, 3])) for transform in pair)
                         for pair in (hips_in_pelvis, ankles_in_sole)))
    _LEG_CONSTANTS[key] = (weakref.ref(robot, lambda _, key=key: _LEG_CONSTANTS.pop(key, None)),
                           constants)
    return constants


def whole_body_configuration(robot: RobotModel, pelvis: np.ndarray, left_sole: np.ndarray,
                             check: bool = True, clamp: bool = False,
                             data: pin.Data | None = None) -> np.ndarray:
    """Joint values q (12,) [rad] placing the pelvis and the left sole at the given poses.

    The right sole is the world frame. The right leg is solved directly; the left leg is
    solved as the mirror image of a right leg (pelvis seen from the left sole, reflected
    about the sagittal plane), then mapped back with the leg-exchange signs.

    Args:
        pelvis: 4x4 pose of the pelvis frame in r_sole.
        left_sole: 4x4 pose of the left sole frame in r_sole (on the ground or in the air).
        check: verify the solution by forward kinematics.
        clamp: return a stretched leg instead of raising when a hip is out of reach.
        data: Pinocchio scratch data owned by the caller (default: a new one).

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
    if robot.config.l4 != 0.0:
        q = _refine_whole_body(robot, q, pelvis, left_sole, clamp, data)
    q = (q + np.pi) % (2.0 * np.pi) - np.pi
    if check:
        placements = frame_placements(robot, q, ["pelvis", "l_sole"], data)
        error = max(np.abs(placements["pelvis"] - pelvis).max(),
                    np.abs(placements["l_sole"] - left_sole).max())
        if error > 1e-9:
            raise InverseKinematicsError(f"IK residual {error:.3e} m")
    return q


#: Newton iterations of the IK refinement for a lateral knee offset, and its tolerance
#: (largest entry of the pose errors, [m] and [rad]).
REFINE_ITERATIONS, REFINE_TOLERANCE = 30, 1e-13


def _refine_whole_body(robot: RobotModel, q: np.ndarray, pelvis: np.ndarray,
                       left_sole: np.ndarray, clamp: bool,
                       data: pin.Data | None = None) -> np.ndarray:
    """Newton's method on both legs from the closed form (for l4 != 0).

    The errors are the LOCAL 6-D logs of the pelvis and left-sole poses against their
    targets; a step solves J dq = e with the two frames' LOCAL Jacobians (12 x 12), damped
    so that a stretched leg (singular J) still moves towards its target.

    Raises:
        InverseKinematicsError: when it does not converge and ``clamp`` is False (with
            ``clamp`` the last iterate is returned, as for an out-of-reach leg).
    """
    model, data = robot.model, data if data is not None else robot.new_data()
    targets = ((robot.frame_ids["pelvis"], pin.SE3(pelvis)),
               (robot.frame_ids["l_sole"], pin.SE3(left_sole)))
    error = np.empty(12)
    jacobian = np.empty((12, 12))
    worst = math.inf
    for _ in range(REFINE_ITERATIONS):
        pin.computeJointJacobians(model, data, robot.pin_configuration(q))
        for row, (frame, target) in zip((0, 6), targets):
            placement = pin.updateFramePlacement(model, data, frame)
            error[row:row + 6] = pin.log6(placement.actInv(target)).vector
            jacobian[row:row + 6] = pin.getFrameJacobian(model, data, frame, pin.LOCAL)[:, 6:]
        worst = float(np.abs(error).max())
        if worst <= REFINE_TOLERANCE:
            return q
        normal = jacobian @ jacobian.T + 1e-12 * np.eye(12)
        q = q + jacobian.T @ np.linalg.solve(normal, error)
    if clamp:
        return q
    raise InverseKinematicsError(
        f"the IK refinement for the lateral knee offset l4 = {robot.config.l4!r} m did not "
        f"converge in {REFINE_ITERATIONS} iterations (pose error {worst:.3e})")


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


def hip_ankle_vectors(robot: RobotModel, pose: DoubleSupportPose
                      ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Hip centre minus ankle centre [m] (r_sole axes) of the right and the left leg.

    Computed from the pose itself (not from the IK), so it is defined and smooth even where
    the pose is out of reach: hip = p + R_y(pitch) h (pelvis frame), right ankle fixed in
    r_sole, left ankle = (x, y, 0) + R_z(yaw) a (left sole frame).
    """
    (right_hip, left_hip), (right_ankle, left_ankle) = leg_constants(robot).leg_points
    c, s = math.cos(pose.pelvis_pitch), math.sin(pose.pelvis_pitch)
    cz, sz = math.cos(pose.swing_foot_yaw), math.sin(pose.swing_foot_yaw)
    l_ankle = (pose.swing_foot_x + cz * left_ankle[0] - sz * left_ankle[1],
               pose.swing_foot_y + sz * left_ankle[0] + cz * left_ankle[1], left_ankle[2])

    def vector(offset: tuple[float, float, float], ankle: tuple[float, float, float]
               ) -> tuple[float, float, float]:
        return (pose.pelvis_x + c * offset[0] + s * offset[2] - ankle[0],
                pose.pelvis_y + offset[1] - ankle[1],
                pose.pelvis_z - s * offset[0] + c * offset[2] - ankle[2])

    return vector(right_hip, right_ankle), vector(left_hip, l_ankle)
