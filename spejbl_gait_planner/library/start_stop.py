"""Starting from standing onto a library gait, and stopping from it (issue 22 item 2).

The initiation (rest -> the gait's right-stance pre-impact state) and the termination (the
gait's right-stance post-impact state -> standing at rest) of ``walk.transitions`` apply to
any cyclic half step: here the right-stance half step of a library gait's stride, whose
own impact follows the initiation and whose start state begins the termination. Each is
verified as those phases are (dense 1 kHz grid, boundary states, double-support phases).
"""

from __future__ import annotations

from dataclasses import dataclass

from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.gait.stride import Stride
from spejbl_gait_planner.nlp.problem import problem_friction
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.walk.transitions import (plan_initiation, plan_termination,
                                                  TransitionPlan)


@dataclass(frozen=True)
class CycleHalfStep:
    """The part of a cyclic solution the initiation and termination use.

    Attributes:
        half_step: the gait's right-stance half step (r_sole frame).
        friction: mu [1] of the gait.
    """

    half_step: HalfStep
    friction: float


def _cycle(robot: RobotModel, options: GaitOptions, stride: Stride
           ) -> tuple[GaitOptions, CycleHalfStep]:
    half_step = stride.half_steps[0]
    fixed = options.with_overrides(step_duration=half_step.duration, step_duration_bounds=None)
    return fixed, CycleHalfStep(half_step, problem_friction(robot, options))


def plan_start(robot: RobotModel, options: GaitOptions, stride: Stride) -> TransitionPlan:
    """Plan weight shift and initiation from standing onto a gait's stride.

    Args:
        robot: the biped; options: the library's gait options (Ts is the stride's).
        stride: the gait (``entries.stride_of`` of a library entry).

    Raises:
        PlanningError: a phase is infeasible, naming it and the violated constraint.
    """
    fixed, cycle = _cycle(robot, options, stride)
    return plan_initiation(robot, fixed, cycle)  # type: ignore[arg-type]


def plan_stop(robot: RobotModel, options: GaitOptions, stride: Stride) -> TransitionPlan:
    """Plan the termination and settle from a gait's stride to standing at rest.

    Args:
        robot: the biped; options: the library's gait options (Ts is the stride's).
        stride: the gait (``entries.stride_of`` of a library entry).

    Raises:
        PlanningError: a phase is infeasible, naming it and the violated constraint.
    """
    fixed, cycle = _cycle(robot, options, stride)
    return plan_termination(robot, fixed, cycle)  # type: ignore[arg-type]


__all__ = ["CycleHalfStep", "plan_start", "plan_stop"]
