"""Gait initiation and termination: from standing at rest onto the cycle, and back to rest."""

from __future__ import annotations

from pathlib import Path

from helpers import spejbl
import numpy as np
import pytest
from spejbl_gait_planner.errors import PlanningError
from spejbl_gait_planner.gait.standing_phases import SETTLE, shifted_pose, WEIGHT_SHIFT
from spejbl_gait_planner.walk.transitions import (INITIATION, LANDING_IMPACT, plan_initiation,
                                                  plan_termination, TERMINATION,
                                                  termination_terms, transition_options)
from spejbl_gait_planner.nlp.constraints.paper import constraint_terms
from spejbl_gait_planner.nlp.costs.criterion import FixedLengthCriterion
from spejbl_gait_planner.nlp.transition_parametrisation import (InitiationParametrisation,
                                                                TerminationParametrisation)
from spejbl_gait_planner.solve.transition_solver import transition_problem
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.solve.solver import solve

CONFIG = Path(__file__).resolve().parents[2] / "config"


@pytest.fixture(scope="module", params=["gait.yaml", "gait_robot.yaml"])
def planned(request):
    """Plan the cycle of a gait file, and its initiation and termination."""
    robot = spejbl()
    options = load_gait_options(CONFIG / request.param)
    cyclic = solve(robot, options)
    return (robot, options, cyclic, plan_initiation(robot, options, cyclic),
            plan_termination(robot, options, cyclic))


def test_the_initiation_starts_at_rest_where_the_weight_shift_ends(planned) -> None:
    robot, _, _, initiation, _ = planned
    q, dq, ddq = initiation.half_step.sample(np.array([0.0]))
    shift = initiation.double_support[0]
    assert [s.phase.name for s in initiation.double_support] == [WEIGHT_SHIFT]
    _, shifted = shifted_pose(robot, initiation.standing)
    np.testing.assert_allclose(q[0], shifted, atol=1e-9)
    np.testing.assert_allclose(q[0], shift.q[-1], atol=1e-9)
    np.testing.assert_allclose(shift.q[0], initiation.standing.q, atol=1e-9)
    assert np.abs(dq[0]).max() <= 1e-9 and np.abs(shift.dq[[0, -1]]).max() <= 1e-9
    assert np.abs(ddq[0]).max() <= 1e-9  # no torque jump where the weight shift ends
    np.testing.assert_allclose(shift.dynamics.normal_forces[-1, 1], 0.0, atol=1e-9)


def test_the_initiation_ends_in_the_cycles_pre_impact_state(planned) -> None:
    _, _, cyclic, initiation, _ = planned
    duration = initiation.half_step.duration
    q, dq, _ = initiation.half_step.sample(np.array([duration]))
    np.testing.assert_allclose(q[0], cyclic.half_step.q_final, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(dq[0], cyclic.half_step.dq_before_impact, rtol=0.0, atol=1e-9)
    # the swing sole leaves the ground: the motion is not the cycle's own half step
    assert np.abs(q[0] - initiation.half_step.q_initial).max() > 0.05


def test_the_termination_starts_after_the_cycles_impact_and_ends_at_rest_standing(
        planned) -> None:
    robot, _, cyclic, _, termination = planned
    half_step = termination.half_step
    q, dq, _ = half_step.sample(np.array([0.0, half_step.duration]))
    np.testing.assert_allclose(q[0], cyclic.half_step.q_initial, atol=1e-9)
    np.testing.assert_allclose(dq[0], cyclic.half_step.dq_initial, atol=1e-9)
    np.testing.assert_allclose(q[1], termination.standing.q, atol=1e-9)
    sole = frame_placements(robot, q[1], ["l_sole"])["l_sole"]
    np.testing.assert_allclose(sole, termination.standing.left_sole, atol=1e-9)
    settle = termination.double_support[0]
    assert [s.phase.name for s in termination.double_support] == [SETTLE]
    np.testing.assert_allclose(settle.dq[0], termination.impact.dq_after, atol=1e-9)
    np.testing.assert_allclose(settle.q[-1], termination.standing.q, atol=1e-9)
    assert np.abs(settle.dq[-1]).max() <= 1e-9
    assert np.abs(dq[1]).max() > 0.05  # it lands with a velocity: the impact is real
    assert termination.impact.kinetic_energy_after < termination.impact.kinetic_energy_before


def test_every_phase_is_verified_on_the_1khz_grid(planned) -> None:
    _, _, _, initiation, termination = planned
    for plan, names in ((initiation, [WEIGHT_SHIFT, INITIATION]),
                        (termination, [TERMINATION, LANDING_IMPACT, SETTLE])):
        assert [p.phase for p in plan.report.phases] == names
        assert plan.report.feasible
        report = plan.solution.report
        assert report.feasible and report.rate >= 1000.0
        assert np.diff(report.evaluation.times).max() <= 1e-3 + 1e-12
        assert report.cyclic_residual <= 1e-9  # the boundary conditions
        for samples in plan.double_support:
            assert np.diff(samples.times).max() <= 1e-3 + 1e-12
        assert plan.cost == pytest.approx(plan.report.phase(plan.name).cost)
        assert np.isfinite(plan.cost) and plan.cost > 0.0
        as_dict = plan.report.to_dict()
        assert set(as_dict["phases"]) == set(names) and as_dict["feasible"]


def test_the_termination_impact_keeps_both_feet_admissible(planned) -> None:
    _, _, _, _, termination = planned
    margins = termination.report.phase(LANDING_IMPACT).margins
    assert {"right impulse friction", "left impulse unilateral", "right impulse CoP"} <= set(
        margins)
    assert min(margins.values()) >= 0.0
    verified = termination.report.phase(TERMINATION).margins
    assert "lift_off" not in verified and "landing_impulse" in verified


def test_the_hardware_families_hold_in_the_transitions_of_the_hardware_profile(planned) -> None:
    _, options, _, initiation, termination = planned
    if options.constraints.max_torso_pitch is None:
        pytest.skip("the nominal profile enables no hardware family")
    for plan in (initiation, termination):
        margins = plan.report.phase(plan.name).margins
        assert {"torso_attitude", "post_impact_joint_speed"} <= set(margins)
        assert min(margins[name] for name in ("torso_attitude",
                                              "post_impact_joint_speed")) >= -1e-9


def test_standing_feet_a_metre_apart_name_the_phase_and_the_constraint(planned) -> None:
    robot, options, cyclic, _, _ = planned
    for planner in (plan_initiation, plan_termination):
        with pytest.raises(PlanningError, match=r"phase 'standing'.*leg reach"):
            planner(robot, options, cyclic, stance_width=1.0)


def test_a_far_too_short_initiation_names_the_phase_and_a_violated_constraint(planned) -> None:
    robot, options, cyclic, _, _ = planned
    hurried = options.with_solver(max_iterations=15)
    with pytest.raises(PlanningError, match=r"phase 'initiation'.*violated") as raised:
        plan_initiation(robot, hurried, cyclic, duration=0.15)
    assert raised.value.violations and all(isinstance(name, str)
                                           for name, _ in raised.value.violations)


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


@pytest.mark.parametrize("which", [INITIATION, TERMINATION])
def test_the_exact_transition_jacobians_match_central_differences(planned, which) -> None:
    """Every family's rows and the cost, at a point between the start and the optimum."""
    robot, options, cyclic, initiation, termination = planned
    plan = initiation if which == INITIATION else termination
    length = cyclic.half_step.step_length
    topts = transition_options(options, plan.half_step.duration)
    if which == INITIATION:
        parametrisation = InitiationParametrisation(robot, plan.half_step.q_initial,
                                                    cyclic.half_step, topts.step_duration)
        families = constraint_terms(topts)
    else:
        parametrisation = TerminationParametrisation(
            robot, cyclic.half_step, plan.standing.q, plan.standing.pose, options.constraints,
            cyclic.friction, topts.step_duration)
        families = termination_terms(topts)
    x = 0.5 * (parametrisation.initial() + plan.solution.x)
    problem = transition_problem(robot, topts, parametrisation,
                                 lambda scale: FixedLengthCriterion(length, scale), families, x)
    assert problem.exact and problem.variable_count == (12 if which == INITIATION else 36)
    gradient, jacobian, _ = problem.jacobians(x)
    reference = _central_differences(problem, x)
    assert _relative(gradient, reference[0]) <= 1e-6
    failing = {}
    for name, rows in problem.family_slices().items():
        if np.abs(reference[1][rows]).max() == 0.0:  # a constant of the cycle
            assert np.abs(jacobian[rows]).max() == 0.0, name
            continue
        error = _relative(jacobian[rows], reference[1][rows])
        if not error <= 1e-5:
            failing[name] = error
    assert not failing, failing
    moving = {name for name, rows in problem.family_slices().items()
              if np.abs(reference[1][rows]).max() > 0.0}
    assert {"torque", "clearance", "cop"} <= moving
    if which == TERMINATION:
        assert {"landing_impulse", "landing_impulse_cop", "settle_start_speed"} <= moving


def test_the_landing_model_equals_the_reference_impact(planned) -> None:
    """The optimiser's linear impact maps at the standing q: the reference to round-off."""
    robot, options, cyclic, _, termination = planned
    parametrisation = TerminationParametrisation(
        robot, cyclic.half_step, termination.standing.q, termination.standing.pose,
        options.constraints, cyclic.friction, termination.half_step.duration)
    generator = np.random.default_rng(7)
    for _ in range(3):
        dq, ddq = generator.normal(0.0, 2.0, 12), generator.normal(0.0, 20.0, 12)
        model = parametrisation.landing(dq, ddq)
        reference = parametrisation.landing(dq, ddq, reference=True)
        np.testing.assert_allclose(model.dq_after, reference.dq_after, rtol=0, atol=1e-10)
        np.testing.assert_allclose(model.right_impulse + model.right_preload,
                                   reference.right_impulse + reference.right_preload,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(model.left_impulse, reference.left_impulse, rtol=0,
                                   atol=1e-12)
        for name, margin in reference.margins.items():
            assert model.margins[name] == pytest.approx(margin, abs=1e-10), name
        assert model.kinetic_energy_after == pytest.approx(reference.kinetic_energy_after,
                                                           rel=1e-10)


def test_the_torques_do_not_jump_where_the_weight_shift_hands_over(planned) -> None:
    """At rest with the left foot unloaded, double and single support need the same torques."""
    _, _, _, initiation, _ = planned
    shift = initiation.double_support[0]
    first = initiation.solution.report.evaluation.torque[0]
    np.testing.assert_allclose(first, shift.torque[-1], rtol=0, atol=1e-6)
    assert np.abs(first).max() > 0.1  # the joints do hold the robot up


def test_an_initiation_with_a_free_duration_or_a_free_start_acceleration_still_joins(
        planned) -> None:
    """Ts as a variable (forward differences), or q_int1 free (ddq(0) then free too)."""
    robot, options, cyclic, _, _ = planned
    free = plan_initiation(robot, options, cyclic, duration_bounds=(0.45, 0.75))
    loose = plan_initiation(robot, options, cyclic, zero_start_acceleration=False)
    assert 0.45 <= free.half_step.duration <= 0.75
    assert loose.solution.x.size == 24 and free.solution.x.size == 13
    for plan in (free, loose):
        assert plan.report.feasible and plan.solution.report.cyclic_residual <= 1e-9
        q, dq, _ = plan.half_step.sample(np.array([0.0, plan.half_step.duration]))
        np.testing.assert_allclose(q[1], cyclic.half_step.q_final, rtol=0, atol=1e-9)
        np.testing.assert_allclose(dq[1], cyclic.half_step.dq_before_impact, rtol=0,
                                   atol=1e-9)
        assert np.abs(dq[0]).max() <= 1e-9
    _, _, ddq = loose.half_step.sample(np.zeros(1))
    assert np.abs(ddq[0]).max() > 1e-3  # not held at zero any more: the variables are free
