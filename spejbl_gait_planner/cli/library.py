"""``spejbl-gait library LIBRARY.yaml --out DIR``: plan a gait library on Dask.

Parses, runs ``library.runner.run_library`` (LocalCluster by default, ``--scheduler``,
``--resume``), draws the feasible command region, writes the coverage report and prints it.
Exit code 0 when every task ran (infeasible entries included), 1 when some task failed.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys

from spejbl_gait_planner.errors import EXIT_INFEASIBLE, EXIT_OK


def add_library_parser(commands) -> None:
    """Register the ``library`` command on the ``spejbl-gait`` sub-command parsers."""
    library = commands.add_parser("library", help="gait library: a grid of commands and the "
                                                  "transitions between neighbours, on Dask")
    library.add_argument("library_file", type=Path, help="library YAML (config/library.yaml)")
    library.add_argument("--out", type=Path, required=True, help="library directory")
    library.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 "
                                             "(default: a LocalCluster on this machine)")
    library.add_argument("--workers", type=int, help="LocalCluster worker processes "
                                                     "(default: cores)")
    library.add_argument("--resume", action="store_true",
                         help="keep the finished entries of DIR, plan the rest")


def run_library_command(args: argparse.Namespace) -> int:
    """Plan the library of ``args`` and report its coverage; return the exit code."""
    from spejbl_gait_planner.library.figures import coverage_report, plot_region, write_report
    from spejbl_gait_planner.library.runner import run_library
    from spejbl_gait_planner.library.spec import load_library_spec
    from spejbl_gait_planner.studies.runner import check_scheduler_address, check_workers

    check_workers(args.workers)
    check_scheduler_address(args.scheduler)
    spec = load_library_spec(args.library_file)
    where = args.scheduler or f"a LocalCluster of {args.workers or os.cpu_count()} workers"
    print(f"library {spec.name}: {'x'.join(map(str, spec.shape))} gaits (vx, vy, wz) and "
          f"{len(spec.neighbour_pairs())} transitions, on {where}", file=sys.stderr)
    run = run_library(spec, args.out, scheduler=args.scheduler, workers=args.workers,
                      resume=args.resume, progress=sys.stderr)
    figure = plot_region(run.entries, args.out / "figures")
    report = write_report(run.entries, args.out)
    print(coverage_report(run.entries), end="")
    print(f"{run.planned} entries planned, {run.skipped} already done, {run.failed} failed, "
          f"in {run.elapsed:.0f} s; {args.out}/index.csv, {report.name}, {figure}",
          file=sys.stderr)
    return EXIT_OK if run.failed == 0 else EXIT_INFEASIBLE


__all__ = ["add_library_parser", "run_library_command"]
