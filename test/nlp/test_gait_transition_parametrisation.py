"""The gait transition's half step: its fixed boundary states and its exact derivatives."""

import numpy as np
import pytest

from spejbl_gait_planner.nlp.costs.criterion import FixedLengthCriterion
from spejbl_gait_planner.nlp.gait_transition_parametrisation import (
    GaitTransitionParametrisation)
from spejbl_gait_planner.nlp.stride_terms import stride_families
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.solve.transition_solver import transition_problem

from helpers import spejbl
from stride_helpers import COMMANDS, neighbour_strides


@pytest.fixture(scope="module")
def parametrisation():
    first, second = neighbour_strides()
    return GaitTransitionParametrisation(spejbl(), first.stride, second.stride)


def test_the_half_step_starts_on_gait_a_and_ends_on_gait_b_for_any_knots(parametrisation):
    generator = np.random.default_rng(3)
    start, end = parametrisation.start, parametrisation.end
    for _ in range(3):
        x = parametrisation.initial() + generator.normal(0.0, 0.05, 24)
        step = parametrisation.half_step(x)
        assert parametrisation.residual(spejbl(), step) <= 1e-12
        q, dq, _ = step.sample(np.array([0.0, step.duration]))
        np.testing.assert_allclose(q[0], start.q_initial, atol=1e-12)
        np.testing.assert_allclose(dq[1], end.dq_before_impact, atol=1e-12)
        assert step.impact is end.impact  # B's own impact follows


def test_the_duration_is_the_mean_and_the_stance_is_checked():
    first, second = neighbour_strides()
    left = GaitTransitionParametrisation(spejbl(), first.stride, second.stride, stance=1)
    assert left.duration == pytest.approx(0.5 * (first.stride.duration
                                                 + second.stride.duration))
    assert left.start is first.stride.half_steps[1]
    with pytest.raises(ValueError, match="stance must be 0"):
        GaitTransitionParametrisation(spejbl(), first.stride, second.stride, stance=2)
    with pytest.raises(ValueError, match="got 0.0"):
        GaitTransitionParametrisation(spejbl(), first.stride, second.stride, duration=0.0)


def _central_differences(problem, x, step=1e-6):
    gradient = np.empty(x.size)
    jacobian = np.empty((problem.inequalities(x).size, x.size))
    for k in range(x.size):
        plus, minus = x.copy(), x.copy()
        plus[k] += step
        minus[k] -= step
        gradient[k] = (problem.cost(plus) - problem.cost(minus)) / (2 * step)
        jacobian[:, k] = (problem.inequalities(plus) - problem.inequalities(minus)) / (2 * step)
    return gradient, jacobian


def _relative(exact, reference):
    return np.linalg.norm(exact - reference) / max(np.linalg.norm(reference), 1e-12)


def test_the_exact_jacobians_match_central_differences(parametrisation):
    """Every family's rows and the cost, away from the start."""
    options = GaitOptions().with_overrides(step_duration=parametrisation.duration)
    x = parametrisation.initial() + np.random.default_rng(5).normal(0.0, 0.02, 24)
    problem = transition_problem(spejbl(), options, parametrisation,
                                 lambda scale: FixedLengthCriterion(0.17, scale),
                                 stride_families(options, COMMANDS[0]), x)
    assert problem.exact
    gradient, jacobian, _ = problem.jacobians(x)
    reference = _central_differences(problem, x)
    assert _relative(gradient, reference[0]) <= 1e-6
    failing, moving = {}, set()
    for name, rows in problem.family_slices().items():
        if np.abs(reference[1][rows]).max() == 0.0:  # fixed by the two gaits (the impact)
            assert np.abs(jacobian[rows]).max() == 0.0, name
            continue
        moving.add(name)
        error = _relative(jacobian[rows], reference[1][rows])
        if not error <= 1e-5:
            failing[name] = error
    assert not failing, failing
    assert {"torque", "clearance", "cop", "leg_collision"} <= moving
