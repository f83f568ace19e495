"""Command-line tool ``spejbl-gait``: plan, sweep and export without a ROS graph.

Exit codes: 0 success; 1 the planner found no verified feasible gait (files are still
written, with ``success: false``); 2 bad input (arguments or configuration files).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Sequence

from spejbl_gait_planner.cli.library import add_library_parser, run_library_command
from spejbl_gait_planner.cli.stride import add_stride_arguments, run_stride_plan, wants_stride
from spejbl_gait_planner.cli.walk import add_walk_parser
from spejbl_gait_planner.cli.walk_from_bag import add_walk_from_bag_parser, run_walk_from_bag
from spejbl_gait_planner.errors import EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_OK, GaitPlannerError


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def _float_list(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of numbers: {text!r}") \
            from None
    if not values or any(not v > 0 or v == float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"values must be finite and > 0, got {text!r}")
    return values


def _duration_bounds(text: str) -> tuple[float, float]:
    values = _float_list(text)
    if len(values) != 2 or not values[0] < values[1]:
        raise argparse.ArgumentTypeError(f"expected MIN,MAX with 0 < MIN < MAX, got {text!r}")
    return values[0], values[1]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spejbl-gait", description="Optimal cyclic walking gaits for the SPEJBL biped.")
    commands = parser.add_subparsers(dest="command", required=True)

    def common(sub: argparse.ArgumentParser) -> None:
        sub.add_argument("--config", type=Path, help="robot YAML (default: packaged SPEJBL)")
        sub.add_argument("--gait-config", type=Path,
                         help="gait options YAML (default: packaged config/gait.yaml)")
        sub.add_argument("--friction", type=_positive_float, help="friction coefficient mu")
        sub.add_argument("--max-iterations", type=int, help="SQP iteration limit")
        sub.add_argument("--max-solve-time", type=_positive_float, help="time limit [s]")
        sub.add_argument("--gradient", choices=("exact", "finite-difference"))
        sub.add_argument("--out", type=Path, required=True, help="output directory")

    plan = commands.add_parser("plan", help="plan one optimal half step (or a stride: "
                                            "--turn-rate, --lateral-velocity, --velocity 0)")
    common(plan)
    plan.add_argument("--step-duration", type=_positive_float,
                      help="Ts [s] (with --step-duration-bounds: the initial Ts)")
    plan.add_argument("--step-duration-bounds", type=_duration_bounds, metavar="MIN,MAX",
                      help="optimise Ts in [MIN, MAX] s (the 44th variable)")
    plan.add_argument("--velocity", type=_non_negative_float,
                      help="prescribe the average velocity [m/s] (default: free; 0: step in "
                           "place, a stride)")
    add_stride_arguments(plan)
    plan.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    plan.add_argument("--no-bag", action="store_true", help="skip the MCAP bag")
    plan.add_argument("--quiet", action="store_true", help="no progress display")

    sweep = commands.add_parser("sweep", help="J against prescribed velocity (paper fig. 6)")
    common(sweep)
    sweep.add_argument("--velocities", type=_float_list, required=True,
                       help="comma-separated average velocities [m/s]")
    sweep.add_argument("--step-durations", type=_float_list,
                       help="Ts values to try per velocity (default: the configured Ts); "
                            "with --step-duration-bounds, the initial Ts values")
    sweep.add_argument("--step-duration-bounds", type=_duration_bounds, metavar="MIN,MAX",
                       help="optimise Ts per velocity in [MIN, MAX] s")
    sweep.add_argument("--workers", type=int, help="worker processes (default: cores)")

    study = commands.add_parser("study", help="design study on Dask (see config/studies/)")
    study.add_argument("study_file", type=Path, help="study YAML")
    study.add_argument("--out", type=Path, required=True, help="output directory")
    study.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 "
                                           "(default: a LocalCluster on this machine)")
    study.add_argument("--workers", type=int, help="LocalCluster worker processes "
                                                   "(default: cores)")
    study.add_argument("--resume", action="store_true",
                       help="keep the finished variants of DIR/results.csv, run the rest")

    _add_simulate_parser(commands)
    add_walk_parser(commands)
    add_walk_from_bag_parser(commands)
    add_library_parser(commands)

    export = commands.add_parser("export-urdf", help="write the robot as URDF (REP 103)")
    export.add_argument("path", type=Path)
    export.add_argument("--config", type=Path, help="robot YAML (default: packaged SPEJBL)")
    return parser


def _add_simulate_parser(commands) -> None:
    """Register ``simulate`` (options and defaults: ``simulation.SimulationSettings``)."""
    simulate = commands.add_parser("simulate", help="walk a plan in MuJoCo (feedforward + PD)")
    simulate.add_argument("plan_dir", type=Path,
                          help="output directory of 'plan', or a walk directory (walk.csv)")
    simulate.add_argument("--steps", type=int, default=10, help="half steps (default 10)")
    simulate.add_argument("--config", type=Path,
                          help="robot YAML the plan was made with (default: packaged SPEJBL)")
    simulate.add_argument("--out", type=Path,
                          help="output directory (default PLAN_DIR/simulation)")
    simulate.add_argument("--kp", type=float, help="joint P gain [N m/rad] (default 20)")
    simulate.add_argument("--kd", type=float, help="joint D gain [N m s/rad] (default 0.4)")
    simulate.add_argument("--friction", type=float, help="mu (default: robot file)")
    simulate.add_argument("--contact-time-constant", type=float,
                          help="MuJoCo solref time constant [s] (default 0.005)")
    simulate.add_argument("--timestep", type=float, help="time step [s] (default 0.00025)")
    simulate.add_argument("--armature", type=float,
                          help="rotor inertia of every joint [kg m^2] (default: robot file)")
    simulate.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def _run_simulate(args: argparse.Namespace) -> int:
    from spejbl_gait_planner.cli.simulate import run_simulate
    return run_simulate(args)


def _run_walk(args: argparse.Namespace) -> int:
    from spejbl_gait_planner.cli.walk import run_walk
    return run_walk(args)


def _load(args: argparse.Namespace):
    from spejbl_gait_planner.robot.config import load_robot_config
    from spejbl_gait_planner.robot.model import build_robot_model
    from spejbl_gait_planner.options import load_gait_options

    config = load_robot_config(args.config)
    options = load_gait_options(getattr(args, "gait_config", None))
    if getattr(args, "friction", None) is not None:
        options = options.with_overrides(friction_coefficient=args.friction)
    solver_changes = {}
    if getattr(args, "max_iterations", None) is not None:
        solver_changes["max_iterations"] = args.max_iterations
    if getattr(args, "max_solve_time", None) is not None:
        solver_changes["max_solve_time"] = args.max_solve_time
    if getattr(args, "gradient", None) is not None:
        solver_changes["gradient"] = args.gradient
    if solver_changes:
        options = options.with_solver(**solver_changes)
    return config, build_robot_model(config), options


def _progress_printer(stream):
    """Progress display: one rewritten line on a terminal, a line every 10 iterations else."""
    interactive = hasattr(stream, "isatty") and stream.isatty()

    def show(progress) -> None:
        text = (f"  iteration {progress.iteration:4d}  J = {progress.cost:10.5g}  "
                f"max violation = {progress.max_violation:9.2e}  {progress.elapsed:6.1f} s")
        if interactive:
            stream.write("\r" + text)
        elif progress.iteration % 10 == 1:
            stream.write(text + "\n")
        stream.flush()
    return show


def _run_plan(args: argparse.Namespace) -> int:
    from spejbl_gait_planner.planning import plan, PlanRequest
    from spejbl_gait_planner.walk.results import (headline_table, write_summary,
                                                  write_trajectory_csv)
    from spejbl_gait_planner.robot.urdf_export import write_urdf

    config, robot, options = _load(args)
    if wants_stride(args):
        return run_stride_plan(args, robot, options,
                               None if args.quiet else _progress_printer(sys.stderr))
    bounds = args.step_duration_bounds or (0.0, 0.0)
    request = PlanRequest(step_duration=args.step_duration or 0.0,
                          step_duration_min=bounds[0], step_duration_max=bounds[1],
                          constrain_velocity=args.velocity is not None,
                          target_velocity=args.velocity or 0.0)
    out = Path(args.out)
    print(f"planning a half step of SPEJBL ({robot.total_mass:.4f} kg), "
          f"Ts = {request.step_duration or options.step_duration:g} s"
          f"{' in [%g, %g] s' % args.step_duration_bounds if args.step_duration_bounds else ''}, "
          f"velocity {'= %g m/s' % args.velocity if args.velocity else 'free'}, "
          f"gradient: {options.solver.gradient}", file=sys.stderr)
    progress = None if args.quiet else _progress_printer(sys.stderr)
    started = time.monotonic()
    outcome = plan(robot, request, options, progress=progress)
    if progress is not None:
        sys.stderr.write("\n")
    print(outcome.message, file=sys.stderr)
    out.mkdir(parents=True, exist_ok=True)
    write_urdf(robot, out / "robot.urdf")
    if outcome.solution is None:
        from spejbl_gait_planner.walk.results import summary_json, write_atomic
        write_atomic(out / "summary.json", summary_json(
            {"success": False, "message": outcome.message}))
        return EXIT_INFEASIBLE
    solution = outcome.solution
    data = write_summary(solution, out / "summary.json")
    write_trajectory_csv(solution, out / "trajectory.csv")
    if not args.no_figures:
        from spejbl_gait_planner.walk.figures import plot_solution
        plot_solution(solution, out / "figures")
    if not args.no_bag:
        try:
            from spejbl_gait_planner.ros.messages import MessageSettings
            from spejbl_gait_planner.ros.recording import record_plan
            # For review: the recorded trajectory keeps the planned torques as efforts.
            bag = record_plan(out / "bag", request, outcome, robot,
                              settings=MessageSettings(trajectory_effort=True))
            print(f"bag: {bag}", file=sys.stderr)
        except ImportError as error:
            print(f"bag not written (ROS message support unavailable: {error})",
                  file=sys.stderr)
        except GaitPlannerError as error:
            print(f"bag not written: {error}", file=sys.stderr)
    print(headline_table(data))
    print(f"verified on a {options.verification_rate:g} Hz grid: "
          f"{solution.report.verdict()}; "
          f"cyclic residual {solution.report.cyclic_residual:.1e}; "
          f"min margins: torque {data['min_torque_margin']:.3g} N m, "
          f"velocity {data['min_velocity_margin']:.3g} rad/s, CoP {data['min_cop_margin']:.3g} m,"
          f" friction {data['min_friction_margin']:.3g} N, clearance "
          f"{data['min_clearance']:.3g} m")
    print(f"total {time.monotonic() - started:.1f} s; files in {out}")
    return EXIT_OK if outcome.success else EXIT_INFEASIBLE


def _run_sweep(args: argparse.Namespace) -> int:
    from spejbl_gait_planner.walk.figures import plot_sweep
    from spejbl_gait_planner.walk.results import PAPER_REFERENCE
    from spejbl_gait_planner.studies.sweep import (highest_feasible_velocity, run_sweep,
                                                   write_sweep_csv)

    config, _, options = _load(args)
    if args.step_duration_bounds:
        options = options.with_step_duration_bounds(args.step_duration_bounds)
    started = time.monotonic()
    points, workers = run_sweep(config, options, args.velocities, args.step_durations,
                                args.workers)
    out = Path(args.out)
    write_sweep_csv(points, out / "sweep.csv")
    plot_sweep([p.target_velocity for p in points], [p.cost for p in points],
               [p.feasible for p in points], out / "sweep.png")
    print(f"{'v target [m/s]':>14} {'Ts [s]':>7} {'feasible':>8} {'J':>10} {'d [m]':>8} "
          f"{'max |dq|':>9} {'iter':>5} {'time [s]':>8}")
    for p in points:
        print(f"{p.target_velocity:14.3f} {p.step_duration:7.3f} {str(p.feasible):>8} "
              f"{p.cost:10.4g} {p.step_length:8.4f} {p.max_abs_joint_velocity:9.3f} "
              f"{p.iterations:5d} {p.solve_time_s:8.2f}")
    best = highest_feasible_velocity(points)
    print(f"highest feasible velocity: {best if best is not None else 'none'} m/s "
          f"(paper: {PAPER_REFERENCE['max_feasible_velocity']} m/s); {workers} workers, "
          f"{time.monotonic() - started:.1f} s")
    return EXIT_OK if best is not None else EXIT_INFEASIBLE


def _run_export(args: argparse.Namespace) -> int:
    from spejbl_gait_planner.robot.config import load_robot_config
    from spejbl_gait_planner.robot.model import build_robot_model
    from spejbl_gait_planner.robot.urdf_export import write_urdf

    path = write_urdf(build_robot_model(load_robot_config(args.config)), args.path)
    print(f"wrote {path}")
    return EXIT_OK


def _run_study(args: argparse.Namespace) -> int:
    from spejbl_gait_planner.studies.runner import run_study_command

    return run_study_command(args.study_file, args.out, scheduler=args.scheduler,
                             workers=args.workers, resume=args.resume)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``spejbl-gait``; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    handlers = {"plan": _run_plan, "sweep": _run_sweep, "export-urdf": _run_export,
                "simulate": _run_simulate, "study": _run_study, "walk": _run_walk,
                "library": run_library_command,
                "walk-from-bag": run_walk_from_bag}
    try:
        return handlers[args.command](args)
    except GaitPlannerError as error:
        print(f"spejbl-gait: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:
        print(f"spejbl-gait: error: cannot write output: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("spejbl-gait: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
