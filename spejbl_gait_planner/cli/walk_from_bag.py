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

from spejbl_gait_planner.errors import EXIT_OK, GaitPlannerError

__all__ = ["add_walk_from_bag_parser", "read_decisions", "run_walk_from_bag"]

DECISIONS_TOPIC_SUFFIX = "/decisions"
DECISION_TYPE = "spejbl_gait_msgs/msg/WalkDecision"


class BagInputError(GaitPlannerError, ValueError):
    """The bag cannot be read or holds no decision log; names the bag."""


def add_walk_from_bag_parser(commands) -> None:
    """Register ``walk-from-bag`` on the ``spejbl-gait`` sub-command parsers."""
    sub = commands.add_parser("walk-from-bag",
                              help="rebuild a gait_walker bag's walk as walk.csv (MuJoCo)")
    sub.add_argument("bag", type=Path, help="a walk bag of the gait_walker node")
    sub.add_argument("--library", type=Path, required=True, metavar="DIR",
                     help="the gait library the node walked with")
    sub.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")


def read_decisions(bag: Path) -> list[dict[str, Any]]:
    """Return the decision log of a walk bag as plain values, in walk order.

    Raises:
        BagInputError: no such bag, an unreadable one, or no decisions in it.
    """
    from rosbags.rosbag2 import Reader

    from spejbl_gait_planner.ros.recording import interface_typestore
    from spejbl_gait_planner.ros.walker_messages import decision_values

    store = interface_typestore()
    found = []
    try:
        with Reader(Path(bag)) as reader:
            connections = [c for c in reader.connections if c.msgtype == DECISION_TYPE
                           and c.topic.endswith(DECISIONS_TOPIC_SUFFIX)]
            for _, _, raw in reader.messages(connections=connections):
                found.append(decision_values(store.deserialize_cdr(raw, DECISION_TYPE)))
    except Exception as error:  # noqa: BLE001 - rosbags raises several kinds
        raise BagInputError(f"cannot read the bag {bag}: {type(error).__name__}: {error}") \
            from error
    if not found:
        raise BagInputError(f"bag {bag} holds no {DECISION_TYPE} on a "
                            f"'*{DECISIONS_TOPIC_SUFFIX}' topic (not a gait_walker walk bag)")
    found.sort(key=lambda d: d["index"])
    return found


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

    values = read_decisions(args.bag)
    walk = walk_from_decisions(args.library, _decisions(values))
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
