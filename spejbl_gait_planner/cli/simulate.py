"""``spejbl-gait simulate``: walk a plan in MuJoCo and print the verdict.

A directory holding ``walk.csv`` is a walk directory: :mod:`.simulate_walk` simulates it.
Exit codes: 0 the robot walked all the half steps; 1 it fell; 2 bad input.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
import sys

from spejbl_gait_planner.errors import EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_OK
from spejbl_gait_planner.robot.config import load_robot_config
from spejbl_gait_planner.robot.model import build_robot_model
from spejbl_gait_planner.simulation.run import SimulationSettings, simulate_plan
from spejbl_gait_planner.simulation.walk_file import is_walk_directory


def settings_from_arguments(args: argparse.Namespace) -> SimulationSettings:
    """Defaults of :class:`SimulationSettings` with the options given on the command line."""
    settings = SimulationSettings()
    top = {name: getattr(args, name) for name in ("kp", "kd")
           if getattr(args, name, None) is not None}
    contact = {field: getattr(args, option) for option, field in (
        ("friction", "friction"), ("contact_time_constant", "time_constant"),
        ("timestep", "timestep"), ("armature", "armature"))
        if getattr(args, option, None) is not None}
    return replace(settings, **top, contact=replace(settings.contact, **contact))


def run_simulate(args: argparse.Namespace) -> int:
    """Run the ``simulate`` subcommand; returns the exit code."""
    if is_walk_directory(args.plan_dir):
        from spejbl_gait_planner.cli.simulate_walk import run_simulate_walk
        return run_simulate_walk(args, settings_from_arguments(args))
    if args.steps < 1:
        print(f"spejbl-gait: error: --steps must be >= 1, got {args.steps}", file=sys.stderr)
        return EXIT_BAD_INPUT
    robot = build_robot_model(load_robot_config(args.config))
    settings = settings_from_arguments(args)
    out = args.out if args.out is not None else args.plan_dir / "simulation"
    result = simulate_plan(args.plan_dir, args.steps, robot, settings, out,
                           figures=not args.no_figures)
    m = result.metrics
    if result.walked:
        verdict = f"walked all {args.steps} half steps"
    else:
        verdict = (f"FELL at t = {m['fell_at_s']:.3f} s (after {m['half_steps_completed']} "
                   "half steps)")
    peak = m["max_impact_peak_body_weights"]
    offsets = [1000 * t for t in m["touchdown_offsets_s"] if t is not None]
    touchdowns = (f"  touchdowns {min(offsets):+.2f} .. {max(offsets):+.2f} ms from the "
                  f"planned impacts ({len(offsets)} of {len(m['touchdown_offsets_s'])})\n"
                  if offsets else "")
    print(f"MuJoCo: {verdict}\n"
          f"  distance {m['distance_m']:.4f} m (planned {m['planned_distance_m']:.4f} m, "
          f"{100 * (m['distance_error_fraction'] or 0):+.2f} %), lateral drift "
          f"{1000 * m['lateral_drift_m']:+.1f} mm, heading drift "
          f"{m['heading_drift_deg']:+.2f} deg\n"
          f"  max tracking error {m['max_tracking_error_rad']:.4f} rad "
          f"(q{m['max_tracking_error_joint']}), torque saturated "
          f"{100 * m['torque_saturation_fraction']:.2f} % of the time\n"
          f"  impact peak {'-' if peak is None else '%.2f' % peak} x body weight, torso roll "
          f"{m['max_torso_roll_deg']:.1f} deg, pitch {m['max_torso_pitch_deg']:.1f} deg, "
          f"foot slip {1000 * m['max_foot_slip_m']:.2f} mm\n"
          f"{touchdowns}files in {out}")
    return EXIT_OK if result.walked else EXIT_INFEASIBLE  # walked / fell
