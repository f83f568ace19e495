"""Optimise and verify the transition half step from one cyclic gait to another.

The transition (``nlp.gait_transition_parametrisation``) starts at gait A's post-impact
state and ends at gait B's pre-impact state; it is optimised and verified on the dense
1 kHz grid with ``transition_solver.solve_transition`` like initiation and termination:
every family of the strides' half steps (``stride_terms.stride_families``: the forward
progress row dropped when A or B has vx = 0), its boundary states held to
``CYCLIC_TOLERANCE`` by its own residual. The cost is the torque integral divided by the
mean half-step path length of A and B (``FixedLengthCriterion``, J in the strides' units),
or by Ts when both step in place (J per time, as theirs).
"""

from __future__ import annotations

import numpy as np

from spejbl_gait_planner.gait.stride import Stride, TurningCommand
from spejbl_gait_planner.nlp.costs.criterion import FixedLengthCriterion
from spejbl_gait_planner.nlp.gait_transition_parametrisation import (
    GaitTransitionParametrisation)
from spejbl_gait_planner.nlp.stride_terms import stride_families
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.transition_solver import solve_transition, TransitionSolution

#: Phase name of a gait-to-gait transition (messages, library entries).
GAIT_TRANSITION = "gait_transition"
#: Below this mean half-step path length [m] the transition's J is per time (in place).
IN_PLACE_LENGTH = 1e-3


def transition_length(source: Stride, target: Stride) -> float:
    """Return the cost's divisor: the mean half-step path length [m] of A and B, or Ts [s].

    Ts (the transition's duration) when both strides step in place (J per time).
    """
    length = 0.25 * (source.path_length + target.path_length)
    if length < IN_PLACE_LENGTH:
        return 0.5 * (source.duration + target.duration)
    return length


def transition_command(source: TurningCommand, target: TurningCommand) -> TurningCommand:
    """Return the command whose families the transition holds (vx = 0 if either has it)."""
    stopped = 0.0 in (source.forward_velocity, target.forward_velocity)
    return TurningCommand(forward_velocity=0.0 if stopped else None)


def solve_gait_transition(robot: RobotModel, options: GaitOptions, source: Stride,
                          target: Stride, commands: tuple[TurningCommand, TurningCommand],
                          x0: np.ndarray | None = None, stance: int = 0
                          ) -> TransitionSolution:
    """Plan the half step from gait A's post-impact to gait B's pre-impact state.

    Args:
        robot: the biped.
        options: the gait file's options (margins, grid, solver settings; Ts is the mean of
            the two strides').
        source, target: the strides of A and B (both verified).
        commands: A's and B's commands (which families apply).
        x0: starting q_int1, q_int2 (24,) (a neighbour's transition); default: the mean of
            A's and B's intermediate knots.
        stance: the half step replaced (0: right stance, 1: left stance).

    Raises:
        PlanningError: no verified feasible transition; the message names the phase
            ``gait_transition`` and the violated constraints, worst first.
    """
    parametrisation = GaitTransitionParametrisation(robot, source, target, stance)
    topts = options.with_overrides(step_duration=parametrisation.duration,
                                   step_duration_bounds=None, target_velocity=None)
    length = transition_length(source, target)
    families = stride_families(topts, transition_command(*commands))
    return solve_transition(robot, topts, GAIT_TRANSITION, parametrisation,
                            lambda scale: FixedLengthCriterion(length, scale), families,
                            parametrisation.residual, x0)


__all__ = ["GAIT_TRANSITION", "IN_PLACE_LENGTH", "solve_gait_transition",
           "transition_command", "transition_length"]
