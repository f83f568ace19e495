"""A deterministic initial walk for the optimiser.

The SQP converges from a guess that is already a plausible walk: a symmetric double-support
pose (left foot behind, pelvis above the ankles' midpoint), intermediate configurations that
lift the swing foot and bring it forward while the pelvis moves forward uniformly, and
q_dot^- the slope of the last third of that motion. The same options always give the same
guess.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.robot.frames import homogeneous, invert, mirror_transform
from spejbl_gait_planner.robot.kinematics import DoubleSupportPose, whole_body_configuration
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.gait.parameters import GaitParameters


def initial_pose(robot: RobotModel, options: GaitOptions) -> DoubleSupportPose:
    """Symmetric double-support pose: left foot behind, pelvis above the ankles' midpoint."""
    guess = options.initial_guess
    ankle_x = robot.zero_pose_world["r_ankle"][0, 3]
    return DoubleSupportPose(
        swing_foot_x=-guess.step_length, swing_foot_y=robot.config.d7, swing_foot_yaw=0.0,
        pelvis_x=ankle_x - 0.5 * guess.step_length, pelvis_y=0.5 * robot.config.d7,
        pelvis_z=guess.pelvis_height, pelvis_pitch=guess.pelvis_pitch)


def initial_parameters(robot: RobotModel, options: GaitOptions) -> GaitParameters:
    """Build the 43 parameters of a plausible walk.

    The pelvis moves forward uniformly from its initial to its final double-support pose
    and, at the intermediate knots, sways towards the stance foot; the swing sole is
    interpolated between its start (behind) and end (ahead) positions and lifted by
    ``foot_lift``; q_dot^- is the slope of the last spline segment.
    """
    pose = initial_pose(robot, options)
    pelvis_start = pose.pelvis_pose()
    sole_start = pose.swing_foot_pose()
    pelvis_end = mirror_transform(invert(sole_start) @ pelvis_start)
    sole_end = mirror_transform(invert(sole_start))
    lift = options.initial_guess.foot_lift
    knots = []
    for fraction in (1.0 / 3.0, 2.0 / 3.0):
        position = (1 - fraction) * pelvis_start[:3, 3] + fraction * pelvis_end[:3, 3]
        position[1] *= 1.0 - options.initial_guess.pelvis_sway  # lean over the stance foot
        pelvis = homogeneous(pin.rpy.rpyToMatrix(0.0, pose.pelvis_pitch, 0.0), position)
        sole_position = (1 - fraction) * sole_start[:3, 3] + fraction * sole_end[:3, 3]
        sole_position[2] += lift
        sole = homogeneous(np.eye(3), sole_position)
        knots.append(whole_body_configuration(robot, pelvis, sole, clamp=True))
    q_final = robot.exchange @ whole_body_configuration(robot, pelvis_start, sole_start)
    duration = options.step_duration
    dq_minus = (q_final - knots[1]) / (duration / 3.0)
    dq_minus = np.clip(dq_minus, -0.8 * robot.limits.velocity, 0.8 * robot.limits.velocity)
    return GaitParameters(q_int1=knots[0], q_int2=knots[1], dq_minus=dq_minus, pose=pose)
