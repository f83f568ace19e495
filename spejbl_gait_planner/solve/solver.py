"""Solution of the gait problem with a wall-clock guard and dense re-verification.

``solver.method`` chooses the optimiser: ``sqp`` (default, module ``sqp``: our SQP with DAQP
on screened rows) or ``slsqp`` (scipy's SLSQP on all rows, the reference). Either way the
result is reported feasible only when the dense verification (module ``verification``)
passes.
"""

from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import Bounds, minimize

from spejbl_gait_planner.errors import GaitPlannerError, PlanningError
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.nlp.parametrisation import initial_variables
from spejbl_gait_planner.nlp.problem import build_problem, GaitProblem
from spejbl_gait_planner.solve.sqp import run_sqp, SqpIteration, SqpTimeout
from spejbl_gait_planner.nlp.terms import InequalityFamily
from spejbl_gait_planner.solve.status import SolveStatus, TIME_LIMIT_MESSAGE
from spejbl_gait_planner.solve.verification import verify, VerificationReport


@dataclass(frozen=True)
class Progress:
    """One solver iteration as shown to the user.

    Attributes:
        iteration: SQP iteration number (1-based).
        cost: criterion J [N^2 m s] at the iterate.
        max_violation: largest scaled constraint violation (0 when feasible).
        elapsed: wall-clock time since the start [s].
    """

    iteration: int
    cost: float
    max_violation: float
    elapsed: float


@dataclass
class GaitSolution:
    """A solved (and verified) cyclic half step.

    Attributes:
        robot, options: inputs of the solve.
        friction: mu used [1].
        x: the optimal variables: the 43 parameters, then Ts [s] when Ts is free.
        half_step: the half step they define.
        report: the dense verification of the half step.
        iterations: SQP iterations.
        solve_time: wall-clock time of the optimisation [s].
        converged: the SQP reported success.
        solver_message: the SQP's own message.
        status: why the solve ended; ``SolveStatus.TIME_LIMIT`` when ``max_solve_time``
            stopped the optimiser or kept a grid refinement from starting.
    """

    robot: RobotModel
    options: GaitOptions
    friction: float
    x: np.ndarray
    half_step: HalfStep
    report: VerificationReport
    iterations: int
    solve_time: float
    converged: bool
    solver_message: str
    status: SolveStatus = SolveStatus.FAILED

    @property
    def stopped_at_time_limit(self) -> bool:
        """Tell whether the solve ended on ``max_solve_time``.

        Then the result depends on the machine's speed and load; otherwise it ended on
        iterations or convergence alone.
        """
        return self.status is SolveStatus.TIME_LIMIT

    @property
    def success(self) -> bool:
        """Converged and verified feasible on the dense grid."""
        return self.converged and self.report.feasible


@dataclass
class OptimiserRun:
    """What one run of an optimiser returned.

    Attributes:
        x: the last iterate, clipped to the bounds (physical variables).
        iterations: the optimiser's iterations.
        elapsed: wall-clock time of the run [s].
        message: the optimiser's message (the time limit's value included).
        converged: the optimiser reported success (and, for SLSQP, its iterate is feasible).
        status: why it stopped.
        result: the optimiser's own result (``SqpResult``, scipy's ``OptimizeResult``, or
            None when SLSQP was stopped at the time limit).
    """

    x: np.ndarray
    iterations: int
    elapsed: float
    message: str
    converged: bool
    status: SolveStatus
    result: object | None = None


@dataclass
class Attempt:
    """One optimisation on one grid: the problem that was built and the run on it."""

    problem: GaitProblem
    run: OptimiserRun


class _Timeout(Exception):
    pass


#: Grid refinements tried when the dense verification finds a violation between samples.
MAX_GRID_REFINEMENTS = 2
#: scipy's SLSQP exit mode for "Iteration limit reached".
_SLSQP_ITERATION_LIMIT = 9


def solve(robot: RobotModel, options: GaitOptions, x0: np.ndarray | None = None,
          progress: Callable[[Progress], None] | None = None,
          raise_on_failure: bool = True,
          extra_families: Sequence[InequalityFamily] = ()) -> GaitSolution:
    """Optimise the half step and verify the result on the dense grid.

    When the solver converges but the dense verification finds a violation between the
    optimiser's samples, the grid is refined (x2, at most ``MAX_GRID_REFINEMENTS`` times)
    and the solve continues from the last solution; the verification itself is never
    loosened.

    Args:
        robot: the biped.
        options: step duration, grid, margins, solver settings, optional target velocity.
        x0: initial variables (43, or 44 with Ts); default: the deterministic initial walk.
        progress: called once per SQP iteration.
        raise_on_failure: raise PlanningError unless the verified solution is feasible.
        extra_families: inequality families added to the defaults (``build_problem``);
            optimised and verified like the others.

    Raises:
        PlanningError: the solver failed or the verified solution violates a constraint;
            carries the solver result and the violations (worst first, scaled amounts).
    """
    started = time.monotonic()
    total_iterations = 0
    attempt_options = options
    solution = None
    for refinement in range(MAX_GRID_REFINEMENTS + 1):
        remaining = options.solver.max_solve_time - (time.monotonic() - started)
        if refinement and remaining <= 0:
            solution.status = SolveStatus.TIME_LIMIT
            solution.solver_message += (f"; grid refinement not started: {TIME_LIMIT_MESSAGE} "
                                        f"of {options.solver.max_solve_time:g} s")
            break
        attempt_options = attempt_options.with_solver(
            max_solve_time=max(remaining, 1e-3) if refinement else options.solver.max_solve_time)
        attempt = _solve_once(robot, attempt_options, x0, progress, total_iterations,
                              extra_families)
        problem, run = attempt.problem, attempt.run
        total_iterations += run.iterations
        half_step = problem.half_step(run.x)
        report = verify(robot, half_step, options, problem.friction,
                        problem.families + problem.equality_families)
        solution = GaitSolution(robot=robot, options=options, friction=problem.friction,
                                x=run.x, half_step=half_step, report=report,
                                iterations=total_iterations,
                                solve_time=time.monotonic() - started,
                                converged=run.converged, solver_message=run.message,
                                status=run.status)
        if solution.success or not run.converged:
            break
        x0 = run.x  # converged on the coarse grid but violated in between: refine and go on
        attempt_options = attempt_options.with_overrides(
            grid_intervals=min(2 * attempt_options.grid_intervals, 2000))
    assert solution is not None
    if raise_on_failure and not solution.success:
        violations = solution.report.violations or problem.violations(solution.x, 0.0)
        details = ", ".join(f"{name} by {amount:.3g}" for name, amount in violations[:5])
        raise PlanningError(
            f"no verified feasible gait: {solution.solver_message}"
            + (f"; violated (scaled): {details}" if details else "")
            + (f"; cyclic residual {solution.report.cyclic_residual:.2e}"
               if solution.report.cyclic_residual > 1e-8 else ""),
            result=run.result, violations=violations)
    return solution


def _solve_once(robot: RobotModel, options: GaitOptions, x0: np.ndarray | None,
                progress: Callable[[Progress], None] | None, iteration_offset: int,
                extra_families: Sequence[InequalityFamily] = ()) -> Attempt:
    """Build the problem (its cost scaled at x0) and run the configured optimiser once.

    The time limit counts from here: building the problem is part of the solve.
    """
    started = time.monotonic()
    x0 = initial_variables(robot, options, x0)
    try:
        problem = build_problem(robot, options, x0, extra_families)
    except GaitPlannerError as error:
        raise PlanningError(f"initial guess is invalid: {error}") from error
    return Attempt(problem, optimise(problem, x0, progress, iteration_offset, started))


def optimise(problem: GaitProblem, x0: np.ndarray,
             progress: Callable[[Progress], None] | None = None, iteration_offset: int = 0,
             started: float | None = None, hessian: np.ndarray | None = None) -> OptimiserRun:
    """Run the optimiser of ``problem.options.solver.method`` on any problem from x0.

    The time limit ``max_solve_time`` counts from ``started`` (default: now). ``hessian``
    starts our SQP's BFGS estimate (``sqp.run_sqp(initial_hessian=...)``); SLSQP has none.
    """
    if problem.options.solver.method == "slsqp":
        return _run_slsqp(problem, x0, progress, iteration_offset, started)
    return _run_sqp(problem, x0, progress, iteration_offset, started, hessian)


def _run_sqp(problem: GaitProblem, x0: np.ndarray,
             progress: Callable[[Progress], None] | None, iteration_offset: int = 0,
             started: float | None = None, hessian: np.ndarray | None = None) -> OptimiserRun:
    """Run our SQP (module ``sqp``) with the time limit of the options (from ``started``)."""
    options = problem.options.solver
    start = time.monotonic() if started is None else started
    deadline = start + options.max_solve_time

    def check_time():
        if time.monotonic() > deadline:
            raise SqpTimeout()

    def on_iteration(step: SqpIteration):
        if progress is not None:
            progress(Progress(iteration_offset + step.iteration,
                              step.cost * problem.cost_scale, step.max_violation,
                              time.monotonic() - start))

    result = run_sqp(problem, x0, options.max_iterations, options.tolerance,
                     options.feasibility_tolerance, check_time, on_iteration,
                     gauss_newton=options.hessian == "gauss-newton", initial_hessian=hessian)
    message = result.message
    if result.status is SolveStatus.TIME_LIMIT:
        message = f"{TIME_LIMIT_MESSAGE} of {options.max_solve_time:g} s"
    return OptimiserRun(x=np.clip(result.x, problem.lower, problem.upper),
                        iterations=result.iterations, elapsed=time.monotonic() - start,
                        message=message, converged=result.converged, status=result.status,
                        result=result)


def _run_slsqp(problem: GaitProblem, x0: np.ndarray,
               progress: Callable[[Progress], None] | None, iteration_offset: int = 0,
               started: float | None = None) -> OptimiserRun:
    """Run SLSQP on the scaled variables z = x / s, s = half the width of each bound.

    The time limit of the options counts from ``started`` (default: now).
    """
    options = problem.options.solver
    start = time.monotonic() if started is None else started
    deadline = start + options.max_solve_time
    scale = np.maximum(0.5 * (problem.upper - problem.lower), 1e-6)
    state = {"iteration": 0, "x": x0.copy()}

    def physical(z):
        return np.asarray(z, dtype=float) * scale

    def check_time():
        if time.monotonic() > deadline:
            raise _Timeout()

    def cost(z):
        check_time()
        return problem.cost(physical(z))

    def cost_gradient(z):
        check_time()
        return problem.gradient(physical(z)) * scale

    def on_iteration(z):
        x = physical(z)
        state["iteration"] += 1
        state["x"] = x
        if progress is not None:
            violation = problem.max_violation(x)
            progress(Progress(iteration_offset + state["iteration"],
                              problem.cost(x) * problem.cost_scale,
                              violation, time.monotonic() - start))

    constraints = [{"type": "ineq", "fun": lambda z: problem.inequalities(physical(z)),
                    "jac": lambda z: problem.jacobians(physical(z))[1] * scale}]
    if problem.has_equalities:
        constraints.append({"type": "eq", "fun": lambda z: problem.equalities(physical(z)),
                            "jac": lambda z: problem.jacobians(physical(z))[2] * scale})
    result = None
    try:
        result = minimize(cost, x0 / scale, jac=cost_gradient, method="SLSQP",
                          bounds=Bounds(problem.lower / scale, problem.upper / scale),
                          constraints=constraints, callback=on_iteration,
                          options={"maxiter": options.max_iterations, "ftol": options.tolerance})
        x = np.clip(physical(result.x), problem.lower, problem.upper)
        message = str(result.message)
        converged = bool(result.success)
        iterations = int(result.nit)
        status = SolveStatus.CONVERGED if converged else (
            SolveStatus.ITERATION_LIMIT if result.status == _SLSQP_ITERATION_LIMIT
            else SolveStatus.FAILED)
    except _Timeout:
        x = state["x"]
        iterations = state["iteration"]
        message = f"{TIME_LIMIT_MESSAGE} of {options.max_solve_time:g} s"
        converged, status = False, SolveStatus.TIME_LIMIT
    elapsed = time.monotonic() - start
    if converged:
        violations = problem.violations(x, options.feasibility_tolerance)
        if violations:
            converged, status = False, SolveStatus.FAILED
            message += f"; but the solver's iterate violates {violations[0][0]}"
    return OptimiserRun(x=x, iterations=iterations, elapsed=elapsed, message=message,
                        converged=converged, status=status, result=result)
