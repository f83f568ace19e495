"""Planar motions of a stride: composition, change of frame, SE(2) log and exp."""

import math

import numpy as np
import pytest

from spejbl_gait_planner.gait import planar

STEP = 1e-6


def _central(function, point):
    """Central differences (3, k) of function(point) -> (3,)."""
    columns = []
    for k in range(point.size):
        plus, minus = point.copy(), point.copy()
        plus[k] += STEP
        minus[k] -= STEP
        columns.append((function(plus) - function(minus)) / (2 * STEP))
    return np.column_stack(columns)


def _matrix(pose):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array([[c, -s, pose[0]], [s, c, pose[1]], [0.0, 0.0, 1.0]])


def _pose(matrix):
    return np.array([matrix[0, 2], matrix[1, 2], math.atan2(matrix[1, 0], matrix[0, 0])])


@pytest.mark.parametrize("seed", range(5))
def test_compose_and_conjugate_are_matrix_products_with_exact_jacobians(seed):
    rng = np.random.default_rng(seed)
    first, second, frame = (rng.uniform(-0.5, 0.5, 3) for _ in range(3))
    value, jacobian = planar.compose(first, second)
    assert np.allclose(value, _pose(_matrix(first) @ _matrix(second)), atol=1e-14)
    both = np.concatenate([first, second])
    assert np.allclose(jacobian, _central(lambda p: planar.compose(p[:3], p[3:])[0], both),
                       atol=1e-9)
    value, jacobian = planar.conjugate(first, frame)
    expected = np.linalg.inv(_matrix(frame)) @ _matrix(first) @ _matrix(frame)
    assert np.allclose(value, _pose(expected), atol=1e-14)
    both = np.concatenate([first, frame])
    assert np.allclose(jacobian, _central(lambda p: planar.conjugate(p[:3], p[3:])[0], both),
                       atol=1e-9)


@pytest.mark.parametrize("theta", [0.0, 1e-7, -3e-5, 1e-4, 0.3, -1.2, 2.5])
def test_log_inverts_exp_and_its_jacobian_is_exact(theta):
    """The log gives back the twist that exp followed, also across the series threshold."""
    twist = np.array([0.21, -0.04, theta])
    pose = planar.exp(twist)
    assert np.allclose(planar.log(pose)[0], twist, atol=1e-13)
    jacobian = planar.log(pose)[1]
    assert np.allclose(jacobian, _central(lambda p: planar.log(p)[0], pose), atol=1e-8)


def test_exp_is_the_end_of_the_constant_twist_motion():
    """Integrating a body velocity (u, v) and turn rate theta over unit time reaches exp."""
    twist = np.array([0.3, 0.1, 0.8])
    steps = 20000
    pose = np.zeros(3)
    for k in range(steps):  # midpoint rule on the heading
        heading = (k + 0.5) / steps * twist[2]
        c, s = math.cos(heading), math.sin(heading)
        pose += np.array([c * twist[0] - s * twist[1], s * twist[0] + c * twist[1], 0.0]) / steps
    pose[2] = twist[2]
    assert np.allclose(planar.exp(twist), pose, atol=1e-9)


def test_the_arc_of_a_straight_displacement_is_its_chord_and_a_turn_is_longer():
    assert np.allclose(planar.log(np.array([0.4, 0.0, 0.0]))[0], [0.4, 0.0, 0.0])
    chord = planar.exp(np.array([0.4, 0.0, 1.0]))
    assert math.hypot(*chord[:2]) < 0.4
    assert math.hypot(*planar.log(chord)[0][:2]) == pytest.approx(0.4, abs=1e-14)


def test_mirror_pose_and_planar_pose():
    transform = np.eye(4)
    transform[:2, :2] = [[math.cos(0.2), -math.sin(0.2)], [math.sin(0.2), math.cos(0.2)]]
    transform[:2, 3] = [0.1, 0.15]
    assert np.allclose(planar.planar_pose(transform), [0.1, 0.15, 0.2])
    assert np.allclose(planar.mirror_pose(np.array([0.1, 0.15, 0.2])), [0.1, -0.15, -0.2])
