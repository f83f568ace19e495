"""The stride problem: its variables, and the straight gait as the stride of wz = vy = 0."""

import numpy as np
import pytest

from spejbl_gait_planner.errors import RequestError
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.gait.parameters import PARAMETER_COUNT
from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.nlp.parametrisation import initial_variables, parameter_bounds
from spejbl_gait_planner.nlp.problem import build_problem
from spejbl_gait_planner.nlp.stride_parametrisation import (HALF_STEP_VARIABLES,
                                                            StrideParametrisation, YAW_INDEX)
from spejbl_gait_planner.nlp.stride_problem import build_stride_problem
from spejbl_gait_planner.options import GaitOptions

from helpers import spejbl


@pytest.mark.parametrize("bounds", [None, (0.3, 0.8)])
def test_the_stride_of_a_straight_half_step_is_the_straight_problem(bounds):
    """Both half steps equal the straight one: the same J, rows, vx = d / Ts and vy = 0."""
    robot = spejbl()
    options = GaitOptions().with_step_duration_bounds(bounds)
    x = initial_variables(robot, options)
    rng = np.random.default_rng(4)
    x[:36] += rng.normal(scale=0.02, size=36)
    x[38] = 0.03  # a toe-out: the straight gait travels along the soles' mean heading
    straight = build_problem(robot, options, x)
    stride = build_stride_problem(robot, options, TurningCommand(), x)
    y = stride.parametrisation.initial(x)
    assert stride.cost(y) * stride.cost_scale == straight.cost(x) * straight.cost_scale
    rows, straight_rows = stride.inequalities(y), straight.inequalities(x)
    for name, part in straight.family_slices().items():
        for stance in ("right", "left"):
            assert np.array_equal(rows[stride.family_slices()[f"{name} ({stance} stance)"]],
                                  straight_rows[part]), name
    twist = stride.evaluate(y).stride.twist
    assert twist[0] == pytest.approx(straight.evaluate(x).half_step.velocity, rel=1e-14)
    assert abs(twist[1]) < 1e-15 and twist[2] == 0.0
    assert np.abs(stride.equalities(y)).max() < 1e-14  # vy = 0: the only row (vx free)


def test_the_variables_hold_two_half_steps_a_shared_toe_out_and_ts():
    robot = spejbl()
    options = GaitOptions().with_step_duration_bounds((0.3, 0.8))
    command = TurningCommand(turn_rate=0.4)
    parametrisation = StrideParametrisation(robot, options, command)
    assert parametrisation.variable_count == 2 * HALF_STEP_VARIABLES + 2
    lower, upper = parameter_bounds(robot)
    right = np.clip(initial_parameters(robot, options).to_vector(), lower + 0.02, upper - 0.02)
    left = right + 0.01
    x = parametrisation.from_half_steps(right, left, 0.5)
    assert x[YAW_INDEX] == pytest.approx(0.5 * (right[38] + left[38]))
    first, second, duration = parametrisation.split(x)
    assert duration == 0.5
    assert first.pose.swing_foot_yaw == pytest.approx(x[YAW_INDEX] - 0.4 * 0.5)
    assert second.pose.swing_foot_yaw == pytest.approx(x[YAW_INDEX] + 0.4 * 0.5)
    keep = np.r_[0:38, 39:PARAMETER_COUNT]
    assert np.array_equal(first.to_vector()[keep], right[keep])
    assert np.array_equal(second.to_vector()[keep], left[keep])
    # d pose / dx: every pose an affine map of x, the yaw following psi and Ts
    for stance, pose_map in enumerate(parametrisation.pose_maps):
        for k in range(x.size):
            moved = x.copy()
            moved[k] += 1e-3
            difference = (parametrisation.split(moved)[stance].pose.as_array()
                          - parametrisation.split(x)[stance].pose.as_array()) / 1e-3
            assert np.allclose(difference, pose_map[:, k], atol=1e-12), (stance, k)
    with pytest.raises(ValueError, match="expected 86 stride variables"):
        parametrisation.split(x[:-1])


def test_a_half_step_start_is_taken_for_both_half_steps_and_the_guess_is_in_bounds():
    robot, options = spejbl(), GaitOptions()
    parametrisation = StrideParametrisation(robot, options, TurningCommand(turn_rate=0.3))
    x = parametrisation.initial()
    assert np.all(parametrisation.lower <= x) and np.all(x <= parametrisation.upper)
    assert np.array_equal(x[:HALF_STEP_VARIABLES], x[HALF_STEP_VARIABLES:YAW_INDEX])
    with pytest.raises(ValueError, match="expected 85 stride variables"):
        parametrisation.initial(np.zeros(12))


def test_violations_name_the_family_and_the_half_step():
    robot, options = spejbl(), GaitOptions()
    problem = build_stride_problem(robot, options, TurningCommand(lateral_velocity=0.05))
    x = problem.parametrisation.initial()
    names = dict(problem.violations(x))
    assert "stride_velocity" in names  # the guess goes straight ahead, vy is 0.05
    assert all(name == "stride_velocity" or name.endswith((" (right stance)", " (left stance)"))
               for name in names)


def test_a_turn_rate_beyond_the_swing_foot_yaw_range_is_refused():
    from spejbl_gait_planner.solve.stride_solver import check_turn_rate

    options = GaitOptions().with_step_duration_bounds((0.3, 0.8))
    check_turn_rate(spejbl(), options, TurningCommand(turn_rate=0.7))
    with pytest.raises(RequestError, match="turn_rate.*0.8 s"):
        check_turn_rate(spejbl(), options, TurningCommand(turn_rate=0.8))
