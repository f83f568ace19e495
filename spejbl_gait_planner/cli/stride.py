"""``spejbl-gait plan`` for turning, side-stepping and in-place gaits: one stride.

``spejbl-gait plan --turn-rate WZ [--lateral-velocity VY] [--velocity VX] --out DIR`` plans a
stride (a right- and a left-stance half step, module ``gait.stride``) for the commanded
turning rate wz [rad/s] (left > 0), lateral velocity vy [m/s] (left > 0) and forward
velocity vx [m/s] along the turning path (free when not given; ``--velocity 0`` with
neither of the others steps in place). It writes ``DIR/summary.json`` (the heading change
per stride, the velocity, J, the verified margins and the verdict of both half steps),
``DIR/stride.csv`` (both half steps at 1 kHz, the robot's joints) and ``DIR/robot.urdf``.
Exit codes as for the straight gait: 0 verified feasible, 1 not (files still written), 2 bad
input.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys
import time
from typing import Callable, TYPE_CHECKING

from spejbl_gait_planner.errors import EXIT_INFEASIBLE, EXIT_OK

if TYPE_CHECKING:  # pragma: no cover - typing only
    from spejbl_gait_planner.options import GaitOptions
    from spejbl_gait_planner.robot.model import RobotModel
    from spejbl_gait_planner.solve.solver import Progress

__all__ = ["add_stride_arguments", "run_stride_plan", "wants_stride"]


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def add_stride_arguments(plan: argparse.ArgumentParser) -> None:
    """Add ``--turn-rate`` and ``--lateral-velocity`` to the ``plan`` parser."""
    plan.add_argument("--turn-rate", type=_finite_float, metavar="WZ",
                      help="turning rate [rad/s] (left > 0): plan a stride of two half steps")
    plan.add_argument("--lateral-velocity", type=_finite_float, metavar="VY",
                      help="lateral velocity [m/s] (left > 0): plan a stride of two half steps")


def wants_stride(args: argparse.Namespace) -> bool:
    """Tell whether ``plan`` asks for a stride (a turn, a side step, or vx = 0)."""
    return bool(args.turn_rate or args.lateral_velocity or args.velocity == 0.0)


def run_stride_plan(args: argparse.Namespace, robot: RobotModel, options: GaitOptions,
                    progress: Callable[[Progress], None] | None = None) -> int:
    """Plan and write the stride that ``args`` command; return the exit code.

    Args:
        args: the parsed ``plan`` arguments.
        robot: the biped.
        options: the gait options of the files and the common flags.
        progress: called once per optimiser iteration, or None.
    """
    from spejbl_gait_planner.gait.stride import TurningCommand
    from spejbl_gait_planner.robot.urdf_export import write_urdf
    from spejbl_gait_planner.solve.stride_solver import solve_stride
    from spejbl_gait_planner.walk.stride_results import write_stride_outputs

    if args.step_duration_bounds:
        options = options.with_step_duration_bounds(args.step_duration_bounds)
        if args.step_duration:
            options = options.with_overrides(step_duration=args.step_duration)
    elif args.step_duration:
        options = options.with_overrides(step_duration=args.step_duration,
                                         step_duration_bounds=None)
    command = TurningCommand(forward_velocity=args.velocity,
                             lateral_velocity=args.lateral_velocity or 0.0,
                             turn_rate=args.turn_rate or 0.0)
    print(f"planning a stride of SPEJBL: wz = {command.turn_rate:g} rad/s, "
          f"vy = {command.lateral_velocity:g} m/s, vx "
          f"{'free' if command.forward_velocity is None else '= %g m/s' % args.velocity}, "
          f"Ts = {options.step_duration:g} s"
          + (" in [%g, %g] s" % options.step_duration_bounds if options.free_step_duration
             else ""), file=sys.stderr)
    started = time.monotonic()
    solution = solve_stride(robot, options, command, progress=progress, raise_on_failure=False)
    if progress is not None:
        sys.stderr.write("\n")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_urdf(robot, out / "robot.urdf")
    data = write_stride_outputs(solution, out)
    margins = data["margins"]
    print(f"heading change per stride {data['heading_change_per_stride']:.12f} rad "
          f"(2 wz Ts = {data['commanded_heading_change']:.12f}); velocity vx "
          f"{data['velocity']['forward']:.4f} m/s, vy {data['velocity']['lateral']:.4f} m/s; "
          f"J {data['cost']:.5g} {data['cost_unit']} ({data['cost_normalisation']})")
    print(f"verified on a {options.verification_rate:g} Hz grid: {solution.report.verdict()}; "
          f"periodic residual {data['periodic_residual']:.1e}; min margins: torque "
          f"{margins['torque']:.3g} N m, velocity {margins['joint_velocity']:.3g} rad/s, "
          f"CoP {margins['cop']:.3g} m, friction {margins['friction']:.3g} N, leg collision "
          f"{margins['leg_collision']:.3g} m, clearance {margins['clearance']:.3g} m")
    print(f"total {time.monotonic() - started:.1f} s, {solution.iterations} iterations; "
          f"files in {out}")
    return EXIT_OK if solution.success else EXIT_INFEASIBLE
