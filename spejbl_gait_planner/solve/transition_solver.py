"""Optimise and verify a transition half step (gait initiation or termination).

Same optimiser (``solver.optimise``) and same dense 1 kHz verification (``verification``)
as the cyclic half step, on a problem built from a transition parametrisation
(``nlp.transition_parametrisation``) and the given terms. When the optimiser ends but the
dense verification finds a violation between the optimiser's samples, the grid is refined
(x2, at most ``MAX_GRID_REFINEMENTS`` times) from the last iterate, and our SQP from its
last BFGS estimate (``refined_hessian``; the refined solves then take fewer iterations: 13
instead of 21 for the termination of ``config/gait.yaml``); the verification is never
loosened. A result is accepted when it is verified feasible.
"""

from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Callable, Sequence

import numpy as np

from spejbl_gait_planner.errors import GaitPlannerError, PlanningError
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.nlp.evaluation import GridEvaluator, uniform_grid
from spejbl_gait_planner.nlp.parametrisation import Parametrisation
from spejbl_gait_planner.nlp.problem import END_REFINEMENT, GaitProblem
from spejbl_gait_planner.nlp.terms import (Cost, EqualityFamily, INEQUALITY_TOLERANCE,
                                           InequalityFamily)
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.solver import MAX_GRID_REFINEMENTS, optimise
from spejbl_gait_planner.solve.sqp import SqpResult
from spejbl_gait_planner.solve.status import SolveStatus
from spejbl_gait_planner.solve.verification import verify, VerificationReport


#: Scaled allowance of every inequality row inside the transition's optimiser (half the
#: verification's own tolerance, ``terms.INEQUALITY_TOLERANCE``). The transitions keep knots
#: and impact of the cycle fixed, so some rows are constants that the cycle's solution meets
#: only to round-off in the optimiser's tightened context (e.g. its hip-ankle distance at
#: the tightened bound to 1e-9); a constant row below zero would leave the SQP's linearised
#: subproblem without a feasible point. Rows the variables move stay held to the tightened
#: bounds, far inside the configured ones the dense verification checks.
ALLOWANCE = 0.5 * INEQUALITY_TOLERANCE


class Allowed(InequalityFamily):
    """An inequality family whose rows are shifted up by ``ALLOWANCE`` (optimiser only)."""

    def __init__(self, family: InequalityFamily, allowance: float = ALLOWANCE) -> None:
        self.family, self.allowance = family, float(allowance)
        self.name, self.unit, self.tolerance = family.name, family.unit, family.tolerance

    def values(self, ev, ctx):
        """Return the family's rows plus the allowance."""
        return self.family.values(ev, ctx) + self.allowance

    def scale(self, ctx):
        """Return the family's row scale."""
        return self.family.scale(ctx)

    def margin(self, ev, ctx):
        """Return the wrapped family's margin in physical units, without the allowance."""
        return self.family.margin(ev, ctx)

    def jacobian(self, ev, ctx, d, out=None):
        """Return the family's Jacobian (the shift is constant)."""
        return self.family.jacobian(ev, ctx, d, out)

    def jacobian_rows(self, ev, ctx, d, rows):
        """Return the family's selected Jacobian rows (only those rows are computed)."""
        return self.family.jacobian_rows(ev, ctx, d, rows)


def optimiser_terms(families: Sequence[InequalityFamily | EqualityFamily]
                    ) -> list[InequalityFamily | EqualityFamily]:
    """Return the families as the transition's optimiser holds them (``Allowed``)."""
    return [Allowed(f) if isinstance(f, InequalityFamily) else f for f in families]


@dataclass
class TransitionSolution:
    """A solved and verified transition half step.

    Attributes:
        x: the optimal variables; half_step: the half step they define.
        report: its dense verification (its ``cost`` is the cyclic criterion; see ``cost``).
        cost: J of the transition's own cost term on the dense grid [N^2 m s].
        iterations: optimiser iterations (all grids); solve_time: wall clock [s].
        converged: the optimiser reported success; status, message: why it stopped.
    """

    x: np.ndarray
    half_step: HalfStep
    report: VerificationReport
    cost: float
    iterations: int
    solve_time: float
    converged: bool
    status: SolveStatus
    message: str


def transition_problem(robot: RobotModel, options: GaitOptions,
                       parametrisation: Parametrisation, cost: Callable[[float], Cost],
                       families: Sequence[InequalityFamily | EqualityFamily],
                       x0: np.ndarray) -> GaitProblem:
    """Build the transition's problem on the optimiser grid, its cost scaled at x0.

    The families enter as the optimiser holds them (``optimiser_terms``).
    """
    duration = parametrisation.half_step(x0).duration
    evaluator = GridEvaluator(robot, duration,
                              uniform_grid(duration, options.grid_intervals, END_REFINEMENT))
    first = cost(1.0).value(evaluator.evaluate(parametrisation.half_step(x0)))
    scale = first if np.isfinite(first) and first > 1e-9 else 1.0
    problem = GaitProblem(robot, options, [cost(scale), *optimiser_terms(families)], evaluator,
                          parametrisation)
    problem.evaluate(x0)
    return problem


def solve_transition(robot: RobotModel, options: GaitOptions, phase: str,
                     parametrisation: Parametrisation, cost: Callable[[float], Cost],
                     families: Sequence[InequalityFamily | EqualityFamily],
                     residual: Callable[[RobotModel, HalfStep], float],
                     x0: np.ndarray | None = None) -> TransitionSolution:
    """Optimise a transition half step and verify it on the dense grid (module docstring).

    Args:
        robot: the biped; options: grid, verification rate, solver settings.
        phase: the phase name, for messages (``initiation``, ``termination``).
        parametrisation: x -> half step, bounds, start.
        cost: builds the cost term for a scale (the value at the start makes it O(1)).
        families: the constraint terms (optimised and verified).
        residual: the boundary conditions' mismatch, checked by the verification.
        x0: the starting variables (default: the parametrisation's guess).

    Raises:
        PlanningError: the start cannot be built, or no verified feasible half step was
            found; the message names the phase and the violated constraints (worst first).
    """
    started = time.monotonic()
    try:
        x = parametrisation.initial(x0)
        problem = transition_problem(robot, options, parametrisation, cost, families, x)
    except GaitPlannerError as error:
        raise PlanningError(f"phase {phase!r}: the initial guess is invalid: {error}") \
            from error
    iterations, attempt_options, hessian = 0, options, None
    for refinement in range(MAX_GRID_REFINEMENTS + 1):
        remaining = options.solver.max_solve_time - (time.monotonic() - started)
        if refinement:
            if remaining <= 0:
                break
            attempt_options = attempt_options.with_overrides(
                grid_intervals=min(2 * attempt_options.grid_intervals, 2000)).with_solver(
                    max_solve_time=remaining)
            scale = problem.cost_scale
            problem = transition_problem(robot, attempt_options, parametrisation, cost,
                                         families, x)
            hessian = refined_hessian(hessian, scale / problem.cost_scale)
        run = optimise(problem, x, started=None if refinement else started, hessian=hessian)
        hessian = run.result.hessian if isinstance(run.result, SqpResult) else None
        iterations += run.iterations
        x = run.x
        half_step = problem.half_step(x)
        report = verify(robot, half_step, options, problem.friction, families, residual)
        if report.feasible or not run.converged:
            break
    solution = TransitionSolution(
        x=x, half_step=half_step, report=report,
        cost=cost(1.0).value(report.evaluation), iterations=iterations,
        solve_time=time.monotonic() - started, converged=run.converged, status=run.status,
        message=run.message)
    if not report.feasible:
        violations = report.violations or problem.violations(x, 0.0)
        details = ", ".join(f"{name} by {amount:.3g}" for name, amount in violations[:5])
        raise PlanningError(
            f"phase {phase!r}: no verified feasible half step ({run.message})"
            + (f"; violated (scaled): {details}" if details else "")
            + (f"; boundary residual {report.cyclic_residual:.2e}"
               if report.cyclic_residual > 1e-8 else ""),
            result=run.result, violations=violations)
    return solution


def refined_hessian(hessian: np.ndarray | None, ratio: float) -> np.ndarray | None:
    """Return our SQP's last BFGS estimate (or None, e.g. after SLSQP) for a refined grid.

    The refined problem has the same variables and bounds, but its cost is divided by a new
    scale (its value at the refined start), so the estimate is multiplied by ``ratio`` (old
    scale / new scale).
    """
    return None if hessian is None else hessian * ratio


__all__ = ["ALLOWANCE", "Allowed", "TransitionSolution", "optimiser_terms",
           "refined_hessian", "solve_transition", "transition_problem"]
