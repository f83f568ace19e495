"""Our SQP: its pieces (damped BFGS, elastic QP, screening, resets) and a full solve."""

from types import SimpleNamespace

import numpy as np
import pytest

from spejbl_gait_planner.solve import solver as solver_module
from spejbl_gait_planner.solve import sqp
from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.options import GaitOptions, load_gait_options
from spejbl_gait_planner.nlp.problem import build_problem
from spejbl_gait_planner.solve.solver import solve

from helpers import spejbl


def test_damped_bfgs_stays_positive_definite_and_meets_the_secant():
    rng = np.random.default_rng(1)
    b = np.eye(5)
    for _ in range(50):
        s = rng.normal(size=5)
        y = rng.normal(size=5)  # often negative curvature: damping must keep b positive
        b = sqp._bfgs_update(b, s, y)
        assert np.linalg.eigvalsh(b).min() > 0
    s, y = rng.normal(size=5), None
    y = 2.0 * s + 0.1 * rng.normal(size=5)  # positive curvature: the plain update
    updated = sqp._bfgs_update(b, s, y)
    assert np.allclose(updated @ s, y)


def _point(c, jc, g, h=(), jh=None):
    c, g = np.asarray(c, float), np.asarray(g, float)
    return SimpleNamespace(z=np.zeros(g.size), c=c, h=np.asarray(h, float),
                           rows=np.arange(c.size), jc=np.asarray(jc, float), g=g,
                           jh=np.zeros((0, g.size)) if jh is None else np.asarray(jh, float))


def test_qp_multipliers_are_those_of_the_active_rows():
    # min 1/2 p^2 - p  s.t.  0.5 - p >= 0: p = 0.5 with multiplier 0.5
    point = _point(c=[0.5], jc=[[-1.0]], g=[-1.0])
    p, mu, nu, flag = sqp._solve_qp(np.eye(1), point, -np.ones(1) * 10, np.ones(1) * 10,
                                    np.zeros(0, int), elastic=False)
    assert flag == 1 and p == pytest.approx([0.5]) and mu == pytest.approx([0.5])


def test_elastic_mode_solves_an_inconsistent_linearisation():
    # p >= 1 and p <= -1 cannot both hold: the plain QP is infeasible, the elastic one
    # spreads the violation (xi = 1 at p = 0)
    point = _point(c=[-1.0, -1.0], jc=[[1.0], [-1.0]], g=[0.0])
    bounds = (-10 * np.ones(1), 10 * np.ones(1))
    *_, flag = sqp._solve_qp(np.eye(1), point, *bounds, np.zeros(0, int), elastic=False)
    assert flag == sqp._DAQP_INFEASIBLE
    p, mu, _, flag = sqp._solve_qp(np.eye(1), point, *bounds, np.zeros(0, int), elastic=True)
    assert flag in sqp._DAQP_OPTIMAL and p == pytest.approx([0.0], abs=1e-6)
    assert mu.sum() == pytest.approx(sqp.ELASTIC_WEIGHT, rel=1e-3)


def test_screening_keeps_near_rows_and_the_active_set():
    c = np.array([5.0, 0.1, -0.2, 0.29, 0.31, 2.0])
    assert sqp._screen(c, np.array([5])).tolist() == [1, 2, 3, 5]


@pytest.fixture(scope="module")
def nominal_run():
    robot = spejbl()
    options = load_gait_options()
    problem = build_problem(robot, options)
    steps = []
    result = sqp.run_sqp(problem, initial_parameters(robot, options).to_vector(), 400, 1e-8,
                         1e-6, on_iteration=steps.append)
    return problem, result, steps


def test_sqp_converges_on_screened_rows_with_all_rows_feasible(nominal_run):
    problem, result, steps = nominal_run
    assert result.converged, result.message
    rows = problem.inequalities(result.x).size
    assert max(result.qp_rows) < 0.3 * rows  # the QPs see a fraction of the rows
    assert problem.max_violation(result.x) <= 1e-6  # but every row holds
    assert steps[-1].max_violation == problem.max_violation(result.x)
    costs = [step.cost for step in steps]
    assert costs[-1] < 0.5 * costs[0]


def test_a_solve_hands_on_its_bfgs_estimate_and_can_start_from_one(nominal_run):
    """``SqpResult.hessian`` is positive definite; a refined grid's solve may start from it."""
    problem, result, _ = nominal_run
    n = result.x.size
    assert result.hessian.shape == (n, n) and np.linalg.eigvalsh(result.hessian).min() > 0
    refined = build_problem(spejbl(), problem.options.with_overrides(
        grid_intervals=2 * problem.options.grid_intervals))
    warm = sqp.run_sqp(refined, result.x, 400, 1e-8, 1e-6, initial_hessian=result.hessian)
    assert warm.converged, warm.message
    assert refined.max_violation(warm.x) <= 1e-6
    with pytest.raises(ValueError, match="initial_hessian"):
        sqp.run_sqp(refined, result.x, 5, 1e-8, 1e-6, initial_hessian=np.eye(n - 1))


def test_line_search_failure_resets_the_hessian_then_stops(monkeypatch):
    robot = spejbl()
    options = GaitOptions(grid_intervals=12)
    problem = build_problem(robot, options)
    merits = iter(range(10**6))
    monkeypatch.setattr(sqp, "_merit", lambda *args: float(next(merits)))  # always worse
    result = sqp.run_sqp(problem, initial_parameters(robot, options).to_vector(), 50, 1e-8,
                         1e-6)
    assert result.hessian_resets == 1 and result.iterations == 0
    assert not result.converged and "line search failed" in result.message


def _limit_after(calls):
    """Return a check_time callback that stops the solve at its ``calls``-th call."""
    count = iter(range(calls, -1, -1))

    def check():
        if next(count) == 0:
            raise sqp.SqpTimeout()
    return check


def test_without_convergence_test_a_stall_does_not_end_the_solve(monkeypatch):
    """Tolerance 0: where the line search fails twice, H is reset again; only a limit stops."""
    robot = spejbl()
    options = GaitOptions(grid_intervals=12)
    problem = build_problem(robot, options)
    x0 = initial_parameters(robot, options).to_vector()
    with pytest.raises(ValueError, match="tolerance=0"):
        sqp.run_sqp(problem, x0, 50, 0.0, 1e-6)  # no limit: a stall would never end
    merits = iter(range(10**6))
    monkeypatch.setattr(sqp, "_merit", lambda *args: float(next(merits)))  # always worse
    result = sqp.run_sqp(problem, x0, 50, 0.0, 1e-6, check_time=_limit_after(200))
    # each failed iteration: one check before the QP and one per backtracking step
    assert result.hessian_resets == 200 // (1 + sqp.LINE_SEARCH_STEPS)
    assert result.iterations == 0 and not result.converged
    assert result.message == "stopped at the time limit"


def test_without_convergence_test_the_solve_uses_its_whole_iteration_limit():
    robot = spejbl()
    options = GaitOptions(grid_intervals=12)
    problem = build_problem(robot, options)
    x0 = initial_parameters(robot, options).to_vector()
    result = sqp.run_sqp(problem, x0, 7, 0.0, 1e-6, check_time=_limit_after(10**6))
    assert result.iterations == 7 and not result.converged
    assert result.message == "Iteration limit reached (7 iterations)"


def test_no_solution_is_feasible_without_the_dense_verification(monkeypatch):
    """The SQP converges, but a failing dense verification makes the solution a failure."""
    options = load_gait_options().with_overrides(grid_intervals=12)
    real = solver_module.verify

    def failing(*args, **kwargs):
        report = real(*args, **kwargs)
        report.feasible = False
        report.violations = [("torque", 0.1)]
        return report

    monkeypatch.setattr(solver_module, "verify", failing)
    solution = solve(spejbl(), options, raise_on_failure=False)
    assert solution.converged and not solution.success


def test_the_time_limit_is_a_status_not_a_message():
    """A ``check_time`` that stops at once ends the SQP with SolveStatus.TIME_LIMIT."""
    from spejbl_gait_planner.solve.status import SolveStatus

    robot, options = spejbl(), GaitOptions(grid_intervals=12)
    problem = build_problem(robot, options)
    x0 = np.clip(initial_parameters(robot, options).to_vector(), problem.lower, problem.upper)

    def stop_now():
        raise sqp.SqpTimeout()

    result = sqp.run_sqp(problem, x0, 10, 1e-8, 1e-6, check_time=stop_now)
    assert result.status is SolveStatus.TIME_LIMIT and not result.converged
    assert np.allclose(result.x, x0, rtol=1e-14, atol=1e-15)   # before the first step
    finished = sqp.run_sqp(problem, x0, 1, 1e-8, 1e-6)
    assert finished.status in (SolveStatus.CONVERGED, SolveStatus.ITERATION_LIMIT,
                               SolveStatus.FAILED)
    assert finished.status is not SolveStatus.TIME_LIMIT
