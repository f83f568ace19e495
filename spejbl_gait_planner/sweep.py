"""Speed sweep (paper fig. 6): J against prescribed average velocity, in parallel chains.

The velocities are sorted and split into contiguous chains, one per worker process; inside
a chain each point warm-starts from its neighbour's solution. With several step durations
given, every velocity is solved for each duration and the best verified point is kept
("Ts free" mode, a scan over a bounded set); with one duration, Ts is fixed.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
import os
import time
from pathlib import Path
from typing import Sequence

import numpy as np

from .config import load_robot_config, RobotConfig
from .errors import GaitPlannerError
from .model import build_robot_model
from .options import GaitOptions
from .solver import solve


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


def _solve_chain(config: RobotConfig, options: GaitOptions, velocities: list[float],
                 durations: list[float]) -> list[tuple[SweepPoint, list[float] | None]]:
    robot = build_robot_model(config)
    warm: dict[float, np.ndarray | None] = {duration: None for duration in durations}
    points = []
    for velocity in velocities:
        start = time.monotonic()
        best = None
        iterations = 0
        messages = []
        for duration in durations:
            point_options = options.with_overrides(step_duration=duration,
                                                   target_velocity=velocity)
            try:
                solution = solve(robot, point_options, x0=warm[duration],
                                 raise_on_failure=False)
            except GaitPlannerError as error:
                messages.append(f"Ts={duration:g}: {error}")
                continue
            iterations += solution.iterations
            messages.append(f"Ts={duration:g}: {solution.solver_message}")
            if solution.success:
                warm[duration] = solution.x
                if best is None or solution.report.cost < best.report.cost:
                    best = solution
        elapsed = time.monotonic() - start
        if best is None:
            points.append((SweepPoint(velocity, durations[0], False, float("nan"),
                                      float("nan"), float("nan"), float("nan"), iterations,
                                      elapsed, "; ".join(messages)), None))
            continue
        step = best.half_step
        max_speed = float(max(np.abs(best.report.evaluation.dq).max(),
                              np.abs(step.impact.dq_after).max()))
        points.append((SweepPoint(velocity, step.duration, True, best.report.cost,
                                  step.step_length, step.velocity, max_speed, iterations,
                                  elapsed, best.solver_message), best.x.tolist()))
    return points


def run_sweep(config: RobotConfig | None, options: GaitOptions, velocities: Sequence[float],
              durations: Sequence[float] | None = None, workers: int | None = None
              ) -> tuple[list[SweepPoint], int]:
    """Solve every prescribed velocity; returns the points (sorted by velocity) and workers.

    Args:
        config: robot description (default: the packaged SPEJBL).
        options: base options (their step duration is used when ``durations`` is None).
        velocities: prescribed average velocities [m/s], each > 0.
        durations: step durations to try for each velocity [s].
        workers: worker processes (default: the number of cores).
    """
    config = config if config is not None else load_robot_config()
    ordered = sorted(float(v) for v in velocities)
    if not ordered or any(not np.isfinite(v) or v <= 0 for v in ordered):
        raise ValueError(f"velocities must be finite and > 0, got {list(velocities)!r}")
    durations = list(durations) if durations else [options.step_duration]
    workers = max(1, min(workers or os.cpu_count() or 1, len(ordered)))
    chains = [list(chunk) for chunk in np.array_split(np.array(ordered), workers)]
    chains = [[float(v) for v in chain] for chain in chains if len(chain)]
    if workers == 1:
        results = [_solve_chain(config, options, chains[0], durations)]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(_solve_chain, config, options, chain, durations)
                       for chain in chains]
            results = [future.result() for future in futures]
    points = [point for chain in results for point, _ in chain]
    return sorted(points, key=lambda p: p.target_velocity), workers


def write_sweep_csv(points: Sequence[SweepPoint], path: Path) -> None:
    """Write sweep.csv (one row per prescribed velocity)."""
    from .results import write_atomic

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
