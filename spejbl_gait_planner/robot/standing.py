"""The standing posture: both soles flat on the ground, side by side, statically stable.

Choice (issue 21): the robot stands with its two soles **side by side**, toes on one line
(``swing_foot_x = 0``, ``swing_foot_yaw = 0``), at the **cyclic gait's lateral offset**
(the left sole origin at ``y = swing_foot_y`` of the cycle's double-support pose, so the
feet are as far apart as they are while walking), with the pelvis at the cycle's height and
pitch, centred between the feet (``pelvis_y = offset / 2``) and moved fore-aft until the
centre of mass projects onto the middle of the soles' length (``x = -foot_length / 2``).
Such a pose is its own mirror image, so it is invariant under the leg exchange E (q = E q),
and the CoM projects onto the centre of the support polygon, where its distance to the
polygon's edge (the CoM margin) is largest for this foot placement. Both legs come from the
double-support IK (:func:`kinematics.double_support_configuration`); no joint angle is typed.

Frames: everything is in the right sole frame ``r_sole`` (REP 103 axes, origin at the right
toe tip on the ground), as in the single-support model; lengths in metres, angles in
radians. The support polygon is the convex hull of the eight sole corners on z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull

from spejbl_gait_planner.errors import GaitPlannerError, InverseKinematicsError, show_value
from spejbl_gait_planner.options import ConstraintOptions
from spejbl_gait_planner.robot.kinematics import (DoubleSupportPose,
                                                  double_support_configuration,
                                                  frame_placements)
from spejbl_gait_planner.robot.model import CORNER_NAMES, JOINT_NAMES, RobotModel

#: Name of the phase in error messages and walk files.
PHASE = "standing"
#: Convergence of the fore-aft CoM placement [m] and its iteration budget.
COM_TOLERANCE, COM_ITERATIONS = 1e-12, 50


class StandingPoseError(GaitPlannerError, ValueError):
    """No standing pose satisfies a constraint; names the constraint and the value.

    Attributes:
        constraint: the violated constraint (e.g. ``leg reach``, ``CoM margin``).
        value: the offending value.
    """

    def __init__(self, constraint: str, value: Any, reason: str) -> None:
        self.constraint = constraint
        self.value = value
        super().__init__(f"{PHASE} pose: {constraint}: {reason} (got {show_value(value)})")


@dataclass(frozen=True)
class StandingPose:
    """A statically stable standing configuration (right sole frame, REP 103).

    Attributes:
        pose: the double-support pose (seven numbers) it was built from.
        q: joint values (12,) [rad], URDF joint order.
        com: centre of mass (3,) [m].
        support_polygon: (k, 2) vertices [m] of the convex hull of both soles' corners on the
            ground, counter-clockwise.
        com_margin: distance [m] of the CoM ground projection to the nearest polygon edge
            (> 0: inside).
    """

    pose: DoubleSupportPose
    q: np.ndarray
    com: np.ndarray
    support_polygon: np.ndarray
    com_margin: float

    @property
    def left_sole(self) -> np.ndarray:
        """Pose (4x4) of the left sole in the right sole frame."""
        return self.pose.swing_foot_pose()


def polygon_margin(vertices: np.ndarray, point: np.ndarray) -> float:
    """Signed distance [m] of ``point`` (2,) to the edges of a convex polygon (> 0 inside).

    Args:
        vertices: (k, 2) vertices in counter-clockwise order, k >= 3.
        point: (2,) the point.
    """
    vertices = np.asarray(vertices, dtype=float)
    edges = np.roll(vertices, -1, axis=0) - vertices
    lengths = np.linalg.norm(edges, axis=1)
    inward = np.column_stack([-edges[:, 1], edges[:, 0]]) / lengths[:, None]
    return float(np.min(np.einsum("ij,ij->i", np.asarray(point) - vertices, inward)))


def support_polygon(robot: RobotModel, q: np.ndarray, data: pin.Data | None = None
                    ) -> np.ndarray:
    """Convex hull (k, 2) [m], counter-clockwise, of the eight sole corners for joints ``q``."""
    names = [f"{sole}_{corner}" for sole in ("r_sole", "l_sole") for corner in CORNER_NAMES]
    placements = frame_placements(robot, q, names, data)
    corners = np.array([placements[name][:2, 3] for name in names])
    hull = ConvexHull(corners)
    return corners[hull.vertices]  # scipy lists 2-D hull vertices counter-clockwise


def center_of_mass(robot: RobotModel, q: np.ndarray, data: pin.Data | None = None
                   ) -> np.ndarray:
    """Centre of mass (3,) [m] in r_sole for joint values ``q`` (12,)."""
    data = data if data is not None else robot.new_data()
    return np.array(pin.centerOfMass(robot.model, data, robot.pin_configuration(q)))


def _configuration(robot: RobotModel, pose: DoubleSupportPose) -> np.ndarray:
    try:
        return double_support_configuration(robot, pose)
    except InverseKinematicsError as error:
        raise StandingPoseError("leg reach", pose, str(error)) from None


def standing_pose(robot: RobotModel, lateral_offset: float, pelvis_height: float,
                  pelvis_pitch: float, min_com_margin: float = 0.0) -> StandingPose:
    """Solve the side-by-side standing pose (module docstring) by IK.

    Args:
        robot: the biped.
        lateral_offset: y of the left sole origin in r_sole [m] (> foot width).
        pelvis_height: height of the middle of the hips above the ground [m].
        pelvis_pitch: pitch of the pelvis [rad] (+ = leaning forward).
        min_com_margin: smallest accepted CoM margin [m].

    Raises:
        StandingPoseError: soles overlapping, a leg out of reach, a joint outside its range,
            or a CoM margin below ``min_com_margin``; the message names which.
    """
    width, length = robot.config.foot_width, robot.config.foot_length
    for name, value in (("lateral offset", lateral_offset), ("pelvis height", pelvis_height),
                        ("pelvis pitch", pelvis_pitch), ("CoM margin", min_com_margin)):
        if not math.isfinite(value):
            raise StandingPoseError(name, value, "must be a finite number")
    if lateral_offset <= width:
        raise StandingPoseError("sole overlap", lateral_offset,
                                f"the lateral offset must exceed the foot width {width:g} m")
    data = robot.new_data()
    target_x = -0.5 * length

    def pose_at(pelvis_x: float) -> DoubleSupportPose:
        return DoubleSupportPose(0.0, float(lateral_offset), 0.0, pelvis_x,
                                 0.5 * float(lateral_offset), float(pelvis_height),
                                 float(pelvis_pitch))

    def com_error(pelvis_x: float) -> float:
        q = _configuration(robot, pose_at(pelvis_x))
        return float(center_of_mass(robot, q, data)[0] - target_x)

    # secant iterations on the pelvis x (the CoM moves with the pelvis at a slope < 1)
    x0 = float(robot.zero_pose_world["r_ankle"][0, 3])
    e0 = com_error(x0)
    x1 = x0 - e0
    e1 = com_error(x1)
    for _ in range(COM_ITERATIONS):
        if abs(e1) <= COM_TOLERANCE or e1 == e0:
            break
        x0, x1, e0 = x1, x1 - e1 * (x1 - x0) / (e1 - e0), e1
        e1 = com_error(x1)
    if abs(e1) > 1e-9:
        raise StandingPoseError("CoM placement", e1,
                                "the CoM could not be brought over the middle of the soles")
    pose = pose_at(x1)
    q = _configuration(robot, pose)
    lower, upper = robot.limits.lower, robot.limits.upper
    for k in np.flatnonzero((q < lower) | (q > upper)):
        raise StandingPoseError(f"joint range of {JOINT_NAMES[k]}", float(q[k]),
                                f"outside [{lower[k]:g}, {upper[k]:g}] rad")
    com = center_of_mass(robot, q, data)
    polygon = support_polygon(robot, q, data)
    margin = polygon_margin(polygon, com[:2])
    if margin <= min_com_margin:
        raise StandingPoseError("CoM margin", margin,
                                f"the CoM must lie more than {min_com_margin:g} m inside the "
                                "support polygon")
    return StandingPose(pose=pose, q=q, com=com, support_polygon=polygon, com_margin=margin)


def standing_pose_for_gait(robot: RobotModel, cyclic_pose: DoubleSupportPose,
                           constraints: ConstraintOptions | None = None,
                           min_com_margin: float = 0.0) -> StandingPose:
    """Stand at the cyclic gait's lateral offset, pelvis height and pitch (module docstring).

    Args:
        robot: the biped.
        cyclic_pose: the double-support pose of the planned cyclic half step
            (``half_step.parameters.pose``).
        constraints: the gait file's constraints; when given, the standing pose must also
            keep the left sole's inner edge at ``double_support_foot_gap`` from the right
            sole's centre line and the knees and ankles ``leg_gap`` apart laterally.
        min_com_margin: smallest accepted CoM margin [m].

    Raises:
        StandingPoseError: see :func:`standing_pose`, plus ``foot gap`` and ``leg gap``.
    """
    standing = standing_pose(robot, cyclic_pose.swing_foot_y, cyclic_pose.pelvis_z,
                             cyclic_pose.pelvis_pitch, min_com_margin)
    if constraints is None:
        return standing
    inner_edge = standing.pose.swing_foot_y - 0.5 * robot.config.foot_width
    if inner_edge < constraints.double_support_foot_gap - 1e-12:
        raise StandingPoseError("foot gap", inner_edge,
                                "the left sole's inner edge must lie at y >= "
                                f"{constraints.double_support_foot_gap:g} m")
    placements = frame_placements(robot, standing.q, ["r_knee", "l_knee", "r_ankle", "l_ankle"])
    for joint in ("knee", "ankle"):
        gap = placements[f"l_{joint}"][1, 3] - placements[f"r_{joint}"][1, 3]
        if gap < constraints.leg_gap - 1e-12:
            raise StandingPoseError("leg gap", gap, f"the {joint}s must be at least "
                                    f"{constraints.leg_gap:g} m apart laterally")
    return standing


__all__ = ["PHASE", "StandingPose", "StandingPoseError", "center_of_mass", "polygon_margin",
           "standing_pose", "standing_pose_for_gait", "support_polygon"]
