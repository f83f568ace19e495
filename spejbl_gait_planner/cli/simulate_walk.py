"""``spejbl-gait simulate DIR`` on a walk directory (``DIR/walk.csv``): MuJoCo from its first row.

Exit codes: 0 the robot ended standing; 1 it fell or did not come to rest; 2 bad input.
"""

from __future__ import annotations

import argparse

from spejbl_gait_planner.errors import EXIT_INFEASIBLE, EXIT_OK
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.simulation.run import SimulationSettings
from spejbl_gait_planner.simulation.walk_file import OUTPUT_DIR, simulate_walk_directory

__all__ = ["run_simulate_walk"]


def _percent(report) -> str:
    length = report.planned_path_length_m
    return f"{100 * report.end_position_error_m / length:.1f} %" if length > 0 else "-"


def run_simulate_walk(args: argparse.Namespace, settings: SimulationSettings) -> int:
    """Simulate ``args.plan_dir/walk.csv`` with ``settings``, print the report; exit code."""
    robot = build_robot_model(load_robot_config(args.config))
    out = args.out if args.out is not None else args.plan_dir / OUTPUT_DIR
    result = simulate_walk_directory(args.plan_dir, robot, settings,
                                     out_dir=out, figures=not args.no_figures)
    r = result.report
    if r.fell:
        verdict = f"FELL at t = {r.fell_at_s:.3f} s"
    elif r.ended_standing:
        verdict = "ended standing"
    else:
        verdict = "did NOT end standing (still moving or not on both soles)"
    peak = max(r.impact_peak_body_weights, default=None)
    print(f"MuJoCo, walk file ({r.walk_duration_s:.3f} s + hold {r.hold_s:.2f} s): {verdict}\n"
          f"  distance {r.distance_m:.4f} m (planned {r.planned_distance_m:.4f} m), lateral "
          f"drift {1000 * r.lateral_drift_m:+.1f} mm, heading drift "
          f"{r.heading_drift_deg:+.2f} deg\n"
          f"  heading change {r.heading_change_deg:+.2f} deg (planned "
          f"{r.planned_heading_change_deg:+.2f} deg), end position error "
          f"{r.end_position_error_m:.4f} m ({_percent(r)} of the planned path length "
          f"{r.planned_path_length_m:.4f} m)\n"
          f"  stance slip {r.max_walk_slip_mm:.2f} mm walking, {r.hold_slip_mm:.2f} mm in the "
          f"hold, impact peak "
          f"{'-' if peak is None else '%.2f' % peak} x body weight, torso roll "
          f"{r.max_torso_roll_deg:.1f} deg, pitch {r.max_torso_pitch_deg:.1f} deg\n"
          f"files in {out}")
    return EXIT_OK if r.ended_standing else EXIT_INFEASIBLE
