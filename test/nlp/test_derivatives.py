"""Exact derivatives against central finite differences, family by family.

The candidates are seeded random perturbations of the initial walk with reachable
double-support poses (the IK is smooth there: no clamped leg). The reference is the
central difference of the whole problem with step 1e-6. Where the reference itself is
limited by the impact map's round-off, the bound is wider and documented in ``BOUNDS``.
"""

import numpy as np
import pinocchio as pin
import pytest

from spejbl_gait_planner.nlp import derivatives, local_jacobians
from spejbl_gait_planner.nlp.constraints.hip_ankle import hip_ankle_distances, hip_ankle_jacobian
from spejbl_gait_planner.nlp.constraints.paper import default_families
from spejbl_gait_planner.nlp.costs.criterion import criterion
from spejbl_gait_planner.robot.dynamics import impact
from spejbl_gait_planner.nlp.evaluation import GridEvaluator, trapezoid_weights, uniform_grid
from spejbl_gait_planner.gait.half_step import build_half_step
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.robot.kinematics import double_support_configuration, DoubleSupportPose
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.gait.parameters import GaitParameters, LAYOUT, PARAMETER_COUNT
from spejbl_gait_planner.nlp.problem import build_problem

from helpers import random_double_support_poses, spejbl

SEEDS = (11, 12, 13, 14, 15, 16)
STEP = 1e-6
#: Relative error bound (Frobenius norm) per family; default DEFAULT_BOUND.
DEFAULT_BOUND = 1e-6
BOUNDS = {
    # The old stance foot's velocity after impact is ~1e-3 m/s, close to the round-off
    # (~1e-14) of pin.impulseDynamics: divided by the difference step it leaves ~4e-7
    # relative noise in the central-difference reference (the exact chain itself agrees
    # with a fourth-order reference to ~1e-9, see the impact test below).
    "lift_off": 5e-6,
}


def _problem(target_velocity=None, x0=None):
    options = GaitOptions(target_velocity=target_velocity)
    return build_problem(spejbl(), options.with_solver(gradient="exact"), x0)


def _candidate(seed):
    """Perturb the initial walk; the pose stays a reachable double-support pose."""
    robot = spejbl()
    x = initial_parameters(robot, GaitOptions()).to_vector()
    rng = np.random.default_rng(seed)
    x[:36] += rng.normal(scale=0.03, size=36)
    pose = x[LAYOUT["pose"]] + rng.normal(scale=0.003, size=7)
    double_support_configuration(robot, DoubleSupportPose.from_array(pose))  # reachable
    x[LAYOUT["pose"]] = pose
    return x


def _central_differences(problem, x):
    count = problem.variable_count
    gradient = np.empty(count)
    rows_ineq = problem.inequalities(x).size
    rows_eq = problem.equalities(x).size
    jac_ineq = np.empty((rows_ineq, count))
    jac_eq = np.empty((rows_eq, count))
    for k in range(count):
        plus, minus = x.copy(), x.copy()
        plus[k] += STEP
        minus[k] -= STEP
        gradient[k] = (problem.cost(plus) - problem.cost(minus)) / (2 * STEP)
        jac_ineq[:, k] = (problem.inequalities(plus) - problem.inequalities(minus)) / (2 * STEP)
        jac_eq[:, k] = (problem.equalities(plus) - problem.equalities(minus)) / (2 * STEP)
    return gradient, jac_ineq, jac_eq


def _relative(exact, reference):
    return np.linalg.norm(exact - reference) / max(np.linalg.norm(reference), 1e-12)


@pytest.fixture(scope="module", params=SEEDS)
def comparison(request):
    x = _candidate(request.param)
    problem = _problem(target_velocity=0.3, x0=x)  # an O(1) scaled cost, as in the solver
    assert 0.5 < problem.cost(x) < 2.0
    exact = problem.jacobians(x)
    reference = _central_differences(problem, x)
    return problem, x, exact, reference


@pytest.fixture(scope="module", params=SEEDS[:3])
def free_duration_comparison(request):
    """Ts a variable (the 44th, here at 0.55 s in [0.3, 0.8]) with a target velocity."""
    options = GaitOptions(target_velocity=0.3).with_step_duration_bounds((0.3, 0.8))
    x = np.append(_candidate(request.param), 0.55)
    problem = build_problem(spejbl(), options.with_solver(gradient="exact"), x)
    exact = problem.jacobians(x)
    return problem, x, exact, _central_differences(problem, x)


def test_step_duration_derivatives_match_central_differences(free_duration_comparison):
    """Every Jacobian, the Ts column included (the grid and the cost weights scale with Ts)."""
    problem, x, exact, reference = free_duration_comparison
    assert problem.variable_count == PARAMETER_COUNT + 1
    assert exact[0].shape == (PARAMETER_COUNT + 1,)
    assert _relative(exact[0], reference[0]) <= DEFAULT_BOUND
    assert _relative(exact[0][-1:], reference[0][-1:]) <= DEFAULT_BOUND
    assert _relative(exact[2], reference[2]) <= DEFAULT_BOUND
    failing = {}
    for name, rows in problem.family_slices().items():
        error = _relative(exact[1][rows], reference[1][rows])
        column = _relative(exact[1][rows, -1], reference[1][rows, -1])
        if not max(error, column) <= BOUNDS.get(name, DEFAULT_BOUND):
            failing[name] = (error, column)
    assert not failing, failing
    assert np.abs(reference[1][:, -1]).max() > 0  # Ts does move the rows


def test_cost_gradient_matches_central_differences(comparison):
    _, _, exact, reference = comparison
    assert _relative(exact[0], reference[0]) <= DEFAULT_BOUND


def test_every_family_jacobian_matches_central_differences(comparison):
    problem, _, exact, reference = comparison
    errors = {}
    for name, rows in problem.family_slices().items():
        errors[name] = _relative(exact[1][rows], reference[1][rows])
    failing = {name: error for name, error in errors.items()
               if not error <= BOUNDS.get(name, DEFAULT_BOUND)}
    assert not failing, failing
    assert set(errors) == {family.name for family in default_families()}


def test_selected_jacobian_rows_equal_the_full_jacobian(comparison):
    problem, x, exact, _ = comparison
    rows = np.sort(np.random.default_rng(3).choice(exact[1].shape[0], 500, replace=False))
    rows = np.unique(np.concatenate([rows, np.arange(20), [exact[1].shape[0] - 1]]))
    assert np.allclose(problem.inequality_jacobian(x, rows), exact[1][rows], rtol=0,
                       atol=1e-12 * np.abs(exact[1]).max())


def test_gauss_newton_hessian_is_the_torque_residual_product(comparison):
    """2/d sum w |dGamma|^2: symmetric PSD, and v^T H v is the second derivative of J."""
    problem, x, exact, _ = comparison
    hessian = problem.gauss_newton(x)
    assert np.allclose(hessian, hessian.T) and np.linalg.eigvalsh(hessian).min() > -1e-9
    d = problem.derivatives(x)
    ev = problem.evaluate(x)
    weights = trapezoid_weights(ev.times)
    v = np.random.default_rng(4).normal(size=PARAMETER_COUNT)
    directional = np.einsum("njx,x->nj", d.torque, v)
    expected = 2.0 * np.sum(weights[:, None] * directional**2) / ev.half_step.step_length
    assert v @ hessian @ v == pytest.approx(expected / problem.cost_scale, rel=1e-10)


def test_target_velocity_jacobian_matches_central_differences(comparison):
    _, _, exact, reference = comparison
    assert exact[2].shape == (1, PARAMETER_COUNT)
    assert _relative(exact[2], reference[2]) <= DEFAULT_BOUND


def test_no_equality_rows_without_a_target():
    problem = _problem()
    x = _candidate(SEEDS[0])
    gradient, jac_ineq, jac_eq = problem.jacobians(x)
    assert gradient.shape == (PARAMETER_COUNT,) and jac_eq.shape == (0, PARAMETER_COUNT)
    assert jac_ineq.shape == (problem.inequalities(x).size, PARAMETER_COUNT)


def test_exact_and_forward_difference_modes_agree():
    problem = _problem(target_velocity=0.3)
    x = _candidate(SEEDS[1])
    exact = problem.jacobians(x)
    forward = problem.finite_difference_jacobians(x)
    for a, b in zip(exact, forward):
        assert _relative(a, b) <= 1e-4


def test_ik_jacobian_is_the_implicit_function_derivative():
    robot = spejbl()
    for pose in random_double_support_poses(5, seed=21):
        q = double_support_configuration(robot, pose)
        exact = local_jacobians.ik_jacobian(robot, pose, q)
        reference = local_jacobians._ik_jacobian_by_differences(robot, pose)
        assert _relative(exact, reference) <= 1e-8


def test_ik_jacobian_holds_with_a_lateral_knee_offset():
    """The implicit-function derivative needs no closed form: l4 != 0 (Newton IK) too."""
    from dataclasses import replace

    from spejbl_gait_planner.robot.config import load_robot_config
    from spejbl_gait_planner.robot.model import build_robot_model

    robot = build_robot_model(replace(load_robot_config(), l4=0.015))
    for pose in random_double_support_poses(3, seed=22):
        q = double_support_configuration(robot, pose)
        exact = local_jacobians.ik_jacobian(robot, pose, q)
        reference = local_jacobians._ik_jacobian_by_differences(robot, pose)
        assert _relative(exact, reference) <= 1e-7


def test_ik_jacobian_falls_back_to_differences_for_a_clamped_leg(monkeypatch):
    robot = spejbl()
    pose = DoubleSupportPose(swing_foot_x=-0.16, swing_foot_y=0.14, swing_foot_yaw=0.0,
                             pelvis_x=-0.17, pelvis_y=0.07, pelvis_z=0.30, pelvis_pitch=0.0)
    q = double_support_configuration(robot, pose, check=False, clamp=True)
    calls = []
    fallback = local_jacobians._ik_jacobian_by_differences
    monkeypatch.setattr(local_jacobians, "_ik_jacobian_by_differences",
                        lambda *args: calls.append(args) or fallback(*args))
    jacobian = local_jacobians.ik_jacobian(robot, pose, q)
    assert calls and np.all(np.isfinite(jacobian))


def test_impact_jacobians_match_a_fourth_order_reference():
    robot = spejbl()
    options = GaitOptions()
    parameters = initial_parameters(robot, options)
    q_final = build_half_step(robot, parameters, options.step_duration).q_final
    dq_minus = parameters.dq_minus
    jac = local_jacobians.impact_jacobians(robot, q_final, dq_minus)

    def stacked(q, dq):
        result = impact(robot, q, dq)
        return np.concatenate([result.dq_after, result.impulse,
                               result.stance_foot_velocity_after])

    def five_point(function, point, h):
        columns = []
        for unit in np.eye(12):
            columns.append((-function(point + 2 * h * unit) + 8 * function(point + h * unit)
                            - 8 * function(point - h * unit) + function(point - 2 * h * unit))
                           / (12 * h))
        return np.column_stack(columns)

    in_q = np.vstack([jac.dq_after[0], jac.impulse[0], jac.stance_foot_velocity_after[0]])
    in_v = np.vstack([jac.dq_after[1], jac.impulse[1], jac.stance_foot_velocity_after[1]])
    reference_q = five_point(lambda q: stacked(q, dq_minus), q_final, 1e-3)
    reference_v = five_point(lambda v: stacked(q_final, v), dq_minus, 1e-2)  # linear in v
    assert _relative(in_v, reference_v) <= 1e-10
    assert _relative(in_q[:18], reference_q[:18]) <= 1e-10   # dq^+ and the impulse
    assert _relative(in_q[18:], reference_q[18:]) <= 1e-8    # ~1e-3 m/s foot velocity


def test_hip_ankle_and_step_jacobians():
    robot = spejbl()
    pose = random_double_support_poses(1, seed=31)[0]
    values = pose.as_array()
    reference = np.empty((2, 7))
    for k in range(7):
        plus, minus = values.copy(), values.copy()
        plus[k] += STEP
        minus[k] -= STEP
        reference[:, k] = (hip_ankle_distances(robot, DoubleSupportPose.from_array(plus))
                           - hip_ankle_distances(robot, DoubleSupportPose.from_array(minus))
                           ) / (2 * STEP)
    assert _relative(hip_ankle_jacobian(robot, pose), reference) <= 1e-8


def test_point_jacobians_equal_pinocchio_frame_jacobians():
    robot = spejbl()
    model, data = robot.model, robot.model.createData()
    options = GaitOptions()
    x = _candidate(SEEDS[2])
    step = build_half_step(robot, GaitParameters.from_vector(x), options.step_duration)
    evaluator = GridEvaluator(robot, step.duration, uniform_grid(step.duration, 10))
    evaluation = evaluator.evaluate(step)
    d = derivatives.DerivativeEvaluator(robot, evaluator).evaluate(evaluation)
    for i in (0, 4, 10):
        pin.computeJointJacobians(model, data, robot.pin_configuration(evaluation.q[i]))
        for name in ("r_knee", "l_knee", "r_ankle", "l_ankle", "l_sole"):
            frame = pin.getFrameJacobian(model, data, robot.frame_ids[name],
                                         pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
            assert np.allclose(d.points[name][i], frame @ d.q[i], atol=1e-12, rtol=0)


def test_grid_evaluation_equals_per_sample_pinocchio():
    robot = spejbl()
    model, data = robot.model, robot.model.createData()
    step = build_half_step(robot, GaitParameters.from_vector(_candidate(SEEDS[3])), 0.58)
    evaluation = GridEvaluator(robot, 0.58, uniform_grid(0.58, 20, 3)).evaluate(step)
    for i in range(evaluation.times.size):
        configuration = robot.pin_configuration(evaluation.q[i])
        generalized = pin.rnea(model, data, configuration,
                               np.concatenate([np.zeros(6), evaluation.dq[i]]),
                               np.concatenate([np.zeros(6), evaluation.ddq[i]]))
        assert np.array_equal(evaluation.torque[i], generalized[6:])
        pin.framesForwardKinematics(model, data, configuration)
        for name, points in evaluation.points.items():
            assert np.allclose(points[i], data.oMf[robot.frame_ids[name]].translation,
                               atol=1e-14, rtol=0)
        sole = data.oMf[robot.frame_ids["l_sole"]]
        corners = sole.translation + robot.sole_corners @ sole.rotation.T
        assert np.allclose(evaluation.swing_corners[i], corners, atol=1e-14, rtol=0)


def test_problem_cost_equals_the_criterion():
    problem = _problem()
    x = _candidate(SEEDS[4])
    evaluation = problem.evaluate(x)
    assert problem.cost(x) * problem.cost_scale == pytest.approx(criterion(evaluation), rel=1e-13)


def test_evaluations_own_their_arrays():
    """A later evaluation never overwrites an earlier one (work buffers are internal)."""
    robot = spejbl()
    evaluator = GridEvaluator(robot, 0.58, uniform_grid(0.58, 12))
    first_step = build_half_step(robot, GaitParameters.from_vector(_candidate(SEEDS[0])), 0.58)
    first = evaluator.evaluate(first_step)
    saved = (first.q.copy(), first.torque.copy(), first.swing_corners.copy())
    evaluator.evaluate(build_half_step(robot, GaitParameters.from_vector(_candidate(SEEDS[1])),
                                       0.58))
    for before, now in zip(saved, (first.q, first.torque, first.swing_corners)):
        assert np.array_equal(before, now)


@pytest.mark.slow
def test_exact_and_finite_difference_solves_find_the_same_gait():
    """On a coarse grid both gradient modes converge to the same verified optimum."""
    from spejbl_gait_planner.solve.solver import solve

    options = GaitOptions(grid_intervals=12)
    exact = solve(spejbl(), options.with_solver(gradient="exact"), raise_on_failure=False)
    forward = solve(spejbl(), options.with_solver(gradient="finite-difference"),
                    raise_on_failure=False)
    assert exact.success and forward.success
    assert exact.report.cost == pytest.approx(forward.report.cost, rel=1e-3)
    assert exact.half_step.step_length == pytest.approx(forward.half_step.step_length,
                                                        rel=1e-2)


def test_derivatives_are_computed_when_a_term_asks_for_them():
    """A family that needs the impulse alone gets it without the grid's RNEA derivatives."""
    robot = spejbl()
    x = _candidate(SEEDS[5])
    step = build_half_step(robot, GaitParameters.from_vector(x), 0.58)
    evaluator = GridEvaluator(robot, 0.58, uniform_grid(0.58, 10))
    pass_ = derivatives.DerivativeEvaluator(robot, evaluator)
    d = pass_.evaluate(evaluator.evaluate(step))
    impulse = d.impulse
    assert impulse.shape == (6, PARAMETER_COUNT)
    assert "_dynamics" not in vars(d) and "_all_points" not in vars(d)   # not asked for
    torque = d.torque.copy()
    assert "_dynamics" in vars(d)
    assert d.torque is d.torque   # computed once, then shared
    fresh = pass_.evaluate(evaluator.evaluate(step))
    assert np.array_equal(fresh.torque, torque) and np.array_equal(fresh.impulse, impulse)
    with pytest.raises(RuntimeError, match="earlier candidate"):
        d.points  # the pass has moved on: the old record's work arrays are reused
