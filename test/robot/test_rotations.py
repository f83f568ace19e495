"""The library's rotations (pin.rpy, pin.Quaternion, pin.SE3) against the formulas replaced.

``robot/frames.py``, ``robot/mdh.py`` and ``robot/urdf_export.py`` once wrote their rotations
by hand (elementary rotations, homogeneous transforms and their inverse, URDF roll-pitch-yaw,
the rotation of +z onto a direction). Those formulas are kept here as the reference: on
seeded random angles the library gives the same matrices to 1e-15, the same angles up to
the conditioning of roll-pitch-yaw (1/cos(pitch)), and a more exact inverse at gimbal lock.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.frames import homogeneous, invert, rotation_from_z
from spejbl_gait_planner.robot.mdh import mdh_table, mdh_transform

RNG_SEED = 20261217


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _hand_rpy(rotation: np.ndarray) -> np.ndarray:
    """URDF roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll), as urdf_export computed it."""
    pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))
    if math.cos(pitch) > 1e-9:
        return np.array([math.atan2(rotation[2, 1], rotation[2, 2]), pitch,
                         math.atan2(rotation[1, 0], rotation[0, 0])])
    return np.array([0.0, pitch, math.atan2(-rotation[0, 1], rotation[1, 1])])


def _hand_rotation_z_to(direction: np.ndarray) -> np.ndarray:
    """Rodrigues' rotation of +z onto ``direction`` (either sense), as urdf_export had it."""
    direction = direction / np.linalg.norm(direction)
    if direction[2] < 0.0:
        direction = -direction
    axis = np.cross([0.0, 0.0, 1.0], direction)
    sine, cosine = np.linalg.norm(axis), direction[2]
    if sine < 1e-12:
        return np.eye(3)
    axis = axis / sine
    skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                     [-axis[1], axis[0], 0.0]])
    return np.eye(3) + sine * skew + (1.0 - cosine) * skew @ skew


@pytest.fixture
def rng() -> np.random.Generator:
    """Seeded generator of the random angles."""
    return np.random.default_rng(RNG_SEED)


def test_elementary_rotations(rng: np.random.Generator) -> None:
    for angle in np.concatenate([rng.uniform(-10.0, 10.0, 500), [0.0, math.pi, -math.pi / 2]]):
        for hand, rpy in ((_rot_x, (angle, 0.0, 0.0)), (_rot_y, (0.0, angle, 0.0)),
                          (_rot_z, (0.0, 0.0, angle))):
            np.testing.assert_allclose(pin.rpy.rpyToMatrix(*rpy), hand(angle), rtol=0,
                                       atol=1e-15)


def test_mdh_transforms(rng: np.random.Generator) -> None:
    """Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r) of every Table 1 row."""
    for row in mdh_table(load_robot_config()):
        for q in rng.uniform(-math.pi, math.pi, 50):
            theta = row.theta_offset + (q if row.is_joint else 0.0)
            rotation = _rot_x(row.alpha) @ _rot_z(theta)
            expected = np.eye(4)
            expected[:3, :3] = rotation
            expected[:3, 3] = [row.d, 0.0, 0.0] + rotation @ [0.0, 0.0, row.r]
            np.testing.assert_allclose(mdh_transform(row, q), expected, rtol=0, atol=1e-15)


def test_homogeneous_transforms_and_their_inverse(rng: np.random.Generator) -> None:
    for _ in range(200):
        rotation = pin.rpy.rpyToMatrix(*rng.uniform(-math.pi, math.pi, 3))
        translation = rng.uniform(-1.0, 1.0, 3)
        transform = homogeneous(rotation, translation)
        hand = np.eye(4)
        hand[:3, :3], hand[:3, 3] = rotation, translation
        assert np.array_equal(transform, hand)
        hand_inverse = np.eye(4)
        hand_inverse[:3, :3] = rotation.T
        hand_inverse[:3, 3] = -rotation.T @ translation
        np.testing.assert_allclose(invert(transform), hand_inverse, rtol=0, atol=1e-15)
        np.testing.assert_allclose(invert(transform) @ transform, np.eye(4), rtol=0, atol=4e-15)


def test_roll_pitch_yaw(rng: np.random.Generator) -> None:
    """Same angles up to their conditioning; both give back the rotation."""
    for _ in range(2000):
        angles = rng.uniform([-math.pi, -1.56, -math.pi], [math.pi, 1.56, math.pi])
        rotation = pin.rpy.rpyToMatrix(*angles)
        library, hand = pin.rpy.matrixToRpy(rotation), _hand_rpy(rotation)
        assert np.abs(library - hand).max() <= 2e-15 / math.cos(angles[1])
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(*library), rotation, rtol=0, atol=2e-15)


def test_roll_pitch_yaw_at_gimbal_lock() -> None:
    """At pitch = +-pi/2 the angles are not unique; the library's still give the rotation."""
    for pitch in (math.pi / 2, -math.pi / 2):
        for roll, yaw in ((0.3, 0.5), (1.0, -2.0), (0.0, 0.0)):
            rotation = pin.rpy.rpyToMatrix(roll, pitch, yaw)
            for angles in (pin.rpy.matrixToRpy(rotation), _hand_rpy(rotation)):
                np.testing.assert_allclose(pin.rpy.rpyToMatrix(*angles), rotation, rtol=0,
                                           atol=2e-15)


def test_rotation_of_z_onto_a_direction(rng: np.random.Generator) -> None:
    """Equal to 1e-15; within 1e-12 of +-z the hand formula snapped to I, the library not."""
    directions = np.vstack([rng.normal(size=(500, 3)), [[0.0, 0.0, 1.0], [0.0, 0.0, -2.0],
                                                        [1.0, 0.0, 0.0], [0.0, -3.0, 0.0]]])
    for direction in directions:
        np.testing.assert_allclose(rotation_from_z(direction), _hand_rotation_z_to(direction),
                                   rtol=0, atol=1e-15)
    for direction in ([0.0, 1e-13, 1.0], [2e-13, 0.0, -1.0]):
        rotation = rotation_from_z(np.array(direction))
        unit = np.array(direction) / np.linalg.norm(direction)
        np.testing.assert_allclose(rotation @ [0.0, 0.0, 1.0], unit * np.sign(unit[2]),
                                   rtol=0, atol=1e-16)
        np.testing.assert_allclose(rotation, np.eye(3), rtol=0, atol=1e-12)
