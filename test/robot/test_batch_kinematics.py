"""The leg IK over many poses at once: the scalar IK's answer, and its refusals left to it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from helpers import spejbl
from spejbl_gait_planner.errors import InverseKinematicsError
from spejbl_gait_planner.robot.batch_kinematics import whole_body_configurations
from spejbl_gait_planner.robot.frames import homogeneous
from spejbl_gait_planner.robot.kinematics import whole_body_configuration
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.robot.standing import standing_pose


def pelvis_poses(count: int, seed: int, reach: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis poses (count, 4, 4) around the standing pose, and its left sole (4, 4)."""
    robot = spejbl()
    standing = standing_pose(robot, 0.116, 0.238, 0.15)
    base = standing.pose.pelvis_pose()
    rng = np.random.default_rng(seed)
    poses = np.stack([homogeneous(base[:3, :3] @ pin.exp3(rng.uniform(-0.1, 0.1, 3)),
                                  base[:3, 3] + rng.uniform(-reach, reach, 3))
                      for _ in range(count)])
    return poses, standing.left_sole


def test_the_batch_gives_the_scalar_ik_of_every_pose() -> None:
    robot = spejbl()
    poses, sole = pelvis_poses(40, seed=4)
    q, solved = whole_body_configurations(robot, poses, sole)
    assert solved.all()
    for i, pose in enumerate(poses):
        np.testing.assert_allclose(q[i], whole_body_configuration(robot, pose, sole),
                                   rtol=0.0, atol=1e-12)


def test_out_of_reach_poses_are_left_to_the_scalar_ik() -> None:
    robot = spejbl()
    poses, sole = pelvis_poses(6, seed=5)
    poses[[1, 4], 2, 3] += 0.5  # the hips half a metre higher: no leg reaches
    q, solved = whole_body_configurations(robot, poses, sole)
    assert solved.tolist() == [True, False, True, True, False, True]
    assert np.isnan(q[~solved]).all() and np.isfinite(q[solved]).all()
    with pytest.raises(InverseKinematicsError, match="out of reach"):
        whole_body_configuration(robot, poses[1], sole)


def test_a_lateral_knee_offset_leaves_every_pose_to_the_scalar_ik() -> None:
    """With l4 != 0 the closed form is only the start of a Newton refinement."""
    robot = spejbl()
    offset = build_robot_model(dataclasses.replace(robot.config, l4=0.005))
    poses, sole = pelvis_poses(3, seed=6)
    _, solved = whole_body_configurations(offset, poses, sole)
    assert not solved.any()
