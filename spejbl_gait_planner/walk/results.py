"""Export of a solved gait: summary (JSON), 1 kHz trajectory (CSV), headline comparison.

All exported data follow REP 103 (x forward, y left, z up), SI units, radians. The right
foot is the stance foot of the exported half step; wrenches are the ground's action on it
at the origin of ``r_sole`` in ``r_sole`` axes.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
import tempfile
from typing import Any

import numpy as np

from spejbl_gait_planner.nlp.terms import EQUALITY_TOLERANCE, INEQUALITY_TOLERANCE
from spejbl_gait_planner.robot.dynamics import center_of_pressure
from spejbl_gait_planner.robot.model import JOINT_NAMES
from spejbl_gait_planner.solve.solver import GaitSolution

#: The paper's SPEJBL result (section 5) that every release is compared to.
PAPER_REFERENCE: dict[str, float] = {
    "step_duration": 0.58,
    "step_length": 0.366,
    "velocity": 0.6323,
    "mean_normal_force": 20.0,
    "weight": 2.1385 * 9.81,
    "max_feasible_velocity": 0.73,
}


def mean_normal_force(solution: GaitSolution) -> float:
    """Time average of the stance-foot normal force over the half step [N]."""
    ev = solution.report.evaluation
    return float(np.trapezoid(ev.wrench[:, 2], ev.times) / solution.half_step.duration)


def summary(solution: GaitSolution) -> dict[str, Any]:
    """Headline numbers and verified margins of a solution (JSON-ready, SI units)."""
    report = solution.report
    ev = report.evaluation
    step = solution.half_step
    margins = report.margins
    return {
        "success": bool(solution.success),
        "converged": bool(solution.converged),
        "feasible": bool(report.feasible),
        "solver_message": solution.solver_message,
        "mode": ("velocity prescribed" if solution.options.target_velocity is not None
                 else "step duration fixed, velocity free"),
        "step_duration": step.duration,
        "step_length": step.step_length,
        "velocity": step.velocity,
        "target_velocity": solution.options.target_velocity,
        "friction_coefficient": solution.friction,
        "cost": report.cost,
        "mean_normal_force": mean_normal_force(solution),
        "weight": solution.robot.weight,
        "max_abs_torque": float(np.abs(ev.torque).max()),
        "max_abs_joint_velocity": float(max(np.abs(ev.dq).max(),
                                            np.abs(step.impact.dq_after).max())),
        "min_torque_margin": margins["torque"],
        "min_velocity_margin": margins["joint_velocity"],
        "min_joint_limit_margin": margins["joint_limits"],
        "min_cop_margin": margins["cop"],
        "min_friction_margin": margins["friction"],
        "min_impact_friction_margin": margins["impact_friction"],
        "min_clearance": margins["clearance"],
        "cyclic_residual": report.cyclic_residual,
        "iterations": solution.iterations,
        "solve_time_s": solution.solve_time,
        "margins": dict(margins),
        "margin_units": dict(report.units),
        "verification": {
            "rate_hz": report.rate,
            "verdict": report.verdict(),
            "row_tolerance": {"inequality": INEQUALITY_TOLERANCE, "equality": EQUALITY_TOLERANCE},
            "margin_tolerances": dict(report.tolerances),
            "negative_margins_within_tolerance": report.within_tolerance()},
        "violations": [{"constraint": name, "scaled_amount": amount}
                       for name, amount in report.violations],
        "impact": {
            "impulse_N_s": step.impact.impulse[:3].tolist(),
            "angular_impulse_N_m_s": step.impact.impulse[3:].tolist(),
            "kinetic_energy_before_J": step.impact.kinetic_energy_before,
            "kinetic_energy_after_J": step.impact.kinetic_energy_after,
        },
        "parameters": solution.x.tolist(),
        "double_support_pose": {k: float(v) for k, v in vars(step.parameters.pose).items()},
        "paper": dict(PAPER_REFERENCE),
    }


def trajectory_columns() -> list[str]:
    """Column names of trajectory.csv."""
    columns = ["t"]
    for prefix in ("q", "dq", "ddq", "tau"):
        columns.extend(f"{prefix}_{name}" for name in JOINT_NAMES)
    columns.extend(["f_x", "f_y", "f_z", "m_x", "m_y", "m_z", "cop_x", "cop_y"])
    return columns


def trajectory_table(solution: GaitSolution) -> np.ndarray:
    """Stack the dense (1 kHz) samples into a (N, 59) array in ``trajectory_columns`` order."""
    ev = solution.report.evaluation
    cop = center_of_pressure(ev.wrench[:, :3], ev.wrench[:, 3:])
    return np.column_stack([ev.times, ev.q, ev.dq, ev.ddq, ev.torque, ev.wrench, cop])


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value)}")


def _finite_or_none(data: Any) -> Any:
    if isinstance(data, float) and not math.isfinite(data):
        return None
    if isinstance(data, dict):
        return {k: _finite_or_none(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_finite_or_none(v) for v in data]
    return data


def write_atomic(path: Path, text: str) -> None:
    """Write text to ``path`` through a temporary file and a rename (never half-written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="") as stream:
            stream.write(text)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def summary_json(data: dict[str, Any]) -> str:
    """Serialise a summary (non-finite numbers become null)."""
    return json.dumps(_finite_or_none(data), indent=2, default=_json_default) + "\n"


def write_summary(solution: GaitSolution, path: Path) -> dict[str, Any]:
    """Write summary.json and return the summary."""
    data = summary(solution)
    write_atomic(path, summary_json(data))
    return data


def write_trajectory_csv(solution: GaitSolution, path: Path) -> None:
    """Write the 1 kHz trajectory table as CSV (header row, full float precision)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(trajectory_columns())
    for row in trajectory_table(solution):
        writer.writerow([repr(float(v)) for v in row])
    write_atomic(path, buffer.getvalue())


def headline_table(data: dict[str, Any], max_feasible_velocity: float | None = None) -> str:
    """Plain-text comparison of the headline numbers with the paper's."""
    paper = PAPER_REFERENCE
    rows = [
        ("step duration Ts [s]", data["step_duration"], paper["step_duration"]),
        ("step length d [m]", data["step_length"], paper["step_length"]),
        ("velocity [m/s]", data["velocity"], paper["velocity"]),
        ("mean normal force [N]", data["mean_normal_force"], paper["mean_normal_force"]),
        ("weight [N]", data["weight"], paper["weight"]),
        ("criterion J [N^2 m s]", data["cost"], float("nan")),
    ]
    if max_feasible_velocity is not None:
        rows.append(("highest feasible speed [m/s]", max_feasible_velocity,
                     paper["max_feasible_velocity"]))
    lines = [f"{'quantity':<30} {'ours':>10} {'paper':>10}"]
    for label, ours, theirs in rows:
        theirs_text = "-" if math.isnan(theirs) else f"{theirs:.4g}"
        lines.append(f"{label:<30} {ours:>10.4g} {theirs_text:>10}")
    return "\n".join(lines)
