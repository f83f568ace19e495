"""A solved transition between two neighbouring gaits: verified, on both gaits' states."""

import numpy as np
import pytest

from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.solve.gait_transition_solver import (solve_gait_transition,
                                                              transition_command,
                                                              transition_length)
from spejbl_gait_planner.solve.stride_verification import half_step_residual

from helpers import spejbl
from stride_helpers import COMMANDS, neighbour_strides


@pytest.fixture(scope="module")
def both_ways():
    first, second = neighbour_strides()
    options = GaitOptions()
    forward = solve_gait_transition(spejbl(), options, first.stride, second.stride, COMMANDS)
    back = solve_gait_transition(spejbl(), options, second.stride, first.stride,
                                 COMMANDS[::-1])
    return forward, back


def test_transitions_both_ways_are_verified_and_meet_their_gaits_to_1e_9(both_ways):
    first, second = neighbour_strides()
    for solution, (a, b) in zip(both_ways, ((first, second), (second, first))):
        assert solution.report.feasible, solution.report.verdict()
        step = solution.half_step
        q, dq, _ = step.sample(np.array([0.0, step.duration]))
        start, end = a.stride.half_steps[0], b.stride.half_steps[0]
        assert np.abs(q[0] - start.q_initial).max() <= 1e-9
        assert np.abs(dq[0] - start.dq_initial).max() <= 1e-9
        assert np.abs(q[1] - end.q_final).max() <= 1e-9
        assert np.abs(dq[1] - end.dq_before_impact).max() <= 1e-9
        # the landing is B's: left sole flat on the ground and at rest after B's impact
        assert half_step_residual(spejbl(), step) <= 1e-9
        # every inequality family of the strides' half steps holds on the dense grid
        assert set(solution.report.margins) == set(a.report.half_steps[0].margins)


def test_the_transition_costs_about_what_its_two_gaits_cost(both_ways):
    first, second = neighbour_strides()
    low, high = sorted((first.report.cost, second.report.cost))
    for solution in both_ways:
        assert 0.8 * low <= solution.cost <= 1.25 * high


def test_a_neighbouring_start_gives_the_same_transition(both_ways):
    first, second = neighbour_strides()
    forward = both_ways[0]
    again = solve_gait_transition(spejbl(), GaitOptions(), first.stride, second.stride,
                                  COMMANDS, x0=forward.x + 1e-3)
    assert again.report.feasible
    assert again.cost == pytest.approx(forward.cost, rel=1e-4)


def test_the_cost_length_and_the_families_follow_the_two_gaits():
    first, second = neighbour_strides()
    length = transition_length(first.stride, second.stride)
    assert length == pytest.approx(0.25 * (first.stride.path_length
                                           + second.stride.path_length))
    assert transition_command(COMMANDS[0], TurningCommand(0.0)).forward_velocity == 0.0
    assert transition_command(*COMMANDS).forward_velocity is None
