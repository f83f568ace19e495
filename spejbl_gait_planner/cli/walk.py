"""``spejbl-gait walk``: one walk from standing to standing, one directory.

``spejbl-gait walk --half-steps N [--robot FILE] [--gait FILE] [--velocity V] --out DIR``
plans the cyclic gait, its initiation and termination
(:func:`~spejbl_gait_planner.walk.plan_walk.plan_walk`) and writes ``DIR/walk.csv`` (1 kHz),
``DIR/robot.urdf``, ``DIR/summary.json`` (per phase: duration, margins, J; the walk's distance
and duration), ``DIR/figures/*.png`` and the bag ``DIR/bag``.
``spejbl-gait walk --commands FILE [--library DIR] [--step-duration-bounds MIN MAX] --out DIR``
writes the same files for a walk through the gaits of a command script
(:mod:`spejbl_gait_planner.cli.command_walk`).

Exit codes as ``plan``: 0 a walk was written; 1 no feasible walk (the cyclic gait or a
transition phase violates a constraint; the message names the phase and the constraint);
2 bad input (arguments, files). Everything is written in a hidden sibling directory first and
moved into DIR only when complete, so a failed run leaves an existing DIR as it was.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import secrets
import shutil
import sys
import time

from spejbl_gait_planner.errors import EXIT_INFEASIBLE, EXIT_OK, GaitPlannerError

__all__ = ["add_walk_parser", "install_outputs", "run_walk"]


def _half_steps(text: str) -> int:
    from spejbl_gait_planner.walk.plan_walk import MIN_HALF_STEPS

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < MIN_HALF_STEPS:
        raise argparse.ArgumentTypeError(
            f"must be >= {MIN_HALF_STEPS} (the initiation and the termination half step), "
            f"got {text!r}")
    return value


def _velocity(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 [m/s], got {text!r}")
    return value


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 [s], got {text!r}")
    return value


def add_walk_parser(commands) -> None:
    """Register the ``walk`` command on the ``spejbl-gait`` sub-command parsers."""
    walk = commands.add_parser("walk", help="a walk from standing to standing (walk.csv)")
    plan = walk.add_mutually_exclusive_group(required=True)
    plan.add_argument("--half-steps", type=_half_steps, metavar="N",
                      help="single-support half steps of the straight gait, initiation and "
                           "termination included (N >= 2)")
    plan.add_argument("--commands", type=Path, metavar="FILE",
                      help="command script (CSV t_start,vx,vy,wz; the last row the stop "
                           "0,0,0): walk through the gaits it commands (docs/walks.md)")
    walk.add_argument("--library", type=Path, metavar="DIR",
                      help="with --commands: take the gaits and transitions from this "
                           "library (default: plan those the script needs with --gait)")
    walk.add_argument("--step-duration-bounds", type=_positive, nargs=2,
                      metavar=("MIN", "MAX"),
                      help="with --commands: let each stride choose Ts in [MIN, MAX] s "
                           "(default: the gait file's Ts)")
    walk.add_argument("--robot", "--config", dest="robot", type=Path, metavar="FILE",
                      help="robot YAML (default: packaged SPEJBL)")
    walk.add_argument("--gait", "--gait-config", dest="gait", type=Path, metavar="FILE",
                      help="gait options YAML (default: packaged config/gait.yaml)")
    walk.add_argument("--velocity", type=_velocity, metavar="V",
                      help="prescribe the cyclic gait's average velocity [m/s] "
                           "(default: free)")
    walk.add_argument("--out", type=Path, required=True, metavar="DIR",
                      help="output directory")
    walk.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    walk.add_argument("--no-bag", action="store_true", help="skip the MCAP bag")


class InputFileError(GaitPlannerError, ValueError):
    """A file named on the command line cannot be used; names the option and the path."""


def _check_file(option: str, path: Path | None) -> None:
    if path is not None and not Path(path).is_file():
        reason = "is a directory" if Path(path).is_dir() else "no such file"
        raise InputFileError(f"{option} {path}: {reason}")


def _load(args: argparse.Namespace):
    from spejbl_gait_planner.options import load_gait_options
    from spejbl_gait_planner.planning import PlanRequest, resolve_options
    from spejbl_gait_planner.robot.config import load_robot_config
    from spejbl_gait_planner.robot.model import build_robot_model

    _check_file("--robot", args.robot)
    _check_file("--gait", args.gait)
    robot = build_robot_model(load_robot_config(args.robot))
    options = load_gait_options(args.gait)
    if args.velocity is not None:
        options = resolve_options(PlanRequest(constrain_velocity=True,
                                              target_velocity=args.velocity), options)
    return robot, options


def install_outputs(staging: Path, out: Path) -> None:
    """Move every entry of ``staging`` into ``out`` (each replaced by one rename).

    A new ``out`` is the renamed ``staging`` itself. An older ``simulation`` folder in
    ``out`` (a simulation of the previous walk) is removed: it no longer matches walk.csv.
    """
    if not out.exists():
        os.rename(staging, out)
        return
    stale = out / "simulation"
    if stale.is_dir() and not stale.is_symlink() and (stale / "summary.json").is_file():
        shutil.rmtree(stale)
    for entry in sorted(staging.iterdir()):
        target = out / entry.name
        if target.is_dir() and not target.is_symlink():
            trash = staging / f".old-{entry.name}"
            os.rename(target, trash)
            os.rename(entry, target)
            shutil.rmtree(trash)
        else:
            os.replace(entry, target)
    staging.rmdir()


def _write(walk, robot, staging: Path, args: argparse.Namespace) -> dict:
    from spejbl_gait_planner.robot.urdf_export import write_urdf
    from spejbl_gait_planner.walk.results import summary_json, write_atomic
    from spejbl_gait_planner.walk.walk_csv import write_walk_csv

    write_walk_csv(walk.table, staging / "walk.csv")
    write_urdf(robot, staging / "robot.urdf")
    data = {"success": True, **walk.summary()}
    write_atomic(staging / "summary.json", summary_json(data))
    if not args.no_figures:
        from spejbl_gait_planner.walk.walk_figures import plot_walk

        plot_walk(walk, robot, staging / "figures")
    if not args.no_bag:
        status = (f"walk of {walk.half_steps} half steps from standing to standing: "
                  f"{walk.distance:.3f} m in {walk.duration:.3f} s")
        try:
            from spejbl_gait_planner.ros.walk_recording import record_walk
            record_walk(staging / "bag", walk.table, walk.ddq, robot, status)
        except ImportError as error:
            print(f"bag not written (ROS message support unavailable: {error})",
                  file=sys.stderr)
        except GaitPlannerError as error:
            print(f"bag not written: {error}", file=sys.stderr)
    return data


def _print(walk, out: Path, elapsed: float) -> None:
    print(f"{'phase':<28} {'stance':>6} {'start [s]':>10} {'duration [s]':>12} {'J':>10}")
    for phase in walk.phases:
        cost = "-" if phase.cost is None else f"{phase.cost:.4g}"
        print(f"{phase.name:<28} {phase.stance:>6} {phase.start_time:10.3f} "
              f"{phase.duration:12.3f} {cost:>10}")
    if hasattr(walk, "heading_change"):  # a command walk
        print(f"heading change {math.degrees(walk.heading_change):+.2f} deg, path length "
              f"{walk.path_length:.4f} m, worst join error {walk.join_error:.1e}")
    print(f"{walk.half_steps} half steps, {walk.distance:.4f} m in {walk.duration:.3f} s "
          f"({len(walk.table)} rows); total {elapsed:.1f} s; files in {out}")


def run_walk(args: argparse.Namespace) -> int:
    """Plan and write one walk (module docstring); return the exit code.

    Raises:
        GaitPlannerError: bad input (``main`` answers exit code 2).
        OSError: the outputs cannot be written.
    """
    from spejbl_gait_planner.errors import PlanningError
    from spejbl_gait_planner.gait.double_support_phase import PhaseError
    from spejbl_gait_planner.robot.double_support import DoubleSupportError
    from spejbl_gait_planner.robot.standing import StandingPoseError
    from spejbl_gait_planner.walk.plan_walk import plan_walk

    started = time.monotonic()
    robot, options = _load(args)
    out = Path(args.out)
    if args.commands is not None:
        from spejbl_gait_planner.cli.command_walk import plan_from_commands

        walk = plan_from_commands(args, robot, options)
        if walk is None:
            return EXIT_INFEASIBLE
        return _install(walk, robot, out, args, started)
    if args.library is not None or args.step_duration_bounds is not None:
        raise InputFileError("--library and --step-duration-bounds apply to --commands only")
    print(f"planning a walk of {args.half_steps} half steps from standing to standing "
          f"(velocity {'%g m/s' % args.velocity if args.velocity else 'free'})",
          file=sys.stderr)
    try:
        walk = plan_walk(robot, options, args.half_steps)
    except (PlanningError, PhaseError, DoubleSupportError, StandingPoseError) as error:
        print(f"spejbl-gait walk: no feasible walk: {error}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except ImportError as error:
        print(f"spejbl-gait walk: transitions unavailable: {error}", file=sys.stderr)
        return EXIT_INFEASIBLE
    return _install(walk, robot, out, args, started)


def _install(walk, robot, out: Path, args: argparse.Namespace, started: float) -> int:
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.parent / f".{out.name}.walk-{secrets.token_hex(4)}"
    staging.mkdir()
    try:
        _write(walk, robot, staging, args)
        install_outputs(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    _print(walk, out, time.monotonic() - started)
    return EXIT_OK
