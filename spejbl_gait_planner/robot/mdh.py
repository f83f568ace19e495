"""Table 1 of the paper: the Khalil-Kleinfinger modified DH chain (forward kinematics).

Frame j is placed relative to its antecedent a(j) = j - 1 by
``Rot(x, alpha_j) Trans(x, d_j) Rot(z, theta_j) Trans(z, r_j)`` with theta_j = q_j + offset.
Frame 0 is the right sole R0 (paper axes: x up, y right, z forward); frame 13 is the left
sole R13 (a fixed frame on link 12). This module is the independent reference that the
Pinocchio model is tested against: it chains the MDH transforms itself, only the elementary
rotations and rigid transforms are Pinocchio's (``pin.rpy``, ``pin.SE3``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.config import RobotConfig


@dataclass(frozen=True)
class MdhRow:
    """One row of Table 1: alpha [rad], d [m], theta offset [rad], r [m]; joint or fixed."""

    alpha: float
    d: float
    theta_offset: float
    r: float
    is_joint: bool = True


def mdh_table(config: RobotConfig) -> list[MdhRow]:
    """Rows 1..13 of Table 1 for the given robot (row 13 is the fixed left-sole frame)."""
    half_pi = np.pi / 2.0
    c = config
    return [
        MdhRow(0.0, c.d1, 0.0, c.l1),            # 1  right ankle roll
        MdhRow(half_pi, 0.0, 0.0, 0.0),          # 2  right ankle pitch
        MdhRow(0.0, c.d3, 0.0, 0.0),             # 3  right knee
        MdhRow(0.0, c.d4, 0.0, c.l4),            # 4  right hip pitch
        MdhRow(-half_pi, 0.0, -half_pi, 0.0),    # 5  right hip roll
        MdhRow(-half_pi, 0.0, 0.0, 0.0),         # 6  right hip yaw
        MdhRow(0.0, c.d7, 0.0, 0.0),             # 7  left hip yaw
        MdhRow(half_pi, 0.0, -half_pi, 0.0),     # 8  left hip roll
        MdhRow(-half_pi, 0.0, 0.0, 0.0),         # 9  left hip pitch
        MdhRow(0.0, c.d4, 0.0, c.l4),            # 10 left knee
        MdhRow(0.0, c.d3, 0.0, 0.0),             # 11 left ankle pitch
        MdhRow(half_pi, 0.0, 0.0, 0.0),          # 12 left ankle roll
        MdhRow(0.0, c.d1, 0.0, -c.l1, is_joint=False),  # 13 left sole (fixed)
    ]


def mdh_transform(row: MdhRow, q: float) -> np.ndarray:
    """Transform of frame j in frame a(j) for joint value q [rad] (ignored for fixed rows)."""
    theta = row.theta_offset + (q if row.is_joint else 0.0)
    x_part = pin.SE3(pin.rpy.rpyToMatrix(row.alpha, 0.0, 0.0), np.array([row.d, 0.0, 0.0]))
    z_part = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, theta), np.array([0.0, 0.0, row.r]))
    return (x_part * z_part).homogeneous


def mdh_forward_kinematics(config: RobotConfig, q: np.ndarray) -> list[np.ndarray]:
    """Poses of frames 0..13 in frame 0 (paper axes) for joint vector q (12,) [rad]."""
    q = np.asarray(q, dtype=float)
    if q.shape != (12,):
        raise ValueError(f"q must have shape (12,), got {q.shape=}")
    poses = [np.eye(4)]
    for index, row in enumerate(mdh_table(config)):
        value = q[index] if row.is_joint else 0.0
        poses.append(poses[-1] @ mdh_transform(row, value))
    return poses
