"""Export of a solved stride: summary (JSON) and its 1 kHz joint trajectory (CSV).

REP 103 axes, SI units, radians. Both half steps are exported as the robot moves: the
left-stance half step's samples (planned as the mirror image, module ``gait.stride``) are
mapped back by the leg exchange E to the robot's joints (URDF names), as the odd half steps
of a walk are; each half step's wrench is the ground's action on its stance sole, at that
sole's origin, in its axes (the left sole's y and the x, z moments flip in the mirror).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from spejbl_gait_planner.gait.stride import STANCES
from spejbl_gait_planner.nlp.terms import EQUALITY_TOLERANCE, INEQUALITY_TOLERANCE
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.solve.stride_solver import StrideSolution
from spejbl_gait_planner.walk.results import summary_json, write_atomic

#: Sign of the wrench components (f_x, f_y, f_z, m_x, m_y, m_z) under the sagittal mirror.
_MIRROR_WRENCH = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def stride_summary(solution: StrideSolution) -> dict[str, Any]:
    """Return the stride's headline numbers, verdict and margins (JSON-ready, SI units)."""
    report, stride, command = solution.report, solution.stride, solution.command
    half_steps = {}
    for stance, step, verification in zip(STANCES, stride.half_steps, report.half_steps):
        half_steps[stance] = {
            "feasible": bool(verification.feasible), "verdict": verification.verdict(),
            "boundary_residual": verification.cyclic_residual,
            "margins": dict(verification.margins),
            "margin_tolerances": dict(verification.tolerances),
            "violations": [{"constraint": name, "scaled_amount": amount}
                           for name, amount in verification.violations],
            "double_support_pose": {k: float(v) for k, v in vars(step.parameters.pose).items()}}
    return {
        "success": bool(solution.success), "converged": bool(solution.converged),
        "feasible": bool(report.feasible), "solver_message": solution.solver_message,
        "command": {"forward_velocity": command.forward_velocity,
                    "lateral_velocity": command.lateral_velocity,
                    "turn_rate": command.turn_rate},
        "step_duration": stride.duration,
        "stride_duration": 2.0 * stride.duration,
        "heading_change_per_stride": report.heading_change,
        "commanded_heading_change": report.commanded_heading,
        "heading_error": report.heading_error,
        "velocity": {"forward": float(report.twist[0]), "lateral": float(report.twist[1]),
                     "turn_rate": float(report.twist[2])},
        "path_length_per_stride": report.path_length,
        "cost": report.cost, "cost_unit": report.cost_unit,
        "cost_normalisation": "per time (2 Ts)" if command.in_place
        else "per path length of the stride",
        "periodic_residual": report.periodic_residual,
        "friction_coefficient": solution.friction,
        "iterations": solution.iterations, "solve_time_s": solution.solve_time,
        "margins": report.margins,
        "margin_units": dict(report.half_steps[0].units),
        "verification": {"rate_hz": report.half_steps[0].rate, "verdict": report.verdict(),
                         "row_tolerance": {"inequality": INEQUALITY_TOLERANCE,
                                           "equality": EQUALITY_TOLERANCE}},
        "half_steps": half_steps,
        "variables": solution.x.tolist(),
    }


def stride_columns() -> list[str]:
    """Return the column names of stride.csv."""
    columns = ["t", "stance"]
    for prefix in ("q", "dq", "tau"):
        columns.extend(f"{prefix}_{name}" for name in JOINT_NAMES)
    columns.extend(["f_x", "f_y", "f_z", "m_x", "m_y", "m_z"])
    return columns


def stride_rows(solution: StrideSolution) -> list[list[Any]]:
    """Return the dense samples of both half steps as rows in ``stride_columns`` order.

    t runs over the stride [0, 2 Ts]; the impact instant between the half steps appears
    twice (the end of the right stance, then the start of the left stance).
    """
    exchange = solution.robot.exchange
    rows = []
    for k, (stance, report) in enumerate(zip(STANCES, solution.report.half_steps)):
        ev = report.evaluation
        mirror = exchange if k else np.eye(12)
        wrench = ev.wrench * (_MIRROR_WRENCH if k else 1.0)
        block = np.column_stack([ev.q @ mirror.T, ev.dq @ mirror.T, ev.torque @ mirror.T,
                                 wrench])
        times = ev.times + k * solution.stride.duration
        rows += [[float(t), stance[0], *map(float, values)] for t, values in zip(times, block)]
    return rows


def write_stride_outputs(solution: StrideSolution, directory: Path) -> dict[str, Any]:
    """Write ``summary.json`` and ``stride.csv`` into ``directory``; return the summary."""
    directory = Path(directory)
    data = stride_summary(solution)
    write_atomic(directory / "summary.json", summary_json(data))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(stride_columns())
    writer.writerows(stride_rows(solution))
    write_atomic(directory / "stride.csv", buffer.getvalue())
    return data


__all__ = ["stride_columns", "stride_rows", "stride_summary", "write_stride_outputs"]
