"""Tests of the Pinocchio model against Table 1 (MDH in numpy), masses and symmetry."""

import numpy as np
import pinocchio as pin
import pytest

from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER, SAGITTAL_MIRROR
from spejbl_gait_planner.robot.mdh import mdh_forward_kinematics
from spejbl_gait_planner.robot.model import JOINT_NAMES, joint_limit_arrays, mdh_frame_name

from helpers import random_configurations, spejbl


def test_total_mass_is_table_2_sum():
    robot = spejbl()
    assert robot.total_mass == pytest.approx(2.1385, abs=1e-12)
    assert robot.config.total_mass == pytest.approx(2.1385, abs=1e-12)


def test_joint_names_follow_paper_order():
    robot = spejbl()
    names = [robot.model.names[i] for i in range(2, robot.model.njoints)]
    assert names == list(JOINT_NAMES)


def test_pinocchio_matches_mdh_chain_at_random_configurations():
    robot = spejbl()
    data = robot.model.createData()
    rep = np.eye(4)
    rep[:3, :3] = R_REP_FROM_PAPER
    for q in random_configurations(robot, 120, seed=1):
        reference = mdh_forward_kinematics(robot.config, q)
        pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(q))
        for link in range(14):
            pose = data.oMf[robot.model.getFrameId(mdh_frame_name(link))].homogeneous \
                if link < 13 else None
            if pose is None:  # frame 13 is the left sole in paper axes
                sole = data.oMf[robot.frame_ids["l_sole"]].homogeneous
                expected = rep @ reference[13]
                assert np.allclose(sole[:3, 3], expected[:3, 3], atol=1e-12)
                continue
            expected = rep @ reference[link]
            assert np.allclose(pose, expected, atol=1e-12), link


def test_zero_pose_geometry_matches_design_facts():
    """Legs straight and vertical, hips at d1 + d3 + d4, left sole at y = d7 (REP 103)."""
    robot = spejbl()
    poses = robot.zero_pose_world
    config = robot.config
    assert np.allclose(poses["l_sole"][:3, 3], [0.0, config.d7, 0.0], atol=1e-12)
    assert np.allclose(poses["l_sole"][:3, :3], np.eye(3), atol=1e-12)
    hip_height = config.d1 + config.d3 + config.d4
    assert poses["r_hip"][2, 3] == pytest.approx(hip_height, abs=1e-12)
    assert poses["l_hip"][2, 3] == pytest.approx(hip_height, abs=1e-12)
    assert poses["r_ankle"][0, 3] == pytest.approx(config.l1, abs=1e-12)


def test_model_is_mirror_symmetric_in_mass_distribution():
    """Centre of mass at q = 0 lies on the sagittal plane between the feet."""
    robot = spejbl()
    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, robot.pin_configuration(np.zeros(12)))
    assert com[1] == pytest.approx(0.5 * robot.config.d7, abs=1e-12)
    for right, left in ((1, 13), (2, 12), (3, 11), (4, 10), (5, 9), (6, 8)):  # joint ids
        assert robot.model.inertias[right].mass == robot.model.inertias[left].mass


def test_mirrored_body_inertias_in_world():
    robot = spejbl()
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.pin_configuration(np.zeros(12)))
    mid_y = 0.5 * robot.config.d7

    def world_inertia(joint):
        placement = data.oMi[joint]
        inertia = robot.model.inertias[joint]
        rotation = placement.rotation
        return (placement.act(inertia.lever), rotation @ inertia.inertia @ rotation.T)

    for right, left in ((1, 13), (2, 12), (3, 11), (4, 10), (5, 9), (6, 8)):
        com_r, inertia_r = world_inertia(right)
        com_l, inertia_l = world_inertia(left)
        assert np.allclose([com_l[0], 2 * mid_y - com_l[1], com_l[2]], com_r, atol=1e-12)
        assert np.allclose(SAGITTAL_MIRROR @ inertia_l @ SAGITTAL_MIRROR, inertia_r, atol=1e-12)


def test_left_limits_are_the_mirror_of_the_right():
    limits = joint_limit_arrays(spejbl().config)
    assert limits.lower[2] == -2.0 and limits.upper[2] == 0.0  # right knee bends negative
    assert limits.lower[9] == 0.0 and limits.upper[9] == 2.0  # left knee bends positive
    assert np.all(limits.lower < limits.upper)


def test_sole_corner_frames_follow_the_soles():
    robot = spejbl()
    data = robot.model.createData()
    from spejbl_gait_planner.robot.model import CORNER_NAMES
    for q in random_configurations(robot, 10, seed=7):
        pin.framesForwardKinematics(robot.model, data, robot.pin_configuration(q))
        for sole in ("r_sole", "l_sole"):
            pose = data.oMf[robot.frame_ids[sole]]
            for name, corner in zip(CORNER_NAMES, robot.sole_corners):
                frame = data.oMf[robot.frame_ids[f"{sole}_{name}"]]
                assert np.allclose(frame.translation, pose.act(corner), atol=1e-12)
    # right sole corners span the Lp x lp rectangle on the ground at the origin
    corners = np.array([robot.zero_pose_world[f"r_sole_{n}"][:3, 3] for n in CORNER_NAMES])
    assert np.allclose(np.ptp(corners, axis=0), [robot.config.foot_length,
                                                 robot.config.foot_width, 0.0])
