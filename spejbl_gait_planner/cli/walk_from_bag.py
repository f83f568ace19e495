"""``spejbl-gait walk-from-bag BAG --library DIR --out DIR``: a walker node's walk as walk.csv.

Reads the decision log of a walk bag of the ``gait_walker`` node (its ``.../decisions``
topic, ``spejbl_gait_msgs/msg/WalkDecision``, one message per planned phase), rebuilds the
planned walk with the same gait library (the walker's ``walk_from_decisions``) and writes
``DIR/walk.csv``, ``DIR/robot.urdf`` and ``DIR/summary.json``, so that
``spejbl-gait simulate DIR`` walks it in MuJoCo. Exit codes: 0 written; 2 bad input (no
such bag, no decisions in it, a library that does not load).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
from typing import Any

from spejbl_gait_planner.errors import EXIT_OK

__all__ = ["add_walk_from_bag_parser", "run_walk_from_bag"]


def add_walk_from_bag_parser(commands) -> None:
    """Register ``walk-from-bag`` on the ``spejbl-gait`` sub-command parsers."""
    sub = commands.add_parser("walk-from-bag",
                              help="rebuild a gait_walker bag's walk as walk.csv (MuJoCo)")
    sub.add_argument("bag", type=Path, help="a walk bag of the gait_walker node")
    sub.add_argument("--library", type=Path, required=True, metavar="DIR",
                     help="the gait library the node walked with")
    sub.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")


def _decisions(values: list[dict[str, Any]]) -> list[Any]:
    from spejbl_gait_planner.walker.commands import VelocityCommand
    from spejbl_gait_planner.walker.walker import Decision

    return [Decision(**{**v, "command": VelocityCommand(*v["command"])}) for v in values]


def run_walk_from_bag(args: argparse.Namespace) -> int:
    """Write the walk of ``args.bag`` into ``args.out`` (module docstring); the exit code."""
    from spejbl_gait_planner.library.gait_sources import LibraryGaits
    from spejbl_gait_planner.robot.urdf_export import write_urdf
    from spejbl_gait_planner.walk.results import summary_json, write_atomic
    from spejbl_gait_planner.walk.walk_csv import write_walk_csv
    from spejbl_gait_planner.walker.walker import walk_from_decisions

    from spejbl_gait_planner.ros.walk_bag import read_decisions
    from spejbl_gait_planner.ros.walk_bag import BagInputError

    values = read_decisions(args.bag)
    try:
        walk = walk_from_decisions(args.library, _decisions(values))
    except ValueError as error:
        raise BagInputError(f"cannot rebuild the walk of {args.bag}: {error}") from error
    table = getattr(walk, "table", walk)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_walk_csv(table, out / "walk.csv")
    write_urdf(LibraryGaits(args.library).robot, out / "robot.urdf")
    summary = walk.summary() if hasattr(walk, "summary") else {}
    write_atomic(out / "summary.json", summary_json({
        "success": True, "bag": str(args.bag), "library": str(args.library),
        "decisions": len(values), "phases": [v["phase"] for v in values],
        "rows": len(table), "duration": float(table.t[-1] - table.t[0]), **summary}))
    print(f"{len(values)} decisions from {args.bag}: {len(table)} rows, "
          f"{float(table.t[-1] - table.t[0]):.3f} s; files in {out}", file=sys.stderr)
    return EXIT_OK
