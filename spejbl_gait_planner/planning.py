"""One planning request, ROS-free: validate the request, solve, and report the outcome.

The CLI and the ROS node both go through :func:`plan`, so they accept and reject the same
requests with the same messages and produce the same solutions.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

from .errors import GaitPlannerError, PlanningError, RequestError
from .model import RobotModel
from .options import GaitOptions
from .solver import GaitSolution, Progress, solve

#: Accepted ranges of the request fields (a zero always means "default").
STEP_DURATION_RANGE = (0.1, 3.0)        # [s]
TARGET_VELOCITY_RANGE = (0.01, 3.0)     # [m/s]
FRICTION_RANGE = (0.01, 5.0)            # [1]
MAX_ITERATIONS_RANGE = (1, 100000)
MAX_SOLVE_TIME_RANGE = (0.05, 3600.0)   # [s]


@dataclass(frozen=True)
class PlanRequest:
    """The fields of a PlanGait request (0 = default), in SI units.

    ``step_duration_min`` and ``step_duration_max`` (both > 0) make Ts a variable in
    [min, max] (``step_duration``, when given, is then its initial value); a
    ``step_duration`` alone fixes Ts.
    """

    step_duration: float = 0.0
    step_duration_min: float = 0.0
    step_duration_max: float = 0.0
    constrain_velocity: bool = False
    target_velocity: float = 0.0
    friction_coefficient: float = 0.0
    max_iterations: int = 0
    max_solve_time: float = 0.0
    publish: bool = True
    record: bool = True


@dataclass
class PlanOutcome:
    """Result of a request: a solution (possibly infeasible) or an error message.

    Attributes:
        success: a verified feasible gait was found.
        message: what happened, naming the offending field or constraints on failure.
        solution: the solution when the solver ran to an end, else None.
        options: the options the request resolved to (None for a rejected request).
    """

    success: bool
    message: str
    solution: GaitSolution | None
    options: GaitOptions | None


def _number(name: str, value: float, bounds: tuple[float, float]) -> float | None:
    if isinstance(value, bool):
        raise RequestError(name, value, "must be a number")
    try:
        number = float(value)
    except OverflowError:  # an int beyond the float range
        raise RequestError(name, value, f"must be 0 (default) or in [{bounds[0]:g}, "
                                        f"{bounds[1]:g}]") from None
    except (TypeError, ValueError):
        raise RequestError(name, value, "must be a number") from None
    if not math.isfinite(number):
        raise RequestError(name, value, "must be finite")
    if number == 0.0:
        return None
    if not bounds[0] <= number <= bounds[1]:
        raise RequestError(name, value, f"must be 0 (default) or in [{bounds[0]:g}, "
                                        f"{bounds[1]:g}]")
    return number


def _duration_bounds(request: PlanRequest) -> tuple[float, float] | None:
    """Return the requested Ts bounds [s], or None (Ts fixed or the configured bounds)."""
    lower = _number("step_duration_min", request.step_duration_min, STEP_DURATION_RANGE)
    upper = _number("step_duration_max", request.step_duration_max, STEP_DURATION_RANGE)
    if lower is None and upper is None:
        return None
    if lower is None or upper is None:
        missing = "step_duration_min" if lower is None else "step_duration_max"
        raise RequestError(missing, 0.0, "must be given with the other Ts bound (both > 0)")
    if not lower < upper:
        raise RequestError("step_duration_max", request.step_duration_max,
                           f"must be > step_duration_min = {lower:g}")
    return lower, upper


def resolve_options(request: PlanRequest, defaults: GaitOptions) -> GaitOptions:
    """Combine a request with the default options.

    Raises:
        RequestError: naming the first invalid field.
    """
    duration = _number("step_duration", request.step_duration, STEP_DURATION_RANGE)
    friction = _number("friction_coefficient", request.friction_coefficient, FRICTION_RANGE)
    target = None
    if request.constrain_velocity:
        target = _number("target_velocity", request.target_velocity, TARGET_VELOCITY_RANGE)
        if target is None:
            raise RequestError("target_velocity", request.target_velocity,
                               "must be > 0 when constrain_velocity is true")
    elif request.target_velocity not in (0, 0.0):
        _number("target_velocity", request.target_velocity, TARGET_VELOCITY_RANGE)
    iterations = _number("max_iterations", request.max_iterations, MAX_ITERATIONS_RANGE)
    if iterations is not None and iterations != int(iterations):
        raise RequestError("max_iterations", request.max_iterations, "must be an integer")
    solve_time = _number("max_solve_time", request.max_solve_time, MAX_SOLVE_TIME_RANGE)
    bounds = _duration_bounds(request)
    options = defaults.with_overrides(
        step_duration=duration if duration is not None else defaults.step_duration,
        step_duration_bounds=(None if duration is not None or bounds is not None
                              else defaults.step_duration_bounds),
        target_velocity=target,
        friction_coefficient=(friction if friction is not None
                              else defaults.friction_coefficient))
    if bounds is not None:
        if duration is not None and not bounds[0] <= duration <= bounds[1]:
            raise RequestError("step_duration", request.step_duration,
                               f"must lie in [step_duration_min, step_duration_max] = "
                               f"[{bounds[0]:g}, {bounds[1]:g}] when both are given")
        options = options.with_step_duration_bounds(bounds)
    return options.with_solver(
        max_iterations=int(iterations) if iterations is not None
        else defaults.solver.max_iterations,
        max_solve_time=solve_time if solve_time is not None else defaults.solver.max_solve_time)


def plan(robot: RobotModel, request: PlanRequest, defaults: GaitOptions,
         progress: Callable[[Progress], None] | None = None) -> PlanOutcome:
    """Validate and run one request; never raises for bad input or an infeasible target."""
    try:
        options = resolve_options(request, defaults)
    except GaitPlannerError as error:
        return PlanOutcome(False, f"invalid request: {error}", None, None)
    try:
        solution = solve(robot, options, progress=progress, raise_on_failure=False)
    except PlanningError as error:
        return PlanOutcome(False, f"planning failed: {error}", None, options)
    except GaitPlannerError as error:
        return PlanOutcome(False, f"planning failed: {error}", None, options)
    if solution.success:
        step = solution.half_step
        return PlanOutcome(True, f"verified feasible gait: step {step.step_length:.4f} m, "
                                 f"{step.velocity:.4f} m/s, J = {solution.report.cost:.4g}, "
                                 f"{solution.iterations} iterations in "
                                 f"{solution.solve_time:.2f} s", solution, options)
    violations = solution.report.violations
    shown = violations[:5] + [item for item in violations[5:] if item[0] == "target_velocity"]
    details = ", ".join(f"{name} by {amount:.3g}" for name, amount in shown)
    message = f"no verified feasible gait ({solution.solver_message})"
    if details:
        message += f"; most violated constraints (scaled): {details}"
    if solution.report.cyclic_residual > 1e-8:
        message += f"; cyclic residual {solution.report.cyclic_residual:.2e}"
    return PlanOutcome(False, message, solution, options)
