"""Solved strides: a turn, a side step, stepping in place, and the straight gait as wz -> 0.

Each solved stride is checked by the dense verification (both half steps with every family
of the straight gait, on 1 kHz grids) and, independently of the optimiser, by its
periodicity after a stride (the splines' end states, the impact solved anew) and by its
heading change from the forward kinematics of the landing configurations.
"""

import dataclasses

import numpy as np
import pytest

from spejbl_gait_planner.gait.stride import Stride, TurningCommand
from spejbl_gait_planner.nlp.constraints.paper import default_families
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.solve.solver import solve
from spejbl_gait_planner.solve.stride_solver import solve_stride
from spejbl_gait_planner.solve.stride_verification import heading_change, periodic_residual

from helpers import spejbl

TURN_RATE = 0.3


@pytest.fixture(scope="module")
def turning():
    return solve_stride(spejbl(), GaitOptions(), TurningCommand(turn_rate=TURN_RATE))


@pytest.fixture(scope="module")
def straight():
    return solve(spejbl(), GaitOptions())


def test_a_turning_stride_is_verified_and_turns_by_twice_wz_ts(turning):
    report, duration = turning.report, turning.stride.duration
    assert turning.success, report.verdict()
    assert abs(heading_change(spejbl(), turning.stride) - 2 * TURN_RATE * duration) <= 1e-9
    assert report.heading_error <= 1e-9
    assert report.twist[2] == pytest.approx(TURN_RATE, abs=1e-12)
    assert abs(report.twist[1]) <= 1e-5  # vy = 0 commanded
    assert report.twist[0] > 0.1 and report.cost_unit == "N^2 m s"


def test_a_turning_stride_is_periodic_after_two_half_steps(turning):
    assert periodic_residual(spejbl(), turning.stride) <= 1e-9


def test_both_half_steps_hold_every_constraint_of_the_straight_gait(turning):
    """Including the swing-leg collision rows on the inner side of the turn (left stance)."""
    names = {family.name for family in default_families()}
    for report in turning.report.half_steps:
        assert report.feasible, report.verdict()
        assert set(report.margins) == names
        for name in ("leg_collision", "double_support_foot_gap", "clearance"):
            assert report.margins[name] >= -report.tolerances[name], name


def test_a_broken_join_is_not_periodic(turning):
    """The left-stance half step starts 1e-3 rad/s off E q_dot^+ of the right stance's impact."""
    right, left = turning.stride.half_steps
    offset = np.zeros((6, 12))
    offset[4, 0] = 1e-3  # knot row 4: the start velocity
    broken = dataclasses.replace(left, knots=left.knots + offset)
    assert periodic_residual(spejbl(), Stride(turning.stride.duration, (right, broken))) \
        == pytest.approx(1e-3, rel=1e-6)


def test_as_wz_tends_to_zero_the_stride_tends_to_the_straight_gait(straight):
    """J(0) is the straight gait's; J(wz) - J(0) shrinks with wz (about linearly)."""
    robot, options = spejbl(), GaitOptions()
    costs, speeds = {}, {}
    for rate in (0.0, 0.04, 0.02, 0.01):
        solution = solve_stride(robot, options, TurningCommand(turn_rate=rate), x0=straight.x)
        costs[rate], speeds[rate] = solution.report.cost, solution.report.twist[0]
    reference = straight.report.cost
    assert costs[0.0] == pytest.approx(reference, rel=1e-6)
    assert speeds[0.0] == pytest.approx(straight.half_step.velocity, rel=1e-4)
    gaps = [abs(costs[rate] - reference) for rate in (0.04, 0.02, 0.01)]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] <= 0.75 * gaps[1] and gaps[1] <= 0.75 * gaps[0]
    assert gaps[2] < 5e-3 * reference
    assert abs(speeds[0.01] - speeds[0.0]) < abs(speeds[0.04] - speeds[0.0]) + 1e-12


def test_a_side_stepping_stride_moves_sideways_as_commanded():
    command = TurningCommand(lateral_velocity=0.05)
    solution = solve_stride(spejbl(), GaitOptions(), command)
    assert solution.success, solution.report.verdict()
    assert solution.report.twist[1] == pytest.approx(0.05, abs=1e-5)
    assert abs(solution.report.heading_change) <= 1e-9
    assert solution.report.periodic_residual <= 1e-9


def test_turning_in_place_is_normalised_by_time():
    command = TurningCommand(forward_velocity=0.0, turn_rate=TURN_RATE)
    solution = solve_stride(spejbl(), GaitOptions(), command)
    report = solution.report
    assert solution.success, report.verdict()
    assert report.cost_unit == "N^2 m^2" and np.isfinite(report.cost) and report.cost > 0
    assert np.abs(report.twist[:2]).max() <= 1e-5
    assert report.heading_error <= 1e-9
    assert "forward_progress" not in report.half_steps[0].margins
