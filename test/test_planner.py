"""Full solves: the default SPEJBL plan is verified feasible and physically consistent."""

import numpy as np
import pytest
from scipy.integrate import simpson

from spejbl_gait_planner.errors import PlanningError
from spejbl_gait_planner.options import load_gait_options
from spejbl_gait_planner.planning import plan, PlanRequest
from spejbl_gait_planner.walk.results import mean_normal_force, summary
from spejbl_gait_planner.solve.solver import solve

from helpers import spejbl


@pytest.fixture(scope="module")
def default_solution():
    """Solve the nominal plan (Ts = 0.58 s) with the packaged options."""
    return solve(spejbl(), load_gait_options())


@pytest.mark.slow
def test_default_plan_is_verified_feasible(default_solution):
    solution = default_solution
    assert solution.success
    report = solution.report
    assert report.feasible and not report.violations
    assert report.cyclic_residual <= 1e-8
    assert report.evaluation.times.size >= 0.58 * 1000  # 1 kHz verification
    for name, margin in report.margins.items():
        assert margin >= -1e-9, (name, margin)
    data = summary(solution)
    assert data["success"] and data["step_length"] > 0.05
    assert data["velocity"] == pytest.approx(data["step_length"] / 0.58)


@pytest.mark.slow
def test_vertical_momentum_is_conserved_over_a_cycle(default_solution):
    """Check that the integral of (F_z - m g) dt + I_z = 0 (the CoM vertical speed repeats)."""
    solution = default_solution
    ev = solution.report.evaluation
    robot = solution.robot
    impulse_z = solution.half_step.impact.impulse[2]  # l_sole is flat: its z is vertical
    duration = solution.half_step.duration
    force_integral = simpson(ev.wrench[:, 2], x=ev.times)  # 4th order on the 1 kHz grid
    assert force_integral - robot.weight * duration + impulse_z == pytest.approx(
        0.0, abs=1e-7 * robot.weight * duration)
    assert mean_normal_force(solution) == pytest.approx(force_integral / duration, rel=1e-4)
    assert ev.wrench[:, 2].min() > 0


@pytest.mark.slow
def test_optimum_improves_on_the_initial_guess(default_solution):
    from spejbl_gait_planner.gait.guess import initial_parameters
    from spejbl_gait_planner.nlp.problem import build_problem
    from spejbl_gait_planner.nlp.costs.criterion import criterion

    robot = spejbl()
    problem = build_problem(robot, load_gait_options())
    guess = initial_parameters(robot, problem.options).to_vector()
    assert problem.violations(guess)  # the guess is not feasible
    assert criterion(problem.evaluate(default_solution.x)) < criterion(problem.evaluate(guess))


def _fast_options():
    return load_gait_options().with_overrides(grid_intervals=12).with_solver(max_iterations=30)


def test_infeasible_target_lists_the_violated_constraints():
    options = _fast_options().with_overrides(target_velocity=2.5)
    with pytest.raises(PlanningError) as caught:
        solve(spejbl(), options)
    error = caught.value
    assert error.violations and all(amount > 0 for _, amount in error.violations)
    assert error.violations[0][1] == max(amount for _, amount in error.violations)
    assert error.violations[0][0] in str(error)


def test_time_limit_is_honoured():
    import time

    # No convergence test (tolerance 0) and 100000 iterations, each at least one evaluation
    # of the grid: only the limit can end this solve, on any machine.
    limit = 0.05
    options = load_gait_options().with_solver(max_solve_time=limit, tolerance=0.0,
                                              max_iterations=100000)
    started = time.monotonic()
    solution = solve(spejbl(), options, raise_on_failure=False)
    elapsed = time.monotonic() - started
    assert solution.solver_message == f"stopped at the time limit of {limit:g} s"
    assert solution.stopped_at_time_limit and not solution.converged and not solution.success
    assert limit <= solution.solve_time <= limit * 1.1 + 1.0
    assert elapsed <= limit * 1.1 + 1.0 + 5.0  # + verification on the dense grid


@pytest.mark.parametrize("field, request_kwargs", [
    ("step_duration", {"step_duration": -0.5}),
    ("step_duration", {"step_duration": float("nan")}),
    ("friction_coefficient", {"friction_coefficient": -1.0}),
    ("target_velocity", {"constrain_velocity": True, "target_velocity": 0.0}),
    ("max_iterations", {"max_iterations": -5}),
    ("max_solve_time", {"max_solve_time": float("inf")}),
])
def test_bad_requests_are_rejected_naming_the_field(field, request_kwargs):
    outcome = plan(spejbl(), PlanRequest(**request_kwargs), load_gait_options())
    assert not outcome.success and outcome.solution is None
    assert field in outcome.message


def test_request_defaults_resolve_to_the_configured_options():
    from spejbl_gait_planner.planning import resolve_options

    defaults = load_gait_options()
    options = resolve_options(PlanRequest(), defaults)
    assert options.step_duration == defaults.step_duration
    assert options.target_velocity is None
    options = resolve_options(PlanRequest(step_duration=0.5, constrain_velocity=True,
                                          target_velocity=0.4, friction_coefficient=0.5,
                                          max_iterations=7, max_solve_time=3.0), defaults)
    assert (options.step_duration, options.target_velocity, options.friction_coefficient,
            options.solver.max_iterations, options.solver.max_solve_time) == (
        0.5, 0.4, 0.5, 7, 3.0)
    assert np.isclose(options.verification_rate, defaults.verification_rate)


def test_request_step_duration_bounds_make_ts_a_variable():
    from spejbl_gait_planner.errors import RequestError
    from spejbl_gait_planner.planning import resolve_options

    defaults = load_gait_options()
    options = resolve_options(PlanRequest(step_duration_min=0.3, step_duration_max=0.8),
                              defaults)
    assert options.step_duration_bounds == (0.3, 0.8) and options.free_step_duration
    assert 0.3 <= options.step_duration <= 0.8
    fixed = resolve_options(PlanRequest(step_duration=0.5), options)
    assert fixed.step_duration == 0.5 and fixed.step_duration_bounds is None
    for request, field in ((PlanRequest(step_duration_min=0.3), "step_duration_max"),
                           (PlanRequest(step_duration_min=0.6, step_duration_max=0.4),
                            "step_duration_max"),
                           (PlanRequest(step_duration=0.9, step_duration_min=0.3,
                                        step_duration_max=0.8), "step_duration")):
        with pytest.raises(RequestError, match=field):
            resolve_options(request, defaults)


def test_a_robot_with_a_lateral_knee_offset_plans_a_verified_gait():
    """l4 != 0 (the IK refined by Newton's method) plans; the double support is exact."""
    from dataclasses import replace

    from spejbl_gait_planner.robot.config import load_robot_config
    from spejbl_gait_planner.robot.kinematics import frame_placements
    from spejbl_gait_planner.robot.model import build_robot_model

    robot = build_robot_model(replace(load_robot_config(), l4=0.01))
    solution = solve(robot, load_gait_options(), raise_on_failure=False)
    assert solution.success, solution.solver_message
    assert not solution.report.violations
    pose = solution.half_step.parameters.pose
    frames = frame_placements(robot, solution.half_step.q_initial, ["pelvis", "l_sole"])
    assert np.abs(frames["pelvis"] - pose.pelvis_pose()).max() < 1e-9
    assert np.abs(frames["l_sole"] - pose.swing_foot_pose()).max() < 1e-9
