"""Exact derivatives of a stride against central finite differences, row block by row block.

The candidates are seeded perturbations of the straight gait's initial walk, taken for both
half steps of a stride that turns, side-steps and moves at a commanded vx; the poses stay
reachable. Every inequality family of the straight gait is checked on both half steps, with
the equality rows (the stride's velocity) and the criterion, with Ts fixed and free, and the
hardware families on the hardware profile. The bounds are those of test_derivatives.
"""

import numpy as np
import pytest

from spejbl_gait_planner.gait.stride import TurningCommand
from spejbl_gait_planner.nlp.constraints.paper import default_families
from spejbl_gait_planner.nlp.stride_parametrisation import HALF_STEP_VARIABLES, YAW_INDEX
from spejbl_gait_planner.nlp.stride_problem import build_stride_problem, row_name
from spejbl_gait_planner.options import GaitOptions, load_gait_options
from spejbl_gait_planner.resources import config_file

from helpers import spejbl

STEP = 1e-6
DEFAULT_BOUND = 1e-6
#: As in test_derivatives: the old stance foot's velocity after impact is close to the
#: impact solver's round-off; its Ts column (a tiny number) is noisier still.
BOUNDS = {"lift_off": 5e-6}
COLUMN_BOUNDS = {"lift_off": 1e-4}
COMMAND = TurningCommand(forward_velocity=0.3, lateral_velocity=0.05, turn_rate=0.3)


def _comparison(options, command, seed):
    problem = build_stride_problem(spejbl(), options.with_solver(gradient="exact"), command)
    x = problem.parametrisation.initial()
    rng = np.random.default_rng(seed)
    knots = np.arange(x.size) % HALF_STEP_VARIABLES < 36
    knots[2 * HALF_STEP_VARIABLES:] = False
    x[knots] += rng.normal(scale=0.02, size=knots.sum())
    x[YAW_INDEX] += 0.02
    if problem.parametrisation.duration is None:
        x[-1] = 0.55
    exact = problem.jacobians(x)
    count = problem.variable_count
    reference = (np.empty(count), np.empty((exact[1].shape[0], count)),
                 np.empty((exact[2].shape[0], count)))
    for k in range(count):
        plus, minus = x.copy(), x.copy()
        plus[k] += STEP
        minus[k] -= STEP
        reference[0][k] = (problem.cost(plus) - problem.cost(minus)) / (2 * STEP)
        rows = problem.inequalities(plus) - problem.inequalities(minus)
        reference[1][:, k] = rows / (2 * STEP)
        reference[2][:, k] = (problem.equalities(plus) - problem.equalities(minus)) / (2 * STEP)
    return problem, x, exact, reference


def _relative(exact, reference):
    return np.linalg.norm(exact - reference) / max(np.linalg.norm(reference), 1e-12)


def _failing(problem, exact, reference, duration_column):
    failing = {}
    for (family, stance), part in zip(problem.blocks, problem.family_slices().values()):
        errors = [_relative(exact[1][part], reference[1][part])]
        if duration_column:
            errors.append(_relative(exact[1][part, -1], reference[1][part, -1])
                          * DEFAULT_BOUND / COLUMN_BOUNDS.get(family.name, DEFAULT_BOUND))
        if not max(errors) <= BOUNDS.get(family.name, DEFAULT_BOUND):
            failing[row_name(family, stance)] = errors
    return failing


@pytest.fixture(scope="module", params=[11, 12])
def fixed_duration(request):
    return _comparison(GaitOptions(), COMMAND, request.param)


@pytest.fixture(scope="module", params=[13])
def free_duration(request):
    options = GaitOptions().with_step_duration_bounds((0.3, 0.8))
    return _comparison(options, COMMAND, request.param)


def test_every_family_on_both_half_steps_matches_central_differences(fixed_duration):
    problem, _, exact, reference = fixed_duration
    assert not _failing(problem, exact, reference, False)
    names = {family.name for family, _ in problem.blocks}
    assert names == {family.name for family in default_families()}


def test_the_criterion_and_the_velocity_rows_match_central_differences(fixed_duration):
    _, _, exact, reference = fixed_duration
    assert _relative(exact[0], reference[0]) <= DEFAULT_BOUND
    assert exact[2].shape[0] == 2  # vx and vy
    assert _relative(exact[2], reference[2]) <= DEFAULT_BOUND


def test_the_duration_column_matches_central_differences(free_duration):
    """Ts moves the grid, the cost weights and the commanded yaws (hence the knots)."""
    problem, _, exact, reference = free_duration
    assert problem.variable_count == 2 * HALF_STEP_VARIABLES + 2
    assert not _failing(problem, exact, reference, True)
    assert _relative(exact[0], reference[0]) <= DEFAULT_BOUND
    assert _relative(exact[0][-1:], reference[0][-1:]) <= DEFAULT_BOUND
    assert _relative(exact[2], reference[2]) <= DEFAULT_BOUND


def test_the_hardware_families_of_a_stride_match_central_differences():
    options = load_gait_options(config_file("gait_robot.yaml")).with_step_duration_bounds(
        (0.3, 0.8))
    problem, _, exact, reference = _comparison(options, COMMAND, 14)
    assert {"landing_angular_velocity", "landing_vertical_speed", "torso_attitude",
            "post_impact_joint_speed"} <= {family.name for family, _ in problem.blocks}
    assert not _failing(problem, exact, reference, True)


def test_the_in_place_criterion_per_time_matches_central_differences():
    """Stepping in place: J = sum of the integrals / (2 Ts), no vx row, no forward rows."""
    options = GaitOptions().with_step_duration_bounds((0.3, 0.8))
    command = TurningCommand(forward_velocity=0.0, turn_rate=0.3)
    problem, _, exact, reference = _comparison(options, command, 15)
    assert problem.cost_term.per_time and problem.cost_term.unit == "N^2 m^2"
    assert "forward_progress" not in {family.name for family, _ in problem.blocks}
    assert not _failing(problem, exact, reference, True)
    assert _relative(exact[0], reference[0]) <= DEFAULT_BOUND
    assert _relative(exact[2], reference[2]) <= DEFAULT_BOUND


def test_selected_rows_equal_the_full_jacobian(fixed_duration):
    problem, x, exact, _ = fixed_duration
    rows = np.sort(np.random.default_rng(3).choice(exact[1].shape[0], 600, replace=False))
    rows = np.unique(np.concatenate([rows, np.arange(20), [exact[1].shape[0] - 1]]))
    assert np.allclose(problem.inequality_jacobian(x, rows), exact[1][rows], rtol=0,
                       atol=1e-12 * np.abs(exact[1]).max())
