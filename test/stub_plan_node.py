"""Run the real gait_planner node with a stub planner (for the recording-fault tests).

``python test/stub_plan_node.py --ros-args ...`` runs :func:`spejbl_gait_planner.ros.node.main`
with a stub planner injected: the request is validated as usual
(:func:`spejbl_gait_planner.planning.resolve_options`; invalid requests get the real
message), and a valid one is answered at once with ``success`` true and the deterministic
initial walk as its solution (see ``ros_helpers.guess_solution``). That exercises the whole
service, conversion and recording path of a successful plan in milliseconds instead of the
seconds a real feasible solve takes. ``hardening_helpers.NodeProcess`` starts it with
``default_walk: cyclic`` (no transitions can be planned from the unsolved initial walk). Not
collected by pytest (no ``test_`` prefix).
"""

from __future__ import annotations

import sys
from typing import Any

from ros_helpers import guess_solution
from spejbl_gait_planner.errors import GaitPlannerError
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.planning import PlanOutcome, PlanRequest, resolve_options
from spejbl_gait_planner.ros.node import main

STUB_MESSAGE = 'verified feasible gait (stub planner of the fault tests)'
_CACHE: dict[Any, Any] = {}


def stub_plan(robot: RobotModel, request: PlanRequest, defaults: GaitOptions,
              progress: Any = None) -> PlanOutcome:
    """Validate like :func:`~spejbl_gait_planner.planning.plan`, then succeed at once."""
    try:
        options = resolve_options(request, defaults)
    except GaitPlannerError as error:
        return PlanOutcome(False, f'invalid request: {error}', None, None)
    if options not in _CACHE:
        _CACHE[options] = guess_solution(robot, options)
    return PlanOutcome(True, STUB_MESSAGE, _CACHE[options], options)


if __name__ == '__main__':
    sys.exit(main(planner=stub_plan))
