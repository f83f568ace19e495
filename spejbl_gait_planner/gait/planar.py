"""Planar rigid motions of a stride: sole poses on the ground as (x, y, yaw), and their log.

A pose on the ground is (x [m], y [m], yaw [rad]) of a frame in another frame (REP 103 axes,
z up). The stride's displacement is the composition of its two steps; the constant planar
velocity (twist) that covers a displacement (x, y, theta) in a time T is its SE(2) logarithm
divided by T: (u, v) = V(theta)^-1 (x, y) with

    V(theta)^-1 = [[a, b], [-b, a]],  a = (theta / 2) cot(theta / 2),  b = theta / 2,

so a frame moving with body velocity (u / T, v / T) and turning rate theta / T follows a
circular arc of length |(u, v)| from the start to the end pose (a straight line for
theta = 0, where a = 1 and b = 0). Every function here also returns its Jacobian, for the
chain rule of the optimiser.
"""

from __future__ import annotations

import math

import numpy as np

#: Below this |theta| [rad], a(theta) and its slope come from their Taylor series.
SERIES_THRESHOLD = 1e-4


def planar_pose(transform: np.ndarray) -> np.ndarray:
    """Return (x, y, yaw) (3,) of a 4x4 transform whose z axis is vertical."""
    return np.array([transform[0, 3], transform[1, 3],
                     math.atan2(transform[1, 0], transform[0, 0])])


def mirror_pose(pose: np.ndarray) -> np.ndarray:
    """Mirror a planar pose about the sagittal plane: (x, -y, -yaw)."""
    return np.array([pose[0], -pose[1], -pose[2]])


def compose(first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return first * second (3,) and its Jacobian (3, 6) w.r.t. (first, second)."""
    c, s = math.cos(first[2]), math.sin(first[2])
    x2, y2 = second[0], second[1]
    value = np.array([first[0] + c * x2 - s * y2, first[1] + s * x2 + c * y2,
                      first[2] + second[2]])
    jacobian = np.array([[1.0, 0.0, -s * x2 - c * y2, c, -s, 0.0],
                         [0.0, 1.0, c * x2 - s * y2, s, c, 0.0],
                         [0.0, 0.0, 1.0, 0.0, 0.0, 1.0]])
    return value, jacobian


def conjugate(pose: np.ndarray, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return X^-1 * pose * X (3,) for X = ``frame``, and its Jacobian (3, 6) w.r.t. both.

    The displacement ``pose`` of a body, expressed in the frame X attached to the body
    (X given in the body frame whose displacement ``pose`` is): rotation theta unchanged,
    translation R_X^T (t + (R_theta - I) p_X).
    """
    c, s = math.cos(pose[2]), math.sin(pose[2])
    px, py, alpha = frame
    moved = np.array([pose[0] + (c - 1.0) * px - s * py, pose[1] + s * px + (c - 1.0) * py])
    d_moved = np.array([[1.0, 0.0, -s * px - c * py, c - 1.0, -s],
                        [0.0, 1.0, c * px - s * py, s, c - 1.0]])
    ca, sa = math.cos(alpha), math.sin(alpha)
    back = np.array([[ca, sa], [-sa, ca]])
    value = np.array([*(back @ moved), pose[2]])
    jacobian = np.zeros((3, 6))
    jacobian[:2, :5] = back @ d_moved
    jacobian[:2, 5] = [-sa * moved[0] + ca * moved[1], -ca * moved[0] - sa * moved[1]]
    jacobian[2, 2] = 1.0
    return value, jacobian


def _half_cotangent(theta: float) -> tuple[float, float]:
    """Return a = (theta / 2) cot(theta / 2) and da / dtheta."""
    if abs(theta) < SERIES_THRESHOLD:
        return 1.0 - theta**2 / 12.0, -theta / 6.0
    half = 0.5 * theta
    value = half / math.tan(half)
    return value, 0.5 / math.tan(half) - 0.25 * theta / math.sin(half)**2


def log(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the SE(2) logarithm (u, v, theta) (3,) of ``pose`` and its Jacobian (3, 3).

    (u, v) is the displacement along the circular arc, in the start frame's axes at the
    arc's start: a body moving with constant velocity (u, v) / T and turning rate theta / T
    reaches ``pose`` after T.
    """
    x, y, theta = pose
    a, slope = _half_cotangent(theta)
    b = 0.5 * theta
    value = np.array([a * x + b * y, -b * x + a * y, theta])
    jacobian = np.array([[a, b, slope * x + 0.5 * y],
                         [-b, a, -0.5 * x + slope * y],
                         [0.0, 0.0, 1.0]])
    return value, jacobian


def exp(twist: np.ndarray) -> np.ndarray:
    """Return the pose (3,) reached by the constant twist (u, v, theta) (inverse of ``log``)."""
    u, v, theta = twist
    if abs(theta) < SERIES_THRESHOLD:
        sine, cosine = 1.0 - theta**2 / 6.0, theta / 2.0 - theta**3 / 24.0
    else:
        sine, cosine = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta
    return np.array([sine * u - cosine * v, cosine * u + sine * v, theta])


__all__ = ["compose", "conjugate", "exp", "log", "mirror_pose", "planar_pose"]
