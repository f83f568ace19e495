"""``spejbl-gait walk --commands FILE``: a walk through the gaits a command script asks for.

Reads and checks the script (``library.commands``), takes the gaits and transitions from
``--library DIR`` (the library's robot and gait options) or plans those the script needs
with the ``--gait`` options (``--step-duration-bounds MIN MAX`` frees each stride's Ts),
and plans the walk from rest to rest (``library.command_walk``). ``cli.walk`` writes it.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

__all__ = ["plan_from_commands"]


def plan_from_commands(args: argparse.Namespace, robot: Any, options: Any) -> Any:
    """Return the planned ``CommandWalk``, or None when it is infeasible (reason printed).

    Raises:
        CommandFileError: a bad command file (names its row and field); OSError: unreadable.
        RequestError: a command the planner refuses (names the row and the field).
        GaitPlannerError: a bad library directory (names the entry).
    """
    from spejbl_gait_planner.errors import PlanningError, RequestError
    from spejbl_gait_planner.gait.double_support_phase import PhaseError
    from spejbl_gait_planner.library.command_walk import plan_command_walk
    from spejbl_gait_planner.library.commands import CommandFileError, read_commands
    from spejbl_gait_planner.library.gait_sources import LibraryGaits, PlannedGaits
    from spejbl_gait_planner.robot.double_support import DoubleSupportError
    from spejbl_gait_planner.robot.standing import StandingPoseError

    commands = read_commands(args.commands)
    if args.library is not None:
        gaits: Any = LibraryGaits(args.library)
        robot, options = gaits.robot, gaits.options
        source = f"library {args.library}"
    else:
        if args.step_duration_bounds is not None:
            low, high = args.step_duration_bounds
            if not low < high:
                raise RequestError("step_duration_bounds", [low, high], "must be MIN < MAX")
            options = options.with_step_duration_bounds((low, high))
        gaits = PlannedGaits(robot, options)
        source = "strides and transitions planned on the fly"
    print(f"planning a walk of {len(commands)} commands from {args.commands} ({source})",
          file=sys.stderr)
    try:
        return plan_command_walk(robot, options, commands, gaits)
    except RequestError as error:
        row = next((c.row for c in commands if c.turning().turn_rate == error.value), None)
        raise CommandFileError(args.commands, row, "wz" if error.field == "turn_rate"
                               else error.field, error.reason) from error
    except (PlanningError, PhaseError, DoubleSupportError, StandingPoseError) as error:
        print(f"spejbl-gait walk: no feasible walk: {error}", file=sys.stderr)
        return None
