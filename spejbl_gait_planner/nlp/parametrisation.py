"""How the optimisation variables x define a half step: the problem's parametrisation.

A :class:`~spejbl_gait_planner.nlp.problem.GaitProblem` optimises over the variables of a
:class:`Parametrisation`: it maps x to a :class:`~spejbl_gait_planner.gait.half_step.HalfStep`,
gives the box bounds and the starting point, and says whether the exact derivative pass
(module ``derivatives``, written for the cyclic layout) applies. The default,
:class:`CyclicParametrisation`, is the paper's cyclic half step (43 parameters, plus Ts when
it is free); other motions (gait initiation and termination, module
``transition_parametrisation``) are parametrisations of the same half step, optimised with
the same terms.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.gait.half_step import build_half_step, HalfStep
from spejbl_gait_planner.gait.parameters import (DURATION_INDEX, GaitParameters, LAYOUT,
                                                 PARAMETER_COUNT, POSE_NAMES)
from spejbl_gait_planner.nlp.derivatives import DerivativeEvaluator
from spejbl_gait_planner.nlp.evaluation import GridEvaluator
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel


class Parametrisation:
    """Map from the optimisation variables to a half step (module docstring).

    Attributes:
        lower, upper: box bounds of the variables.
        exact: whether ``derivatives.DerivativeEvaluator`` differentiates this map (else the
            problem uses forward differences whatever ``options.solver.gradient`` says).
        duration: the fixed duration [s], or None when the duration is a variable.
    """

    lower: np.ndarray
    upper: np.ndarray
    exact: bool = False
    duration: float | None = None

    @property
    def variable_count(self) -> int:
        """Return the number of variables."""
        return int(self.lower.size)

    def half_step(self, x: np.ndarray, data: pin.Data | None = None) -> HalfStep:
        """Return the half step of the variables x (data: Pinocchio scratch, or None)."""
        raise NotImplementedError

    def initial(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Return the starting variables (x0, or the parametrisation's guess), in bounds."""
        raise NotImplementedError

    def derivative_evaluator(self, robot: RobotModel, evaluator: GridEvaluator
                             ) -> DerivativeEvaluator:
        """Return the exact derivative pass on ``evaluator``'s grid (when ``exact``)."""
        raise NotImplementedError


class CyclicParametrisation(Parametrisation):
    """The cyclic half step of the paper: 43 parameters, then Ts when it is free."""

    exact = True

    def __init__(self, robot: RobotModel, options: GaitOptions) -> None:
        self.robot, self.options = robot, options
        self.lower, self.upper = variable_bounds(robot, options)
        self.duration = None if options.free_step_duration else options.step_duration

    def half_step(self, x: np.ndarray, data: pin.Data | None = None) -> HalfStep:
        """Return :func:`half_step_of` the variables."""
        return half_step_of(self.robot, self.options, x, data)

    def initial(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Return :func:`initial_variables`."""
        return initial_variables(self.robot, self.options, x0)

    def derivative_evaluator(self, robot: RobotModel, evaluator: GridEvaluator
                             ) -> DerivativeEvaluator:
        """Return the cyclic derivative pass (module ``derivatives``)."""
        return DerivativeEvaluator(robot, evaluator, self.options.free_step_duration)


def parameter_bounds(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Box bounds (43,) of the parameters: joint limits, velocity limits, pose ranges."""
    lower = np.empty(PARAMETER_COUNT)
    upper = np.empty(PARAMETER_COUNT)
    limits = robot.limits
    for block in ("q_int1", "q_int2"):
        lower[LAYOUT[block]], upper[LAYOUT[block]] = limits.lower, limits.upper
    lower[LAYOUT["dq_minus"]], upper[LAYOUT["dq_minus"]] = -limits.velocity, limits.velocity
    config = robot.config
    leg = config.d1 + config.d3 + config.d4
    pose_bounds = {
        "swing_foot_x": (-2.0 * leg, -0.01),
        "swing_foot_y": (0.5 * config.foot_width, 3 * config.d7),
        "swing_foot_yaw": (-0.6, 0.6), "pelvis_x": (-2.0 * leg, leg),
        "pelvis_y": (-config.d7, 2.0 * config.d7), "pelvis_z": (0.3 * leg, leg),
        "pelvis_pitch": (-0.6, 0.6)}
    pose_slice = LAYOUT["pose"]
    for offset, name in enumerate(POSE_NAMES):
        lower[pose_slice.start + offset], upper[pose_slice.start + offset] = pose_bounds[name]
    return lower, upper


def variable_bounds(robot: RobotModel, options: GaitOptions) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the optimisation variables: the 43 parameters, then Ts when it is free."""
    lower, upper = parameter_bounds(robot)
    if options.step_duration_bounds is None:
        return lower, upper
    low, high = options.step_duration_bounds
    return np.append(lower, low), np.append(upper, high)


def half_step_of(robot: RobotModel, options: GaitOptions, x: np.ndarray,
                 data: pin.Data | None = None) -> HalfStep:
    """Build the half step of the variables x (43, or 44 with Ts at DURATION_INDEX).

    Args:
        robot: the biped.
        options: the gait options (whether Ts is a variable, else its value).
        x: the variables.
        data: Pinocchio scratch data owned by the caller (a new one when None).
    """
    x = np.asarray(x, dtype=float)
    duration = float(x[DURATION_INDEX]) if options.free_step_duration else options.step_duration
    return build_half_step(robot, GaitParameters.from_vector(x[:PARAMETER_COUNT]), duration,
                           data)


def initial_variables(robot: RobotModel, options: GaitOptions,
                      x0: np.ndarray | None = None) -> np.ndarray:
    """Return the starting variables: x0 (43 or 44 values) or the initial walk, with Ts.

    A 43-vector gets options.step_duration appended when Ts is free; a 44-vector loses its
    Ts when Ts is fixed; a 44-vector keeps its Ts when Ts is free. The result is clipped to
    the bounds.
    """
    from spejbl_gait_planner.gait.guess import initial_parameters

    if x0 is None:
        x0 = initial_parameters(robot, options).to_vector()
    x0 = np.asarray(x0, dtype=float)
    if x0.shape not in ((PARAMETER_COUNT,), (PARAMETER_COUNT + 1,)):
        raise ValueError(f"expected {PARAMETER_COUNT} or {PARAMETER_COUNT + 1} variables, "
                         f"got {x0.shape=}")
    if not options.free_step_duration:
        x0 = x0[:PARAMETER_COUNT]
    elif x0.size == PARAMETER_COUNT:
        x0 = np.append(x0, options.step_duration)
    lower, upper = variable_bounds(robot, options)
    return np.clip(x0, lower, upper)


__all__ = ["CyclicParametrisation", "Parametrisation", "half_step_of", "initial_variables",
           "parameter_bounds", "variable_bounds"]
