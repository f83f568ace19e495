"""The standing pose: soles flat side by side, CoM over the soles' centre, mirror-symmetric."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pinocchio as pin
import pytest
from helpers import spejbl
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.robot.double_support import contact_rule, double_support_dynamics
from spejbl_gait_planner.resources import config_file
from spejbl_gait_planner.robot.frames import invert, mirror_transform
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import CORNER_NAMES
from spejbl_gait_planner.robot.standing import (StandingPoseError, standing_pose,
                                                standing_pose_for_gait)
from spejbl_gait_planner.solve.solver import solve

PROFILES = ('gait.yaml', 'gait_robot.yaml')


@functools.lru_cache(maxsize=2)
def cycle(profile: str):
    """Return the solved cyclic gait of a gait file (options, solution)."""
    options = load_gait_options(config_file(profile))
    return options, solve(spejbl(), options)


@pytest.fixture(scope='module', params=PROFILES)
def standing(request):
    """Stand for the solved cyclic gait of each packaged gait file."""
    options, solution = cycle(request.param)
    return solution, standing_pose_for_gait(spejbl(), solution.half_step.parameters.pose,
                                            options.constraints)


def test_both_soles_are_flat_on_the_ground_side_by_side(standing) -> None:
    solution, pose = standing
    robot = spejbl()
    names = ['r_sole', 'l_sole'] + [f'{sole}_{corner}' for sole in ('r_sole', 'l_sole')
                                    for corner in CORNER_NAMES]
    placements = frame_placements(robot, pose.q, names + ['pelvis'])
    for name in names:
        assert abs(placements[name][2, 3]) < 1e-12, name
    for sole in ('r_sole', 'l_sole'):  # flat: the sole's z axis is vertical, no yaw
        np.testing.assert_allclose(placements[sole][:3, :3], np.eye(3), atol=1e-12)
    offset = solution.half_step.parameters.pose.swing_foot_y
    np.testing.assert_allclose(placements['l_sole'][:3, 3], [0.0, offset, 0.0], atol=1e-12)
    np.testing.assert_allclose(placements['pelvis'][2, 3],
                               solution.half_step.parameters.pose.pelvis_z, atol=1e-12)
    assert np.all(pose.q >= robot.limits.lower) and np.all(pose.q <= robot.limits.upper)


def _independent_com(q: np.ndarray) -> np.ndarray:
    """Mass-weighted mean of the bodies' CoMs placed by forward kinematics."""
    robot = spejbl()
    data = robot.new_data()
    pin.forwardKinematics(robot.model, data, robot.pin_configuration(q))
    total, moment = 0.0, np.zeros(3)
    for joint, inertia in enumerate(robot.model.inertias):
        moment += inertia.mass * data.oMi[joint].act(inertia.lever)
        total += inertia.mass
    return moment / total


def _hull_margin(points: np.ndarray, point: np.ndarray) -> float:
    """Distance of ``point`` to the nearest hull edge, the hull found by brute force."""
    distances = []
    for a, b in itertools.permutations(points, 2):
        edge = b - a
        if np.linalg.norm(edge) < 1e-9:
            continue
        sides = [edge[0] * (c - a)[1] - edge[1] * (c - a)[0] for c in points]
        if min(sides) >= -1e-12:  # every point on the left: a hull edge (a -> b)
            s = np.clip(np.dot(point - a, edge) / np.dot(edge, edge), 0.0, 1.0)
            distances.append(np.linalg.norm(point - (a + s * edge)))
            inside = edge[0] * (point - a)[1] - edge[1] * (point - a)[0] > 0
            assert inside, 'the CoM projection lies outside the support polygon'
    return min(distances)


def test_com_margin_is_positive_and_equals_an_independent_computation(standing) -> None:
    solution, pose = standing
    robot = spejbl()
    com = _independent_com(pose.q)
    np.testing.assert_allclose(pose.com, com, atol=1e-12)
    corners = []
    for sole in ('r_sole', 'l_sole'):
        frame = frame_placements(robot, pose.q, [sole])[sole]
        half = 0.5 * robot.config.foot_width
        for x, y in ((0.0, half), (0.0, -half), (-robot.config.foot_length, -half),
                     (-robot.config.foot_length, half)):
            corners.append((frame @ np.array([x, y, 0.0, 1.0]))[:2])
    margin = _hull_margin(np.array(corners), com[:2])
    assert pose.com_margin > 0.0
    assert pose.com_margin == pytest.approx(margin, abs=1e-12)
    # side by side with toes aligned, the CoM over the middle: the margin is half the sole
    # length or half the polygon's width, whichever is smaller
    offset = solution.half_step.parameters.pose.swing_foot_y
    expected = min(0.5 * robot.config.foot_length, 0.5 * (offset + robot.config.foot_width))
    assert pose.com_margin == pytest.approx(expected, abs=1e-9)


def test_the_standing_pose_is_its_own_mirror_image(standing) -> None:
    _, pose = standing
    robot = spejbl()
    np.testing.assert_allclose(robot.exchange @ pose.q, pose.q, atol=1e-12)
    placements = frame_placements(robot, pose.q, ['pelvis', 'l_sole'])
    from_left = mirror_transform(invert(placements['l_sole']) @ placements['pelvis'])
    np.testing.assert_allclose(from_left, placements['pelvis'], atol=1e-12)
    assert pose.com[1] == pytest.approx(0.5 * pose.pose.swing_foot_y, abs=1e-12)


def test_impossible_standing_requests_name_the_constraint() -> None:
    robot = spejbl()
    with pytest.raises(StandingPoseError, match='standing pose: leg reach') as error:
        standing_pose(robot, 1.0, 0.23, 0.0)  # feet 1 m apart
    assert error.value.constraint == 'leg reach'
    with pytest.raises(StandingPoseError, match='sole overlap'):
        standing_pose(robot, 0.08, 0.23, 0.0)
    with pytest.raises(StandingPoseError, match='CoM margin'):
        standing_pose(robot, 0.12, 0.23, 0.0, min_com_margin=0.2)
    with pytest.raises(StandingPoseError, match='pelvis height'):
        standing_pose(robot, 0.12, float('nan'), 0.0)
    with pytest.raises(StandingPoseError, match='leg reach'):
        standing_pose(robot, 0.12, 0.40, 0.0)  # hips too high for the legs
    options, solution = cycle('gait.yaml')
    wide_legs = options.constraints.__class__(leg_gap=0.2)
    with pytest.raises(StandingPoseError, match='leg gap'):
        standing_pose_for_gait(robot, solution.half_step.parameters.pose, wide_legs)
    wide_feet = options.constraints.__class__(double_support_foot_gap=0.1)
    with pytest.raises(StandingPoseError, match='foot gap'):
        standing_pose_for_gait(robot, solution.half_step.parameters.pose, wide_feet)


def test_the_robot_can_hold_the_standing_pose(standing) -> None:
    """Statically: both feet's wrenches admissible, torques within the limits, weight held."""
    solution, pose = standing
    robot = spejbl()
    options = solution.options
    zero = np.zeros(12)
    held = double_support_dynamics(robot, pose.q, zero, zero,
                                   contact_rule(robot, options.constraints), strict=True)
    assert held.feasible[0] and held.margins()['torque'] > 0.5
    assert held.normal_forces.sum() == pytest.approx(robot.weight, rel=1e-12)
