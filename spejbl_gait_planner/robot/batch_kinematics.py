"""The closed-form IK of both legs for many pelvis poses at once (double-support phases).

The same closed form as :func:`~spejbl_gait_planner.robot.kinematics.whole_body_configuration`
(whose scalar code the optimiser runs once per candidate), written with numpy over N poses
for the phases sampled at 1 kHz. Frames: poses are 4x4 transforms in the right sole frame
``r_sole`` (REP 103); angles in rad. A sample is *solved* when both hips are in reach and
the forward kinematics of the result meets both targets to ``CHECK_TOLERANCE``; the other
samples (and every sample of a leg with a lateral knee offset l4 != 0, whose IK is refined
by Newton's method) are left to the scalar function, which solves them or says why not.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.frames import invert, mirror_transform
from spejbl_gait_planner.robot.kinematics import leg_constants
from spejbl_gait_planner.robot.model import EXCHANGE_SIGNS, RobotModel

#: Largest accepted forward-kinematics miss [m, rad entries of the 4x4 poses], as the
#: scalar IK's check.
CHECK_TOLERANCE = 1e-9


def right_leg_angles(robot: RobotModel, pelvis_in_sole: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Right-leg angles q1..q6 (N, 6) [rad] for pelvis poses (N, 4, 4) in the right sole frame.

    Returns the angles and whether each hip is in reach (N,) (NaN angles where not).
    """
    config, constants = robot.config, leg_constants(robot)
    link6 = constants.paper_from_rep @ pelvis_in_sole @ constants.link6_from_pelvis
    r = link6[:, :3, :3]
    ankle_x, ankle_y, ankle_z = constants.ankle_values
    hip_x, hip_y, w = (link6[:, 0, 3] - ankle_x, link6[:, 1, 3] - ankle_y,
                       link6[:, 2, 3] - ankle_z)
    q1 = np.arctan2(hip_y, hip_x)
    c1, s1 = np.cos(q1), np.sin(q1)
    u = c1 * hip_x + s1 * hip_y
    d3, d4 = config.d3, config.d4
    cos_knee = (u * u + w * w - d3 ** 2 - d4 ** 2) / (2.0 * d3 * d4)
    reachable = np.abs(cos_knee) <= 1.0
    with np.errstate(invalid="ignore"):
        q3 = -np.arccos(cos_knee)  # knee bent forward (human-like); NaN out of reach
    q2 = np.arctan2(w, u) - np.arctan2(d4 * np.sin(q3), d3 + d4 * np.cos(q3))
    c23, s23 = np.cos(q2 + q3), np.sin(q2 + q3)
    # columns of R_03 and m = R_03^T R (only the entries the wrist angles need)
    m02 = c1 * c23 * r[:, 0, 2] + s1 * c23 * r[:, 1, 2] + s23 * r[:, 2, 2]
    m12 = -c1 * s23 * r[:, 0, 2] - s1 * s23 * r[:, 1, 2] + c23 * r[:, 2, 2]
    m20, m21, m22 = (s1 * r[:, 0, k] - c1 * r[:, 1, k] for k in range(3))
    q4 = np.arctan2(m12, m02)
    q5 = np.arctan2(-np.hypot(m02, m12), -m22) + np.pi / 2
    q6 = np.arctan2(-m21, m20)
    return np.column_stack([q1, q2, q3, q4, q5, q6]), reachable


def whole_body_configurations(robot: RobotModel, pelvis: np.ndarray, left_sole: np.ndarray,
                              data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Joint values q (N, 12) [rad] placing the pelvis (N, 4, 4) with the left sole fixed.

    Args:
        robot: the biped.
        pelvis: (N, 4, 4) poses of the pelvis frame in r_sole.
        left_sole: (4, 4) pose of the left sole frame in r_sole.
        data: Pinocchio scratch data owned by the caller.

    Returns:
        q (N, 12) and ``solved`` (N,) (module docstring); rows not solved are NaN.
    """
    pelvis = np.asarray(pelvis, dtype=float)
    count = pelvis.shape[0]
    q = np.full((count, 12), np.nan)
    if robot.config.l4 != 0.0:
        return q, np.zeros(count, dtype=bool)
    right, right_ok = right_leg_angles(robot, pelvis)
    mirrored, left_ok = right_leg_angles(robot, mirror_transform(invert(left_sole) @ pelvis))
    q[:, :6] = right
    q[:, 6:] = (EXCHANGE_SIGNS[:6] * mirrored)[:, ::-1]
    q = (q + np.pi) % (2.0 * np.pi) - np.pi
    solved = right_ok & left_ok
    data = data if data is not None else robot.new_data()
    frames = robot.frame_ids["pelvis"], robot.frame_ids["l_sole"]
    configuration = robot.pin_configuration(np.zeros(12))
    reached = np.empty((count, 2, 4, 4))
    for i in range(count):
        configuration[7:] = q[i] if solved[i] else 0.0
        pin.framesForwardKinematics(robot.model, data, configuration)
        reached[i, 0], reached[i, 1] = (data.oMf[frame].homogeneous for frame in frames)
    error = np.maximum(np.abs(reached[:, 0] - pelvis).max(axis=(1, 2)),
                       np.abs(reached[:, 1] - left_sole).max(axis=(1, 2)))
    solved &= error <= CHECK_TOLERANCE
    q[~solved] = np.nan
    return q, solved


__all__ = ["CHECK_TOLERANCE", "right_leg_angles", "whole_body_configurations"]
