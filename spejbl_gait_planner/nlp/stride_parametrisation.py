"""The variables of a stride (module ``gait.stride``): two half steps' parameters, then Ts.

================  =====  ==============================================================
block             size   meaning
================  =====  ==============================================================
right             42     the right-stance half step's 43 parameters without the swing-foot
                         yaw (LAYOUT order: q_int1, q_int2, dq^-, then the pose's six
                         other numbers, ``FREE_POSE_NAMES``)
left              42     the same for the left-stance half step (its mirrored frame)
yaw               1      psi [rad], the swing-foot yaw both poses share (toe-out; the
                         straight gait's ``swing_foot_yaw``)
Ts                1      the step duration [s], only when it is a variable
================  =====  ==============================================================

The two swing-foot yaws are psi - wz Ts and psi + wz Ts (``TurningCommand.swing_yaws``):
their difference, the heading change of a stride, is commanded, so every stride turns by
exactly 2 wz Ts; for wz = 0 the stride of two equal half steps is the straight gait's. Each
pose is therefore an affine map of x (``pose_maps``: d pose / dx; its yaw row has a 1 at psi
and the slope -/+wz at Ts when Ts is free).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.gait.guess import initial_parameters
from spejbl_gait_planner.gait.parameters import (GaitParameters, LAYOUT, PARAMETER_COUNT,
                                                 POSE_NAMES)
from spejbl_gait_planner.gait.stride import build_stride, Stride, TurningCommand
from spejbl_gait_planner.nlp.parametrisation import parameter_bounds
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.model import RobotModel

#: The pose entries that are variables (all but the swing-foot yaw), in POSE_NAMES order.
FREE_POSE_NAMES: tuple[str, ...] = tuple(name for name in POSE_NAMES if name != "swing_foot_yaw")
YAW = POSE_NAMES.index("swing_foot_yaw")
#: Variables per half step.
HALF_STEP_VARIABLES = PARAMETER_COUNT - 1
#: Index of the pose in the 43 parameters, and of the swing_foot_x entry of the pose.
_POSE = LAYOUT["pose"]
_FOOT_X = POSE_NAMES.index("swing_foot_x")
#: Upper bound of the swing foot's x [m] in a stride (the straight gait's is -0.01): the
#: feet may stand side by side when stepping in place or sideways; the forward progress
#: rows keep a forward stride's rear foot behind.
STRIDE_FOOT_X_UPPER = 0.05
#: Columns of the 43 parameters that are variables of their half step (all but the yaw).
_FREE = np.array([k for k in range(PARAMETER_COUNT) if k != _POSE.start + YAW])
#: Index of the shared yaw psi in the variables.
YAW_INDEX = 2 * HALF_STEP_VARIABLES


class StrideParametrisation:
    """x -> stride, the bounds, the starting point and the pose maps (module docstring).

    Args:
        robot: the biped.
        options: the gait options (Ts fixed or its bounds).
        command: vx, vy and wz of the stride.

    Attributes:
        lower, upper: bounds of the variables.
        duration: the fixed Ts [s], or None when Ts is the last variable.
        pose_maps: per half step, d pose / dx (7, n) (constant).
    """

    exact = True

    def __init__(self, robot: RobotModel, options: GaitOptions, command: TurningCommand
                 ) -> None:
        self.robot, self.options, self.command = robot, options, command
        self.duration = None if options.free_step_duration else options.step_duration
        lower, upper = parameter_bounds(robot)
        upper[_POSE.start + _FOOT_X] = STRIDE_FOOT_X_UPPER
        yaw_bounds = [lower[_POSE.start + YAW]], [upper[_POSE.start + YAW]]
        lower, upper = lower[_FREE], upper[_FREE]
        self.lower = np.concatenate([lower, lower, yaw_bounds[0]])
        self.upper = np.concatenate([upper, upper, yaw_bounds[1]])
        if self.duration is None:
            low, high = options.step_duration_bounds
            self.lower, self.upper = np.append(self.lower, low), np.append(self.upper, high)
        self.pose_maps = tuple(self._pose_map(k) for k in range(2))

    @property
    def variable_count(self) -> int:
        """Return the number of variables (85, or 86 with Ts)."""
        return int(self.lower.size)

    def columns(self, stance: int) -> np.ndarray:
        """Return the index in x of each of half step ``stance``'s 43 parameters.

        The yaw's is the shared yaw psi (the yaw also depends on Ts: ``pose_maps``).
        """
        result = np.full(PARAMETER_COUNT, YAW_INDEX)
        result[_FREE] = stance * HALF_STEP_VARIABLES + np.arange(HALF_STEP_VARIABLES)
        return result

    def _pose_map(self, stance: int) -> np.ndarray:
        jacobian = np.zeros((7, self.variable_count))
        columns = self.columns(stance)[_POSE]
        jacobian[np.arange(7), columns] = 1.0
        if self.duration is None:
            jacobian[YAW, -1] = self.command.swing_yaws(1.0)[stance]
        return jacobian

    def split(self, x: np.ndarray) -> tuple[GaitParameters, GaitParameters, float]:
        """Return the two half steps' parameters and Ts [s] of the variables x."""
        x = np.asarray(x, dtype=float)
        if x.shape != self.lower.shape:
            raise ValueError(f"expected {self.lower.size} stride variables, got {x.shape=}")
        duration = float(x[-1]) if self.duration is None else self.duration
        yaws = self.command.swing_yaws(duration)
        yaw = float(x[YAW_INDEX])
        parameters = []
        for stance in range(2):
            vector = np.empty(PARAMETER_COUNT)
            vector[_FREE] = x[stance * HALF_STEP_VARIABLES:(stance + 1) * HALF_STEP_VARIABLES]
            vector[_POSE.start + YAW] = yaw + yaws[stance]
            parameters.append(GaitParameters.from_vector(vector))
        return parameters[0], parameters[1], duration

    def stride(self, x: np.ndarray, data: pin.Data | None = None) -> Stride:
        """Return the stride of the variables x (data: Pinocchio scratch, or None)."""
        right, left, duration = self.split(x)
        return build_stride(self.robot, right, left, duration, data)

    def from_half_steps(self, right: np.ndarray, left: np.ndarray,
                        duration: float | None = None) -> np.ndarray:
        """Return x of two half steps' 43 parameters, clipped to the bounds.

        psi is the mean of their swing-foot yaws (the commanded difference replaces theirs).

        Args:
            right: the right-stance half step's (43,) parameters (``GaitParameters.to_vector``).
            left: the left-stance half step's, in its mirrored frame.
            duration: Ts [s] when it is a variable (default: ``options.step_duration``).
        """
        vectors = [np.asarray(p, dtype=float) for p in (right, left)]
        parts = [vector[_FREE] for vector in vectors]
        parts.append([0.5 * (vectors[0][_POSE.start + YAW] + vectors[1][_POSE.start + YAW])])
        if self.duration is None:
            parts.append([self.options.step_duration if duration is None else duration])
        return np.clip(np.concatenate(parts), self.lower, self.upper)

    def initial(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Return x0 (in bounds), or the straight gait's initial walk for both half steps.

        x0 may also be a straight half step's 43 (or 44, with Ts) variables: both half
        steps start from it (a warm start from the straight gait).
        """
        if x0 is None:
            guess = initial_parameters(self.robot, self.options).to_vector()
            return self.from_half_steps(guess, guess)
        x0 = np.asarray(x0, dtype=float)
        if x0.shape in ((PARAMETER_COUNT,), (PARAMETER_COUNT + 1,)):
            duration = float(x0[PARAMETER_COUNT]) if x0.size > PARAMETER_COUNT else None
            return self.from_half_steps(x0[:PARAMETER_COUNT], x0[:PARAMETER_COUNT], duration)
        if x0.shape != self.lower.shape:
            raise ValueError(f"expected {self.lower.size} stride variables (or a half step's "
                             f"{PARAMETER_COUNT} or {PARAMETER_COUNT + 1}), got {x0.shape=}")
        return np.clip(x0, self.lower, self.upper)


__all__ = ["FREE_POSE_NAMES", "HALF_STEP_VARIABLES", "STRIDE_FOOT_X_UPPER",
           "StrideParametrisation", "YAW_INDEX"]
