"""The pelvis pose spline: exact boundary states, derivatives that are derivatives, SO(3) maps."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from spejbl_gait_planner.gait.pose_spline import (PelvisSpline, PelvisState, right_jacobian,
                                                  right_jacobian_rate)


def random_state(rng: np.random.Generator, scale: float = 1.0) -> PelvisState:
    """Return a pelvis state near an upright pose with random twist and acceleration."""
    pose = np.eye(4)
    pose[:3, :3] = pin.exp3(rng.uniform(-0.4, 0.4, 3))
    pose[:3, 3] = rng.uniform([-0.1, -0.05, 0.2], [0.1, 0.1, 0.25])
    return PelvisState(pose=pose, twist=scale * rng.uniform(-0.5, 0.5, 6),
                       acceleration=scale * rng.uniform(-3.0, 3.0, 6))


@pytest.mark.parametrize("seed", range(5))
def test_both_boundary_states_are_met_exactly(seed: int) -> None:
    rng = np.random.default_rng(seed)
    start, end = random_state(rng), random_state(rng)
    spline = PelvisSpline(0.7, start, end)
    samples = spline.evaluate(np.array([0.0, 0.7]))
    for i, state in enumerate((start, end)):
        np.testing.assert_allclose(samples.poses[i], state.pose, atol=1e-12)
        np.testing.assert_allclose(samples.twists[i], state.twist, atol=1e-9)
        np.testing.assert_allclose(samples.accelerations[i], state.acceleration, atol=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_twist_and_acceleration_are_the_time_derivatives_of_the_pose(seed: int) -> None:
    """Central differences of the pose (LOCAL log) give the twist, of the twist the accel."""
    rng = np.random.default_rng(10 + seed)
    spline = PelvisSpline(0.9, random_state(rng), random_state(rng))
    h = 1e-5
    for t in rng.uniform(0.05, 0.85, 4):
        poses = spline.evaluate(np.array([t - h, t, t + h]))
        before, now, after = (pin.SE3(p) for p in poses.poses)
        twist = (pin.log6(now.actInv(after)).vector - pin.log6(now.actInv(before)).vector) / (
            2 * h)
        np.testing.assert_allclose(poses.twists[1], twist, atol=1e-7)
        # Pinocchio's LOCAL spatial acceleration is the derivative of the LOCAL twist
        np.testing.assert_allclose(poses.accelerations[1],
                                   (poses.twists[2] - poses.twists[0]) / (2 * h), atol=1e-5)


def test_the_curve_is_c2_and_rest_to_rest_stays_on_the_straight_line() -> None:
    """A rest-to-rest spline moves along the segment between the poses, no overshoot."""
    start, end = PelvisState.at_rest(np.eye(4)), np.eye(4)
    end[:3, 3] = [0.02, -0.07, 0.0]
    end[:3, :3] = pin.exp3(np.array([0.0, 0.1, 0.0]))
    spline = PelvisSpline(1.0, start, PelvisState.at_rest(end))
    samples = spline.evaluate(np.linspace(0.0, 1.0, 201))
    fraction = samples.poses[:, 1, 3] / -0.07
    assert np.all(np.diff(fraction) >= -1e-15) and fraction[0] == 0.0
    np.testing.assert_allclose(samples.poses[:, 0, 3], 0.02 * fraction, atol=1e-15)
    pitch = np.array([pin.log3(p[:3, :3])[1] for p in samples.poses])
    np.testing.assert_allclose(pitch, 0.1 * fraction, atol=1e-12)


def test_a_rest_to_rest_turn_about_any_axis_is_pinocchios_exp_along_it() -> None:
    """R(t) = exp(s(t) phi1) for the fraction s of the way, small angles included."""
    phi1 = np.array([0.3, -0.2, 0.5])
    end = np.eye(4)
    end[:3, :3] = pin.exp3(phi1)
    end[:3, 3] = [0.1, 0.0, 0.0]
    spline = PelvisSpline(0.6, PelvisState.at_rest(np.eye(4)), PelvisState.at_rest(end))
    times = np.concatenate([np.linspace(0.0, 0.02, 50), np.linspace(0.02, 0.6, 50)])
    samples = spline.evaluate(times)
    fraction = samples.poses[:, 0, 3] / 0.1
    for pose, s in zip(samples.poses, fraction):
        np.testing.assert_allclose(pose[:3, :3], pin.exp3(s * phi1), atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-4, 5e-3, 0.02, 0.8, 2.0])
def test_right_jacobian_is_pinocchios_and_its_rate_its_derivative(angle: float) -> None:
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    phi = angle * axis / np.linalg.norm(axis)
    np.testing.assert_allclose(right_jacobian(phi), pin.Jexp3(phi), atol=1e-13)
    velocity = rng.normal(size=3)
    h = 1e-6
    difference = (right_jacobian(phi + h * velocity) - right_jacobian(phi - h * velocity)) / (
        2 * h)
    np.testing.assert_allclose(right_jacobian_rate(phi, velocity), difference, atol=1e-8)


def test_bad_inputs_are_refused_naming_them() -> None:
    with pytest.raises(ValueError, match="duration"):
        PelvisSpline(0.0, PelvisState.at_rest(np.eye(4)), PelvisState.at_rest(np.eye(4)))
    with pytest.raises(ValueError, match="twist"):
        PelvisState(pose=np.eye(4), twist=np.zeros(5), acceleration=np.zeros(6))
    with pytest.raises(ValueError, match="rotation"):
        PelvisState.at_rest(np.diag([1.0, 1.0, -1.0, 1.0]))
    spline = PelvisSpline(0.5, PelvisState.at_rest(np.eye(4)), PelvisState.at_rest(np.eye(4)))
    with pytest.raises(ValueError, match="times"):
        spline.evaluate(np.array([0.6]))
