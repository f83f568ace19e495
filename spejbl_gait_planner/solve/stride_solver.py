"""Solution of a stride (a turning, side-stepping or in-place gait) with dense verification.

As ``solver.solve`` for the straight gait: build the problem (``nlp.stride_problem``), run
the configured optimiser (``solver.optimise``), verify the result on dense grids
(``stride_verification``) and, when the optimiser converged but the dense check finds a
violation between its samples, refine the grid (x2, at most ``MAX_GRID_REFINEMENTS`` times)
and go on from the last solution. The default start is the straight gait's initial walk for
both half steps (``StrideParametrisation.initial``; a straight solution may be passed as x0).
"""

from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Callable, Sequence

import numpy as np

from spejbl_gait_planner.errors import GaitPlannerError, PlanningError, RequestError
from spejbl_gait_planner.gait.parameters import LAYOUT
from spejbl_gait_planner.gait.stride import Stride, TurningCommand
from spejbl_gait_planner.nlp.parametrisation import parameter_bounds
from spejbl_gait_planner.nlp.stride_parametrisation import YAW
from spejbl_gait_planner.nlp.stride_problem import build_stride_problem, StrideProblem
from spejbl_gait_planner.nlp.terms import InequalityFamily
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.solver import MAX_GRID_REFINEMENTS, optimise, Progress
from spejbl_gait_planner.solve.status import SolveStatus, TIME_LIMIT_MESSAGE
from spejbl_gait_planner.solve.stride_verification import StrideReport, verify_stride


@dataclass
class StrideSolution:
    """A solved (and verified) stride.

    Attributes:
        robot, options, command: inputs of the solve.
        friction: mu used [1].
        x: the optimal stride variables (``StrideParametrisation``).
        stride: the stride they define.
        report: its dense verification.
        iterations: optimiser iterations (all grids).
        solve_time: wall-clock time [s].
        converged: the optimiser reported success.
        solver_message: the optimiser's message.
        status: why the solve ended.
    """

    robot: RobotModel
    options: GaitOptions
    command: TurningCommand
    friction: float
    x: np.ndarray
    stride: Stride
    report: StrideReport
    iterations: int
    solve_time: float
    converged: bool
    solver_message: str
    status: SolveStatus = SolveStatus.FAILED

    @property
    def success(self) -> bool:
        """Converged and verified feasible on the dense grids."""
        return self.converged and self.report.feasible


def check_turn_rate(robot: RobotModel, options: GaitOptions, command: TurningCommand) -> None:
    """Refuse a turn rate whose heading change per half step leaves the swing-foot yaw range.

    Raises:
        RequestError: when |wz| Ts (the longest Ts allowed) exceeds the straight gait's
            swing-foot yaw bound, naming the turn rate.
    """
    duration = options.step_duration_bounds[1] if options.free_step_duration \
        else options.step_duration
    limit = float(parameter_bounds(robot)[1][LAYOUT["pose"].start + YAW])
    if abs(command.turn_rate) * duration > limit:
        raise RequestError("turn_rate", command.turn_rate,
                           f"|wz| Ts must be at most {limit:g} rad (the swing-foot yaw range) "
                           f"with Ts up to {duration:g} s")


def solve_stride(robot: RobotModel, options: GaitOptions, command: TurningCommand,
                 x0: np.ndarray | None = None,
                 progress: Callable[[Progress], None] | None = None,
                 raise_on_failure: bool = True,
                 extra_families: Sequence[InequalityFamily] = ()) -> StrideSolution:
    """Optimise a stride for ``command`` and verify it on dense grids.

    Args:
        robot: the biped.
        options: the gait options (Ts fixed or bounded, margins, solver settings); their
            ``target_velocity`` is not used (the command's vx is).
        command: vx (or None: free), vy and wz.
        x0: start: stride variables, or a straight half step's (43 or 44); default: the
            straight gait's initial walk for both half steps.
        progress: called once per optimiser iteration.
        raise_on_failure: raise PlanningError unless the verified stride is feasible.
        extra_families: more inequality families, on both half steps.

    Raises:
        RequestError: a turn rate out of range (:func:`check_turn_rate`).
        PlanningError: no verified feasible stride (with the violations, worst first).
    """
    check_turn_rate(robot, options, command)
    started = time.monotonic()
    iterations, attempt_options, solution = 0, options, None
    for refinement in range(MAX_GRID_REFINEMENTS + 1):
        remaining = options.solver.max_solve_time - (time.monotonic() - started)
        if refinement and remaining <= 0:
            solution.status = SolveStatus.TIME_LIMIT
            solution.solver_message += f"; grid refinement not started: {TIME_LIMIT_MESSAGE}"
            break
        attempt_options = attempt_options.with_solver(
            max_solve_time=max(remaining, 1e-3) if refinement else options.solver.max_solve_time)
        try:
            problem = build_stride_problem(robot, attempt_options, command, x0,
                                           tuple(extra_families))
        except GaitPlannerError as error:
            raise PlanningError(f"initial stride is invalid: {error}") from error
        run = optimise(problem, problem.parametrisation.initial(x0), progress, iterations,
                       time.monotonic())
        iterations += run.iterations
        stride = problem.stride(run.x)
        report = verify_stride(robot, stride, command, options, problem.friction,
                               problem.families)
        solution = StrideSolution(robot=robot, options=options, command=command,
                                  friction=problem.friction, x=run.x, stride=stride,
                                  report=report, iterations=iterations,
                                  solve_time=time.monotonic() - started,
                                  converged=run.converged, solver_message=run.message,
                                  status=run.status)
        if solution.success or not run.converged:
            break
        x0 = run.x
        attempt_options = attempt_options.with_overrides(
            grid_intervals=min(2 * attempt_options.grid_intervals, 2000))
    assert solution is not None
    if raise_on_failure and not solution.success:
        raise PlanningError(f"no verified feasible stride: {solution.solver_message}; "
                            f"{solution.report.verdict()}", result=run.result,
                            violations=_violations(problem, solution))
    return solution


def _violations(problem: StrideProblem, solution: StrideSolution) -> list[tuple[str, float]]:
    """Return the dense verification's violations, else the optimiser's, worst first."""
    found = [(f"{name} ({stance} stance)", amount)
             for stance, report in zip(("right", "left"), solution.report.half_steps)
             for name, amount in report.violations]
    return sorted(found, key=lambda item: -item[1]) or problem.violations(solution.x)


__all__ = ["StrideSolution", "check_turn_rate", "solve_stride"]
