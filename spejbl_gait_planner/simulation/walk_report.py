"""Verdict and figures of merit of a simulated walk file (issue 21 item 6).

``ended_standing``: the robot did not fall, and over the last ``STANDING_WINDOW_S`` of the
simulation both soles carry at least ``CONTACT_FRACTION`` of the body weight on average and the
pelvis origin moves slower than ``STANDING_SPEED``. Drifts compare the simulated pelvis at the
end with the file's last row: heading drift is the yaw difference, lateral drift the offset
across the planned direction of travel (the first row's pelvis heading when the walk does not
travel). The heading changes are the unwrapped pelvis yaw changes of the simulation and of the
file (first to last row); the end position error is the horizontal distance of the simulated
pelvis at the end from the last row's, next to the planned path length (``walk.walk_path``: the
sole-midpoint polyline). A stance phase is a run of rows with one ``stance`` value between
impacts; its slip is the largest horizontal displacement of a stance sole frame origin from
where it is ``slip_settle`` after the phase starts. The hold after the last row is a phase of
its own (``hold``, the last row's stance): ``max_stance_slip_mm`` is the largest slip of all
phases, ``max_walk_slip_mm`` that of the file's phases and ``hold_slip_mm`` that of the hold.
An impact peak is the largest normal force on the landing sole in ``[t - impact_window / 2, t +
impact_window]``, divided by the body weight.
Units: SI; ``*_deg`` in degrees, ``*_mm`` in millimetres.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
import math
from typing import Any

import numpy as np

from spejbl_gait_planner.simulation.controller import roll_pitch_yaw
from spejbl_gait_planner.simulation.run import SimulationSettings, SimulationTrace
from spejbl_gait_planner.walk.walk_path import heading_change
from spejbl_gait_planner.walk.walk_csv import WalkTable

#: The end of the simulation that decides ``ended_standing`` [s], the pelvis speed limit
#: [m/s] in it, and the smallest mean normal force per sole [body weights].
STANDING_WINDOW_S, STANDING_SPEED, CONTACT_FRACTION = 0.2, 0.01, 0.05
#: Sole indices of the ``stance`` values.
STANCE_SOLES = {"r": (0,), "l": (1,), "both": (0, 1)}
#: Phase name of the hold after the last row in the report.
HOLD_PHASE = "hold"


@dataclass(frozen=True)
class StancePhase:
    """One stance phase of the file and the slip of its stance sole(s)."""

    phase: str
    stance: str
    start_s: float
    end_s: float
    slip_mm: float


@dataclass(frozen=True)
class WalkSimulationReport:
    """The figures of merit of the module docstring (JSON-ready through :meth:`to_dict`)."""

    ended_standing: bool
    fell: bool
    fell_at_s: float | None
    walk_duration_s: float
    hold_s: float
    simulated_time_s: float
    planned_distance_m: float
    distance_m: float
    heading_drift_deg: float
    lateral_drift_m: float
    max_stance_slip_mm: float
    max_walk_slip_mm: float
    hold_slip_mm: float
    impact_times_s: list[float]
    impact_peak_body_weights: list[float]
    max_torso_roll_deg: float
    max_torso_pitch_deg: float
    planned_max_torso_roll_deg: float
    planned_max_torso_pitch_deg: float
    final_max_pelvis_speed_m_s: float
    final_normal_force_body_weights: list[float]
    max_tracking_error_rad: float
    torque_saturation_fraction: float
    body_weight_N: float
    stance_phases: list[StancePhase] = field(default_factory=list)
    planned_heading_change_deg: float = 0.0
    heading_change_deg: float = 0.0
    planned_path_length_m: float = 0.0
    end_position_error_m: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Return the report as plain JSON-ready types."""
        return asdict(self)


def stance_phases(table: WalkTable) -> list[tuple[int, int]]:
    """Row ranges [first, end) of the stance phases (runs of one stance between impacts)."""
    starts = [0] + [i for i in range(1, len(table))
                    if table.stance[i] != table.stance[i - 1] or table.t[i] == table.t[i - 1]]
    return list(zip(starts, starts[1:] + [len(table)]))


def _slips(trace: SimulationTrace, table: WalkTable, rows: np.ndarray, holding: np.ndarray,
           settle: float) -> list[StancePhase]:
    segments = [(table.phase[first], table.stance[first], float(table.t[first]),
                 (rows >= first) & (rows < end) & ~holding)
                for first, end in stance_phases(table)]
    segments.append((HOLD_PHASE, table.stance[-1], float(table.t[-1]), holding))
    phases = []
    for phase, stance, start, inside in segments:
        window = inside & (trace.times >= start + settle - 1e-12)
        if not window.any():
            continue
        soles = trace.soles[window][:, STANCE_SOLES[stance], :2]
        slip = float(np.linalg.norm(soles - soles[0], axis=-1).max())
        phases.append(StancePhase(phase=phase, stance=stance, start_s=start,
                                  end_s=float(trace.times[inside][-1]), slip_mm=1e3 * slip))
    return phases


def _impacts(trace: SimulationTrace, table: WalkTable, weight: float,
             settings: SimulationSettings) -> tuple[list[float], list[float]]:
    times, peaks = [], []
    for row in table.impacts:
        moment = float(table.t[row])
        window = ((trace.times >= moment - 0.5 * settings.impact_window)
                  & (trace.times <= moment + settings.impact_window))
        if not window.any():
            break
        before, after = table.stance[row], table.stance[row + 1]
        if after == "both":
            landing = 1 if before == "r" else 0
        else:
            landing = STANCE_SOLES[after][0]
        times.append(moment)
        peaks.append(float(trace.normal_force[window, landing].max()) / weight)
    return times, peaks


def walk_report(trace: SimulationTrace, pelvis_velocity: np.ndarray, table: WalkTable,
                rows: np.ndarray, holding: np.ndarray, weight: float,
                settings: SimulationSettings, hold_s: float,
                fell_at: float | None, path_length: float = 0.0) -> WalkSimulationReport:
    """Compute the report of a simulated walk file.

    Args:
        trace: the simulation's time series (times in the file's time).
        pelvis_velocity: (M, 3) linear velocity of the pelvis origin [m/s] per sample.
        table: the walk file.
        rows: (M,) the file row at or before each sample.
        holding: (M,) the sample lies in the hold after the last row.
        weight: body weight [N].
        settings: the settings of the simulation (slip, impact and force windows).
        hold_s: the hold after the last row [s].
        fell_at: time of the fall [s], or None.
        path_length: the planned path length [m] (``walk_path.planned_path_length``).
    """
    times = trace.times
    start, end = trace.pelvis[0, :2, 3], trace.pelvis[-1, :2, 3]
    plan_start, plan_end = table.pelvis_position[0, :2], table.pelvis_position[-1, :2]
    planned = float(np.linalg.norm(plan_end - plan_start))
    if planned > 1e-3:
        direction = (plan_end - plan_start) / planned
    else:
        heading = trace.pelvis_plan[0, :2, 0]
        direction = heading / max(float(np.linalg.norm(heading)), 1e-12)
    offset = end - plan_end
    lateral = float(direction[0] * offset[1] - direction[1] * offset[0])
    angles = roll_pitch_yaw(trace.pelvis[:, :3, :3])
    plan_angles = roll_pitch_yaw(table.pelvis_poses()[:, :3, :3])
    yaw_error = angles[-1, 2] - plan_angles[-1, 2]
    heading_drift = float((yaw_error + math.pi) % (2 * math.pi) - math.pi)
    final = times >= times[-1] - STANDING_WINDOW_S - 1e-12
    speed = float(np.linalg.norm(pelvis_velocity[final], axis=1).max())
    forces = (trace.normal_force[final].mean(axis=0) / weight).tolist()
    ended_standing = (fell_at is None and speed < STANDING_SPEED
                      and min(forces) >= CONTACT_FRACTION)
    phases = _slips(trace, table, rows, holding, settings.slip_settle)
    impact_times, peaks = _impacts(trace, table, weight, settings)
    return WalkSimulationReport(
        ended_standing=bool(ended_standing), fell=fell_at is not None, fell_at_s=fell_at,
        walk_duration_s=float(table.t[-1] - table.t[0]), hold_s=hold_s,
        simulated_time_s=float(times[-1] - times[0]), planned_distance_m=planned,
        distance_m=float(np.linalg.norm(end - start)),
        heading_drift_deg=math.degrees(heading_drift), lateral_drift_m=lateral,
        max_stance_slip_mm=max((p.slip_mm for p in phases), default=0.0),
        max_walk_slip_mm=max((p.slip_mm for p in phases if p.phase != HOLD_PHASE),
                             default=0.0),
        hold_slip_mm=max((p.slip_mm for p in phases if p.phase == HOLD_PHASE), default=0.0),
        impact_times_s=impact_times, impact_peak_body_weights=peaks,
        max_torso_roll_deg=math.degrees(float(np.abs(angles[:, 0]).max())),
        max_torso_pitch_deg=math.degrees(float(np.abs(angles[:, 1]).max())),
        planned_max_torso_roll_deg=math.degrees(float(np.abs(plan_angles[:, 0]).max())),
        planned_max_torso_pitch_deg=math.degrees(float(np.abs(plan_angles[:, 1]).max())),
        final_max_pelvis_speed_m_s=speed, final_normal_force_body_weights=forces,
        max_tracking_error_rad=float(np.abs(trace.q - trace.q_plan).max()),
        torque_saturation_fraction=float(trace.saturated[:-1].mean())
        if trace.saturated.size > 1 else 0.0,
        body_weight_N=float(weight), stance_phases=phases,
        planned_heading_change_deg=math.degrees(heading_change(plan_angles[:, 2])),
        heading_change_deg=math.degrees(heading_change(angles[:, 2])),
        planned_path_length_m=float(path_length),
        end_position_error_m=float(np.linalg.norm(offset)))


__all__ = ["CONTACT_FRACTION", "HOLD_PHASE", "STANDING_SPEED", "STANDING_WINDOW_S", "StancePhase",
           "WalkSimulationReport", "stance_phases", "walk_report"]
