"""Shared fixtures' building blocks for the tests (seeded, deterministic)."""

from __future__ import annotations

import functools

import numpy as np

from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.kinematics import DoubleSupportPose
from spejbl_gait_planner.robot.model import build_robot_model, RobotModel


@functools.lru_cache(maxsize=1)
def spejbl() -> RobotModel:
    """Return the packaged SPEJBL model (built once per test session)."""
    return build_robot_model(load_robot_config())


def random_configurations(robot: RobotModel, count: int, seed: int) -> np.ndarray:
    """Joint vectors (count, 12) drawn uniformly inside the joint limits."""
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.limits.lower, robot.limits.upper, size=(count, 12))


def random_double_support_poses(count: int, seed: int) -> list[DoubleSupportPose]:
    """Reachable double-support poses around a plausible walking stance."""
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(count):
        foot_x = rng.uniform(-0.22, -0.05)
        poses.append(DoubleSupportPose(
            swing_foot_x=foot_x, swing_foot_y=rng.uniform(0.13, 0.16),
            swing_foot_yaw=rng.uniform(-0.15, 0.15),
            pelvis_x=-0.095 + 0.5 * foot_x + rng.uniform(-0.02, 0.02),
            pelvis_y=rng.uniform(0.05, 0.09), pelvis_z=rng.uniform(0.2, 0.235),
            pelvis_pitch=rng.uniform(-0.1, 0.1)))
    return poses
