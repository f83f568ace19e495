"""Frame conventions: the paper's frames versus ROS REP 103, and the sagittal mirror.

The paper (Table 1, Khalil-Kleinfinger MDH) roots the robot at frame R0 on the right sole
with x0 up, y0 to the robot's right and z0 forward. Everything this package exports uses
REP 103 axes (x forward, y left, z up). The world frame of the core is the stance sole frame
``r_sole``: origin at R0 (toe tip, on the sole plane), REP 103 axes.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: Rotation of the paper's R0 axes expressed in REP 103 axes (columns: x0, y0, z0).
#: x0 = up, y0 = right, z0 = forward. Symmetric and an involution.
R_REP_FROM_PAPER: np.ndarray = np.array([[0.0, 0.0, 1.0],
                                         [0.0, -1.0, 0.0],
                                         [1.0, 0.0, 0.0]])

#: Reflection about the sagittal (x-z) plane, in REP 103 axes.
SAGITTAL_MIRROR: np.ndarray = np.diag([1.0, -1.0, 1.0])

#: Signs of a rigid transform's entries under the sagittal mirror (M R M and M t).
_MIRROR_SIGNS: np.ndarray = np.array([[1.0, -1.0, 1.0, 1.0], [-1.0, 1.0, -1.0, -1.0],
                                      [1.0, -1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]])


def homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Build a 4x4 homogeneous transform from a rotation (3, 3) and a translation (3,) [m]."""
    return pin.SE3(np.asarray(rotation, dtype=float), np.asarray(translation, dtype=float)
                   ).homogeneous


def invert(transform: np.ndarray) -> np.ndarray:
    """Invert a 4x4 rigid transform."""
    return pin.SE3(np.asarray(transform, dtype=float)).inverse().homogeneous


def rotation_from_z(direction: np.ndarray) -> np.ndarray:
    """Return the smallest rotation (3, 3) mapping +z onto ``direction`` (any length).

    The sense of ``direction`` is ignored (an axis of a cylinder has none): of the two
    directions the one with z >= 0 is used, so the rotation turns by at most 90 degrees.
    """
    direction = np.asarray(direction, dtype=float)
    if direction[2] < 0.0:
        direction = -direction
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), direction).matrix()


def mirror_transform(transform: np.ndarray) -> np.ndarray:
    """Mirror a rigid transform between two mirror-symmetric REP 103 frames.

    If ``transform`` is the pose of frame B in frame A, the result is the pose of mirror(B)
    in mirror(A), where the mirror reflects about the sagittal plane (y -> -y) and both
    frames have REP 103 axes (so their mirror images are proper frames again).
    """
    # M R M and M t with M = diag(1, -1, 1) only flip signs: one elementwise product
    return transform * _MIRROR_SIGNS


def yaw_of(rotation: np.ndarray) -> float:
    """Yaw angle [rad] (about z) of a rotation whose z axis is vertical."""
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))
