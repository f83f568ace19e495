"""Tests of the double-support IK and of the leg-exchange matrix E."""

import numpy as np
import pytest

from spejbl_gait_planner.errors import InverseKinematicsError
from spejbl_gait_planner.robot.frames import invert, mirror_transform
from spejbl_gait_planner.robot.kinematics import (
    double_support_configuration, DoubleSupportPose, frame_placements)
from spejbl_gait_planner.robot.model import leg_exchange_matrix

from helpers import random_configurations, random_double_support_poses, spejbl


def test_ik_round_trip_reaches_the_seven_parameters():
    robot = spejbl()
    for pose in random_double_support_poses(60, seed=2):
        q = double_support_configuration(robot, pose, check=False)
        frames = frame_placements(robot, q, ["pelvis", "l_sole"])
        assert np.allclose(frames["pelvis"], pose.pelvis_pose(), atol=1e-12)
        assert np.allclose(frames["l_sole"], pose.swing_foot_pose(), atol=1e-12)


def test_ik_recovers_joint_values_that_generated_a_pose():
    robot = spejbl()
    for q_true in random_configurations(robot, 40, seed=3) * 0.3:
        q_true[2] = -abs(q_true[2]) - 0.2   # knees bent the IK's way
        q_true[9] = abs(q_true[9]) + 0.2
        frames = frame_placements(robot, q_true, ["pelvis", "l_sole"])
        pelvis, sole = frames["pelvis"], frames["l_sole"]
        # only poses with a level pelvis roll/yaw and a flat sole are DS poses
        if abs(pelvis[1, 0]) > 1e-9 or abs(sole[2, 2] - 1) > 1e-9:
            continue
    # Build exact DS poses and check q -> pose -> q
    for pose in random_double_support_poses(30, seed=4):
        q = double_support_configuration(robot, pose)
        frames = frame_placements(robot, q, ["pelvis", "l_sole"])
        again = DoubleSupportPose(
            frames["l_sole"][0, 3], frames["l_sole"][1, 3],
            np.arctan2(frames["l_sole"][1, 0], frames["l_sole"][0, 0]),
            frames["pelvis"][0, 3], frames["pelvis"][1, 3], frames["pelvis"][2, 3],
            np.arctan2(frames["pelvis"][0, 2], frames["pelvis"][2, 2]))
        assert np.allclose(double_support_configuration(robot, again), q, atol=1e-10)


def test_ik_reports_unreachable_pose_with_values():
    robot = spejbl()
    pose = DoubleSupportPose(-0.1, 0.14, 0.0, -0.1, 0.07, 0.40, 0.0)
    with pytest.raises(InverseKinematicsError, match="out of reach"):
        double_support_configuration(robot, pose)


def test_exchange_is_an_involution_with_signed_antidiagonal():
    exchange = leg_exchange_matrix()
    assert np.array_equal(exchange @ exchange, np.eye(12))
    assert np.array_equal(np.abs(exchange), np.fliplr(np.eye(12)))


def test_exchange_gives_the_mirrored_stance_from_the_other_foot():
    """E q is the same double-support posture seen from the left foot, mirrored."""
    robot = spejbl()
    exchange = leg_exchange_matrix()
    for pose in random_double_support_poses(30, seed=5):
        q = double_support_configuration(robot, pose)
        frames = frame_placements(robot, q, ["pelvis", "l_sole", "r_knee", "l_knee"])
        mirrored = frame_placements(robot, exchange @ q, ["pelvis", "l_sole", "r_knee",
                                                          "l_knee"])
        left_sole = frames["l_sole"]
        assert np.allclose(mirrored["l_sole"], mirror_transform(invert(left_sole)),
                           atol=1e-12)
        assert np.allclose(mirrored["pelvis"],
                           mirror_transform(invert(left_sole) @ frames["pelvis"]), atol=1e-12)
        # the right knee seen from the left sole, mirrored, is the new left knee
        knee = invert(left_sole) @ frames["r_knee"]
        assert np.allclose(mirrored["l_knee"][:3, 3], mirror_transform(knee)[:3, 3],
                           atol=1e-12)


def test_exchange_mirrors_arbitrary_configurations():
    """Not only DS poses: the whole body seen from the other foot is mirrored."""
    robot = spejbl()
    exchange = leg_exchange_matrix()
    names = ["l_sole", "pelvis", "r_hip", "l_hip", "r_ankle", "l_ankle"]
    for q in random_configurations(robot, 30, seed=6):
        frames = frame_placements(robot, q, names)
        mirrored = frame_placements(robot, exchange @ q, names)
        base = invert(frames["l_sole"])
        swap = {"l_sole": None, "pelvis": "pelvis", "r_hip": "l_hip", "l_hip": "r_hip",
                "r_ankle": "l_ankle", "l_ankle": "r_ankle"}
        for name, other in swap.items():
            if other is None:
                continue
            expected = mirror_transform(base @ frames[name])[:3, 3]
            assert np.allclose(mirrored[other][:3, 3], expected, atol=1e-12), name


@pytest.mark.parametrize("l4", [0.01, -0.02])
def test_ik_with_a_lateral_knee_offset_reaches_the_pose(l4):
    """With l4 != 0 the closed form is refined by Newton's method to the exact pose."""
    from dataclasses import replace

    from spejbl_gait_planner.robot.config import load_robot_config
    from spejbl_gait_planner.robot.model import build_robot_model

    robot = build_robot_model(replace(load_robot_config(), l4=l4))
    for pose in random_double_support_poses(5, seed=8):
        q = double_support_configuration(robot, pose, check=False)
        frames = frame_placements(robot, q, ["pelvis", "l_sole"])
        assert np.abs(frames["pelvis"] - pose.pelvis_pose()).max() < 1e-12
        assert np.abs(frames["l_sole"] - pose.swing_foot_pose()).max() < 1e-12
        # the offset matters: the closed form alone misses the pose
        plain = double_support_configuration(spejbl(), pose)
        assert np.abs(plain - q).max() > 1e-3


def test_ik_with_a_lateral_knee_offset_reports_an_unreachable_pose():
    from dataclasses import replace

    from spejbl_gait_planner.robot.config import load_robot_config
    from spejbl_gait_planner.robot.model import build_robot_model

    robot = build_robot_model(replace(load_robot_config(), l4=0.01))
    pose = DoubleSupportPose(swing_foot_x=-0.16, swing_foot_y=0.14, swing_foot_yaw=0.0,
                             pelvis_x=-0.17, pelvis_y=0.07, pelvis_z=0.30, pelvis_pitch=0.0)
    with pytest.raises(InverseKinematicsError, match="reach|converge"):
        double_support_configuration(robot, pose)
    q = double_support_configuration(robot, pose, check=False, clamp=True)
    assert np.all(np.isfinite(q))
