"""Speed sweep (paper fig. 6): J against prescribed average velocity, in parallel chains.

The free optimum (velocity not prescribed) is solved first; the prescribed velocities are
split into chains that walk away from its velocity (downwards and upwards), one chain per
worker process, each point warm-starting from its neighbour's solution. A point that fails
is approached again through intermediate velocities (continuation); past a failed point, the
chain tries each further velocity once, directly (a chain walks away from the optimum, so
points beyond a failure rarely succeed, and the continuation would spend its whole budget on
each). A point's budget is counted in SQP iterations (``POINT_ITERATION_BUDGET``), so a sweep
gives the same points on a loaded machine as on an idle one. With several step
durations given, every velocity is solved for each duration and the best verified point is
kept (a scan over a set of Ts); with one duration, Ts is fixed. When the options carry Ts
bounds (``GaitOptions.step_duration_bounds``), Ts is an optimisation variable: every velocity
optimises its own Ts in the bounds (the durations are then only initial values).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
import multiprocessing
import os
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from spejbl_gait_planner.robot.config import load_robot_config, RobotConfig
from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.solve.solver import GaitSolution, solve


@dataclass(frozen=True)
class SweepPoint:
    """Outcome of one prescribed velocity.

    Attributes:
        target_velocity: prescribed average velocity [m/s].
        step_duration: Ts of the kept solution [s].
        feasible: verified feasible on the dense grid.
        cost: J [N^2 m s] (nan when no solution).
        step_length: [m] (nan when no solution).
        velocity: achieved average velocity [m/s].
        max_abs_joint_velocity: [rad/s].
        iterations: SQP iterations (summed over durations tried).
        solve_time_s: wall-clock time of the point [s].
        message: solver message or error.
    """

    target_velocity: float
    step_duration: float
    feasible: bool
    cost: float
    step_length: float
    velocity: float
    max_abs_joint_velocity: float
    iterations: int
    solve_time_s: float
    message: str


#: Intermediate velocities tried (bisection depth) before a point is declared infeasible.
CONTINUATION_DEPTH = 2
#: SQP iterations of one sweep point, continuation included (as a study's
#: ``point_iteration_budget``): an iteration budget, not a wall-clock one, so that a sweep's
#: points do not depend on the machine's load.
POINT_ITERATION_BUDGET = 1000
#: Iteration limit of one warm-started solve of a sweep point: warm-started points converge
#: in 15-45 SQP iterations (bench/results.json), so a solve that needs more than this is
#: almost always at an infeasible velocity, and the continuation takes over sooner.
POINT_MAX_ITERATIONS = 150


@dataclass(frozen=True)
class PointResult:
    """Outcome of :func:`solve_point`.

    Attributes:
        solution: the verified feasible solution at the velocity, or None.
        message: why the point ended: the message of the last solve at the velocity
            itself, or that the iteration or time budget was used up.
        last_attempt: the solution of that solve (``solution`` when feasible; an
            unverified one, with its violations, when not; None when no solve returned).
        iterations: SQP iterations of every solve of the point, continuation included.
        solves: solves started (the direct one, then the continuation's).
        stopped_at_time_limit: a wall-clock limit ended a solve or the point (``deadline``,
            or a solve's ``max_solve_time``), so the outcome depends on the machine's load.
    """

    solution: GaitSolution | None
    message: str
    last_attempt: GaitSolution | None
    iterations: int
    solves: int
    stopped_at_time_limit: bool


def solve_point(robot, options: GaitOptions, velocity: float, duration: float,
                warm: tuple[float, np.ndarray] | None, depth: int = CONTINUATION_DEPTH, *,
                iteration_budget: int | None = None,
                deadline: float | None = None) -> PointResult:
    """Solve one prescribed velocity from a warm start, bisecting towards it when it fails.

    A solve warm-started from a neighbour stops after ``POINT_MAX_ITERATIONS`` iterations
    (or ``options.solver.max_iterations`` when smaller); a failed jump is retried through
    the middle velocity, ``depth`` times nested. ``iteration_budget`` bounds the SQP
    iterations of the whole point: each solve gets at most what is left as its limit, and
    none starts once it is used up, so the outcome depends on the problem alone. (A grid
    refinement of a converged solve, rare, may take a solve past it.)

    Args:
        robot: the biped.
        options: base options (Ts bounds, if any, make Ts a variable at every solve).
        velocity: prescribed average velocity [m/s].
        duration: Ts [s] (the initial Ts when the options carry Ts bounds).
        warm: (velocity, variables) of a neighbouring solution, or None (cold start, no
            continuation).
        depth: nesting of the continuation's bisection.
        iteration_budget: SQP iterations of the point, continuation included (None: no
            bound beyond each solve's limit).
        deadline: ``time.monotonic()`` by which the point ends (None: none), a wall-clock
            budget; reaching it is reported in ``stopped_at_time_limit``.
    """
    tally = {"iterations": 0, "solves": 0, "timed_out": False, "last": None}

    def attempt(target: float, start: tuple[float, np.ndarray] | None, levels: int):
        if iteration_budget is not None and tally["iterations"] >= iteration_budget:
            return None, f"point iteration budget of {iteration_budget} used up"
        limit = options.solver.max_iterations
        if start is not None:
            limit = min(limit, POINT_MAX_ITERATIONS)
        if iteration_budget is not None:
            limit = min(limit, iteration_budget - tally["iterations"])
        solver = {"max_iterations": limit}
        if deadline is not None:
            remaining = deadline - time.monotonic()
            if remaining <= 0.05:
                tally["timed_out"] = True
                return None, "point time budget used up"
            solver["max_solve_time"] = min(options.solver.max_solve_time, remaining)
        point_options = options.with_overrides(
            step_duration=duration, target_velocity=target).with_solver(**solver)
        tally["solves"] += 1
        try:
            solution = solve(robot, point_options, x0=None if start is None else start[1],
                             raise_on_failure=False)
        except GaitPlannerError as error:
            solution, message = None, str(error)
            if target == velocity:
                tally["last"] = None
        else:
            tally["iterations"] += solution.iterations
            tally["timed_out"] = tally["timed_out"] or solution.stopped_at_time_limit
            if target == velocity:
                tally["last"] = solution
            message = solution.solver_message
            if solution.success:
                return solution, message
            if solution.report.violations:
                name, amount = solution.report.violations[0]
                message += f"; verification: {name} violated by {amount:.3g}"
        if levels <= 0 or start is None:
            return None, message
        middle = 0.5 * (start[0] + target)
        bridge, _ = attempt(middle, start, levels - 1)
        if bridge is None:
            return None, message
        return attempt(target, (middle, bridge.x), levels - 1)

    solution, message = attempt(velocity, warm, depth)
    return PointResult(solution, message, tally["last"], tally["iterations"],
                       tally["solves"], tally["timed_out"])


def _solve_chain(config: RobotConfig, options: GaitOptions, velocities: list[float],
                 durations: list[float], anchor: tuple[float, list[float]] | None
                 ) -> list[tuple[SweepPoint, list[float] | None]]:
    robot = build_robot_model(config)
    warm: dict[float, tuple[float, np.ndarray] | None] = {
        duration: (anchor[0], np.asarray(anchor[1])) if anchor is not None else None
        for duration in durations}
    points = []
    failed = False
    for velocity in velocities:
        start = time.monotonic()
        best = None
        messages = []
        # past a failed point (further from the anchor) one direct attempt, no continuation
        depth = 0 if failed else CONTINUATION_DEPTH
        for duration in durations:
            result = solve_point(robot, options, velocity, duration, warm[duration], depth,
                                 iteration_budget=POINT_ITERATION_BUDGET)
            solution = result.solution
            messages.append(f"Ts={duration:g}: {result.message}")
            if solution is not None:
                warm[duration] = (velocity, solution.x)
                if best is None or solution.report.cost < best.report.cost:
                    best = solution
        elapsed = time.monotonic() - start
        failed = failed or best is None
        if best is None:
            points.append((SweepPoint(velocity, durations[0], False, float("nan"),
                                      float("nan"), float("nan"), float("nan"), 0,
                                      elapsed, "; ".join(messages)), None))
            continue
        step = best.half_step
        max_speed = float(max(np.abs(best.report.evaluation.dq).max(),
                              np.abs(step.impact.dq_after).max()))
        points.append((SweepPoint(velocity, step.duration, True, best.report.cost,
                                  step.step_length, step.velocity, max_speed, best.iterations,
                                  elapsed, best.solver_message), best.x.tolist()))
    return points


def _chains(ordered: list[float], pivot: float, workers: int) -> list[list[float]]:
    """Split the velocities into chains that start near ``pivot`` and walk outwards."""
    below = [v for v in reversed(ordered) if v < pivot]
    above = [v for v in ordered if v >= pivot]
    chains = [chain for chain in (below, above) if chain]
    while len(chains) < workers:
        longest = max(chains, key=len)
        if len(longest) < 2:
            break
        chains.remove(longest)
        half = (len(longest) + 1) // 2
        chains.extend([longest[:half], longest[half:]])
    return chains


def run_sweep(config: RobotConfig | None, options: GaitOptions, velocities: Sequence[float],
              durations: Sequence[float] | None = None, workers: int | None = None
              ) -> tuple[list[SweepPoint], int]:
    """Solve every prescribed velocity; returns the points (sorted by velocity) and workers.

    Args:
        config: robot description (default: the packaged SPEJBL).
        options: base options (their step duration is used when ``durations`` is None).
        velocities: prescribed average velocities [m/s], each > 0.
        durations: step durations to try for each velocity [s] (initial values of Ts when
            the options carry Ts bounds).
        workers: worker processes (default: the number of cores).
    """
    config = config if config is not None else load_robot_config()
    ordered = sorted(float(v) for v in velocities)
    if not ordered or any(not np.isfinite(v) or v <= 0 for v in ordered):
        raise ValueError(f"velocities must be finite and > 0, got {list(velocities)!r}")
    durations = list(durations) if durations else [options.step_duration]
    free = solve(build_robot_model(config),
                 options.with_overrides(step_duration=durations[0], target_velocity=None),
                 raise_on_failure=False)
    anchor = (free.half_step.velocity, free.x.tolist()) if free.success else None
    pivot = anchor[0] if anchor is not None else ordered[len(ordered) // 2]
    chains = _chains(ordered, pivot, max(1, workers or os.cpu_count() or 1))
    workers = len(chains)
    if workers == 1:
        results = [_solve_chain(config, options, chains[0], durations, anchor)]
    else:
        # spawn, not fork: the caller may be multi-threaded (a ROS node, a test runner)
        with ProcessPoolExecutor(max_workers=workers,
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_solve_chain, config, options, chain, durations, anchor)
                       for chain in chains]
            results = [future.result() for future in futures]
    points = [point for chain in results for point, _ in chain]
    return sorted(points, key=lambda p: p.target_velocity), workers


def write_sweep_csv(points: Sequence[SweepPoint], path: Path) -> None:
    """Write sweep.csv (one row per prescribed velocity)."""
    from spejbl_gait_planner.walk.results import write_atomic

    fields = list(SweepPoint.__dataclass_fields__)
    lines = [",".join(fields)]
    for point in points:
        values = []
        for name in fields:
            value = getattr(point, name)
            if isinstance(value, str):
                value = '"' + value.replace('"', "'") + '"'
            values.append(str(value))
        lines.append(",".join(values))
    write_atomic(Path(path), "\n".join(lines) + "\n")


def highest_feasible_velocity(points: Sequence[SweepPoint]) -> float | None:
    """Largest prescribed velocity with a verified feasible gait, or None."""
    feasible = [p.target_velocity for p in points if p.feasible]
    return max(feasible) if feasible else None
