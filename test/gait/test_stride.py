"""The stride: two half steps that close the cycle on each other, its turn and its speed."""

import dataclasses
import math

import numpy as np
import pytest

from spejbl_gait_planner.errors import RequestError
from spejbl_gait_planner.gait import planar
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.gait.parameters import GaitParameters
from spejbl_gait_planner.gait.stride import build_stride, TurningCommand
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.kinematics import frame_placements

from helpers import random_double_support_poses, spejbl

DURATION = 0.58


def _parameters(pose, seed):
    """Return the initial walk's knots, slightly perturbed, with another pose."""
    base = initial_parameters(spejbl(), GaitOptions())
    rng = np.random.default_rng(seed)
    return GaitParameters(q_int1=base.q_int1 + rng.normal(scale=0.02, size=12),
                          q_int2=base.q_int2 + rng.normal(scale=0.02, size=12),
                          dq_minus=base.dq_minus + rng.normal(scale=0.05, size=12), pose=pose)


def test_a_stride_of_two_equal_half_steps_is_the_straight_gait():
    robot = spejbl()
    parameters = _parameters(random_double_support_poses(1, 3)[0], 3)
    cyclic = build_half_step(robot, parameters, DURATION)
    stride = build_stride(robot, parameters, parameters, DURATION)
    for step in stride.half_steps:
        for name in ("q_initial", "q_final", "dq_initial", "knots", "step"):
            assert np.array_equal(getattr(step, name), getattr(cyclic, name)), name
        assert np.array_equal(step.impact.dq_after, cyclic.impact.dq_after)


@pytest.mark.parametrize("seed", range(4))
def test_the_half_steps_join_each_other_through_the_leg_exchange(seed):
    robot, exchange = spejbl(), spejbl().exchange
    poses = random_double_support_poses(2, seed)
    right, left = build_stride(robot, _parameters(poses[0], seed), _parameters(poses[1], seed),
                               DURATION).half_steps
    assert np.allclose(right.q_final, exchange @ left.q_initial, atol=1e-14)
    assert np.allclose(left.q_final, exchange @ right.q_initial, atol=1e-14)
    assert np.allclose(left.dq_initial, exchange @ right.impact.dq_after, atol=1e-14)
    assert np.allclose(right.dq_initial, exchange @ left.impact.dq_after, atol=1e-14)
    # each new stance sole lands where the other half step's pose puts the old one
    for step, other in ((right, poses[1]), (left, poses[0])):
        sole = planar.planar_pose(step.step)  # the mirror image of the other's sole, inverted
        c, s = math.cos(other.swing_foot_yaw), math.sin(other.swing_foot_yaw)
        inverse = [-(c * other.swing_foot_x + s * other.swing_foot_y),
                   s * other.swing_foot_x - c * other.swing_foot_y, -other.swing_foot_yaw]
        assert np.allclose(sole, planar.mirror_pose(np.array(inverse)), atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_a_stride_turns_by_the_difference_of_its_swing_foot_yaws(seed):
    robot = spejbl()
    poses = random_double_support_poses(2, seed)
    stride = build_stride(robot, _parameters(poses[0], seed), _parameters(poses[1], seed),
                          DURATION)
    assert stride.heading_change == pytest.approx(
        poses[1].swing_foot_yaw - poses[0].swing_foot_yaw, abs=1e-9)


def test_a_straight_gait_moves_along_the_mean_heading_of_its_soles():
    """Mirrored half steps with a toe-out: vy = 0, vx = d / Ts, the path is 2 d."""
    robot = spejbl()
    pose = dataclasses.replace(random_double_support_poses(1, 5)[0], swing_foot_yaw=0.12)
    parameters = _parameters(pose, 5)
    stride = build_stride(robot, parameters, parameters, DURATION)
    cyclic = build_half_step(robot, parameters, DURATION)
    assert stride.heading_change == pytest.approx(0.0, abs=1e-15)
    assert np.allclose(stride.twist, [cyclic.velocity, 0.0, 0.0], atol=1e-15)
    assert stride.path_length == pytest.approx(2 * cyclic.step_length, rel=1e-14)


@pytest.mark.parametrize("seed", range(3))
def test_the_robot_frame_moves_by_the_constant_twist_over_a_stride(seed):
    """The frame at the pelvis (from forward kinematics) with the soles' mean heading.

    Its pose at the next right-stance double support, T_R X (T_R the right sole's
    displacement, X the frame in r_sole), is where the constant twist takes it: X exp(arc).
    """
    robot = spejbl()
    poses = random_double_support_poses(2, seed)
    stride = build_stride(robot, _parameters(poses[0], seed), _parameters(poses[1], seed),
                          DURATION)
    right = stride.half_steps[0]
    placements = frame_placements(robot, right.q_initial, ["pelvis", "l_sole"])
    frame = np.array([placements["pelvis"][0, 3], placements["pelvis"][1, 3],
                      0.5 * planar.planar_pose(placements["l_sole"])[2]])
    assert np.allclose(frame, stride.reference_frame, atol=1e-9)
    moved = planar.compose(stride.sole_displacement, frame)[0]
    by_twist = planar.compose(frame, planar.exp(2 * DURATION * stride.twist))[0]
    assert np.allclose(moved, by_twist, atol=1e-12)
    assert stride.twist[2] * 2 * DURATION == pytest.approx(stride.heading_change, abs=1e-15)


def test_a_turning_command_names_what_is_wrong():
    with pytest.raises(RequestError, match="forward_velocity"):
        TurningCommand(forward_velocity=-0.1)
    with pytest.raises(RequestError, match="turn_rate"):
        TurningCommand(turn_rate=float("nan"))
    with pytest.raises(RequestError, match="lateral_velocity"):
        TurningCommand(lateral_velocity=float("inf"))
    assert TurningCommand(forward_velocity=0.0, turn_rate=0.3).in_place
    assert not TurningCommand(forward_velocity=0.0, lateral_velocity=0.1).in_place
    assert not TurningCommand(turn_rate=0.3).in_place  # vx free
    assert TurningCommand(turn_rate=0.5).swing_yaws(0.6) == pytest.approx((-0.3, 0.3))
