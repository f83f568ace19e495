"""What a worker does with one variant of a study: its free optimum and prescribed speeds.

One Dask task is one variant (:class:`VariantTask`, plain data): :func:`solve_variant` builds
the variant's robot, solves the free optimum at each step duration through
:func:`~spejbl_gait_planner.planning.plan`, then walks the prescribed speeds outwards from the
free optimum's velocity (down, then up), each point warm-started from its neighbour and
approached through intermediate speeds when the jump fails (the continuation of
:mod:`~spejbl_gait_planner.studies.sweep`). The SQP is local, so a prescribed speed can end
on a cheaper gait than the free optimum it started from: before the free optimum's row is
made, it is solved again from the cheapest verified prescribed-speed solution, and the
better of the two is kept (column ``restarted_from``). Each solve gives one row of
``results.csv`` (columns :data:`RESULT_FIELDS`).
"""

from __future__ import annotations

from dataclasses import dataclass
import json
import math
import os
import time
from typing import Any, Sequence

import numpy as np

from spejbl_gait_planner.nlp.constraints.paper import default_families
from spejbl_gait_planner.nlp.problem import optimiser_context
from spejbl_gait_planner.studies.study import Study
from spejbl_gait_planner.studies.variants import Variant

#: Columns of results.csv, in order ("margin_<family>" are the verified physical margins).
MARGIN_FAMILIES: tuple[str, ...] = tuple(family.name for family in default_families())
RESULT_FIELDS: tuple[str, ...] = (
    "variant", "parameter", "level", "changes", "target_velocity", "step_duration_setting",
    "status", "feasible", "converged", "cost", "step_length", "velocity", "step_duration",
    "binding", "violated", *(f"margin_{name}" for name in MARGIN_FAMILIES), "restarted_from",
    "iterations", "solve_time_s", "worker_pid", "message")
#: Columns that depend on the machine (left out when results are compared); every other
#: column depends on the study alone, unless ``status`` is ``time_limit``.
TIMING_FIELDS = ("solve_time_s", "worker_pid")
#: ``status`` of a row: ended on iterations or convergence; ended on the wall-clock safety
#: net ``max_solve_time`` (machine-dependent); the variant's task failed.
STATUS_OK, STATUS_TIME_LIMIT, STATUS_FAILED = "ok", "time_limit", "failed"
#: A family binds when its smallest scaled row on the dense grid, judged with the constraints
#: the optimiser holds (its tightened margins and limits), is below this: 2 % of a torque or
#: speed limit, 0.02 rad of a joint range, 0.2 mm of a distance, 2 % of the weight.
BINDING_TOLERANCE = 0.02
FREE = "free"
#: A free optimum re-solved from a prescribed speed's solution replaces the first one when
#: its J is lower by more than this fraction (0.01 %): smaller differences are the same
#: optimum, converged a little further along a flat valley (seen: equal J to 6 digits), while
#: another local optimum differs by about 1 % (a heavier torso: J 7.056 from the initial walk,
#: 6.988 from the 0.3 m/s gait).
RESTART_IMPROVEMENT = 1e-4


@dataclass(frozen=True)
class VariantTask:
    """Everything a worker needs for one variant (plain data, cheap to send).

    Attributes:
        variant: name, parameter, level and changes (JSON) of the variant.
        robot, gait: the variant's robot file and gait options as mappings.
        speeds: prescribed velocities [m/s].
        step_durations: fixed Ts values [s], or None when Ts is a bounded variable.
        step_duration_bounds: (low, high) of Ts [s] or None.
        max_iterations, point_iteration_budget, max_solve_time: solver budget (see
            SolverBudget).
    """

    variant: tuple[str, str, float, str]
    robot: dict[str, Any]
    gait: dict[str, Any]
    speeds: tuple[float, ...]
    step_durations: tuple[float, ...] | None
    step_duration_bounds: tuple[float, float] | None
    max_iterations: int
    point_iteration_budget: int
    max_solve_time: float


def make_task(study: Study, variant: Variant) -> VariantTask:
    """Return the task of one variant of ``study``."""
    return VariantTask(
        variant=(variant.name, variant.parameter, variant.level,
                 json.dumps(variant.changes, sort_keys=True)),
        robot=variant.robot, gait=variant.gait, speeds=study.speeds,
        step_durations=study.step_durations, step_duration_bounds=study.step_duration_bounds,
        max_iterations=study.budget.max_iterations,
        point_iteration_budget=study.budget.point_iteration_budget,
        max_solve_time=study.budget.max_solve_time)


def step_duration_settings(task: VariantTask) -> list[tuple[str, float | None]]:
    """(label, fixed Ts, or None when Ts is a variable) of each step-duration setting."""
    if task.step_durations is not None:
        return [(repr(float(d)), float(d)) for d in task.step_durations]
    low, high = task.step_duration_bounds
    return [(f"[{low:g}, {high:g}]", None)]


def expected_keys(study: Study, variant: Variant) -> set[tuple[str, str, str]]:
    """Row keys (variant, target velocity or 'free', Ts setting) a variant produces."""
    task = make_task(study, variant)
    targets = [FREE] + [repr(float(v)) for v in study.speeds]
    return {(variant.name, target, label) for label, _ in step_duration_settings(task)
            for target in targets}


def _binding(solution) -> tuple[list[str], list[str]]:
    """Families the optimiser holds active (see BINDING_TOLERANCE), and the violated ones."""
    context = optimiser_context(solution.robot, solution.options)
    binding = []
    for family in default_families():
        values = family.values(solution.report.evaluation, context)
        if values.size and float(values.min()) < BINDING_TOLERANCE:
            binding.append(family.name)
    return binding, [name for name, _ in solution.report.violations]


def _row(task: VariantTask, target: float | None, setting: str, solution, message: str,
         elapsed: float, iterations: int | None = None, timed_out: bool = False,
         restarted_from: str = "") -> dict[str, Any]:
    """One row of results.csv.

    ``iterations``: SQP iterations of the row (a prescribed speed's continuation included);
    None: the solution's own. ``timed_out``: a wall-clock limit ended a solve of the row.
    ``restarted_from``: the target velocity whose solution a free optimum was re-solved from.
    """
    name, parameter, level, changes = task.variant
    row: dict[str, Any] = {
        "variant": name, "parameter": parameter, "level": level, "changes": changes,
        "target_velocity": FREE if target is None else repr(float(target)),
        "step_duration_setting": setting,
        "status": STATUS_TIME_LIMIT if timed_out else STATUS_OK, "feasible": False,
        "converged": False, "cost": math.nan, "step_length": math.nan, "velocity": math.nan,
        "step_duration": math.nan, "binding": "", "violated": "",
        **{f"margin_{family}": math.nan for family in MARGIN_FAMILIES},
        "restarted_from": restarted_from, "iterations": iterations or 0,
        "solve_time_s": elapsed, "worker_pid": os.getpid(), "message": message}
    if solution is None:
        return row
    step = solution.half_step
    binding, violated = _binding(solution)
    row.update(feasible=bool(solution.success), converged=bool(solution.converged),
               cost=float(solution.report.cost), step_length=float(step.step_length),
               velocity=float(step.velocity), step_duration=float(step.duration),
               binding=";".join(binding), violated=";".join(violated),
               iterations=int(solution.iterations if iterations is None else iterations))
    for family in MARGIN_FAMILIES:
        row[f"margin_{family}"] = float(solution.report.margins.get(family, math.nan))
    return row


def _outward(speeds: Sequence[float], pivot: float) -> list[list[float]]:
    """Two chains leaving ``pivot``: the speeds below it downwards, the others upwards."""
    ordered = sorted(float(v) for v in speeds)
    return [chain for chain in ([v for v in reversed(ordered) if v < pivot],
                                [v for v in ordered if v >= pivot]) if chain]


def _restart_free(robot, options, free, best, started: float, task: VariantTask,
                  setting: str) -> dict[str, Any]:
    """Return the free optimum's row: the better of ``free`` and a re-solve from ``best``.

    Args:
        robot: the variant's biped.
        options: the free problem's options (no target velocity).
        free: the :class:`~spejbl_gait_planner.planning.PlanOutcome` of the free optimum.
        best: (target velocity, solution) of the cheapest verified prescribed speed, or None.
        started: ``time.monotonic()`` when the free optimum's first solve started.
        task: the variant's task.
        setting: label of the step-duration setting.
    """
    from spejbl_gait_planner.errors import GaitPlannerError
    from spejbl_gait_planner.solve.solver import solve

    solution, message = free.solution, free.message
    if free.success:  # plan's message quotes the solve time
        message = "verified feasible: " + free.solution.solver_message
    iterations = None if solution is None else solution.iterations
    restarted_from = ""
    if best is not None:
        velocity, start = best
        try:
            again = solve(robot, options, x0=start.x, raise_on_failure=False)
        except GaitPlannerError as error:
            message += f"; re-solve from the {velocity:g} m/s solution failed: {error}"
        else:
            iterations = (iterations or 0) + again.iterations
            first = free.solution.report.cost if free.success else math.inf
            if again.success and again.report.cost < first * (1.0 - RESTART_IMPROVEMENT):
                before = f"J = {first:.6g}" if free.success else free.message
                message = (f"verified feasible: {again.solver_message}; re-solved from the "
                           f"{velocity:g} m/s solution: J = {again.report.cost:.6g} (from the "
                           f"initial walk: {before})")
                solution, restarted_from = again, repr(float(velocity))
            else:
                verdict = (f"J = {again.report.cost:.6g}" if again.success
                           else "not verified feasible")
                message += f"; a re-solve from the {velocity:g} m/s solution: {verdict}, kept"
    timed_out = solution is not None and solution.stopped_at_time_limit
    return _row(task, None, setting, solution, message, time.monotonic() - started,
                iterations=iterations, timed_out=timed_out, restarted_from=restarted_from)


def solve_variant(task: VariantTask) -> list[dict[str, Any]]:
    """Solve one variant: free optimum and every prescribed speed, per Ts setting (a worker).

    Every solve ends on its iteration limit or on convergence, and every prescribed speed on
    ``point_iteration_budget`` at the latest, so the rows depend on the task alone; only
    ``max_solve_time``, a safety net, is wall-clock time (rows it ended: ``time_limit``).
    The prescribed speeds start from the first free optimum; the free optimum's row is the
    better of it and its re-solve from the cheapest verified prescribed speed.

    Returns:
        one row per (target velocity or free, Ts setting), free first.
    """
    from spejbl_gait_planner.options import gait_options_from_mapping
    from spejbl_gait_planner.planning import plan, PlanRequest, resolve_options
    from spejbl_gait_planner.robot.config import robot_config_from_mapping
    from spejbl_gait_planner.robot.model import build_robot_model
    from spejbl_gait_planner.studies.sweep import solve_point

    robot = build_robot_model(robot_config_from_mapping(task.robot))
    base = gait_options_from_mapping(task.gait).with_solver(
        max_iterations=task.max_iterations, max_solve_time=task.max_solve_time)
    rows = []
    for setting, duration in step_duration_settings(task):
        if duration is None:  # Ts a variable in the bounds, from the gait file's Ts
            options = base.with_step_duration_bounds(task.step_duration_bounds)
            request = PlanRequest()
        else:
            options = base.with_step_duration_bounds(None).with_overrides(
                step_duration=duration)
            request = PlanRequest(step_duration=duration)
        started = time.monotonic()
        free = plan(robot, request, options)
        free_elapsed = time.monotonic() - started
        anchor = None
        if free.success:
            anchor = (free.solution.half_step.velocity, free.solution.x)
        pivot = anchor[0] if anchor is not None else float(np.median(task.speeds or [0.0]))
        speed_rows, best = [], None
        for chain in _outward(task.speeds, pivot):
            warm = anchor
            for velocity in chain:
                point_started = time.monotonic()
                point = solve_point(robot, options, velocity, options.step_duration, warm,
                                    iteration_budget=task.point_iteration_budget)
                message = point.message
                if point.solution is not None:
                    warm = (velocity, point.solution.x)
                    message = "verified feasible: " + message
                    if best is None or point.solution.report.cost < best[1].report.cost:
                        best = (velocity, point.solution)
                message += (f" ({point.iterations} iterations in {point.solves} "
                            f"solve{'s' if point.solves != 1 else ''}; budget "
                            f"{task.point_iteration_budget})")
                speed_rows.append(_row(task, velocity, setting, point.last_attempt, message,
                                       time.monotonic() - point_started,
                                       iterations=point.iterations,
                                       timed_out=point.stopped_at_time_limit))
        restart_started = time.monotonic() - free_elapsed
        rows.append(_restart_free(robot, resolve_options(request, options), free, best,
                                  restart_started, task, setting))
        rows.extend(speed_rows)
    return rows


def failed_rows(study: Study, variant: Variant, error: BaseException) -> list[dict[str, Any]]:
    """Return the rows of a variant whose task failed (status failed, the error as message)."""
    task = make_task(study, variant)
    rows = []
    for _, target, setting in sorted(expected_keys(study, variant)):
        row = _row(task, None if target == FREE else float(target), setting, None,
                   f"task failed: {type(error).__name__}: {error}", 0.0)
        row.update(status=STATUS_FAILED, worker_pid="")
        rows.append(row)
    return rows
