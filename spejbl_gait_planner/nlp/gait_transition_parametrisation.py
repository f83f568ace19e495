"""Parametrisation of a transition half step between two cyclic gaits (library neighbours).

Gait A and gait B are strides (module ``gait.stride``). The transition replaces one half step
of A: it starts at A's post-impact state of that stance (q_i, dq_i of A's half step
``stance``, i.e. right after A's previous impact) and ends at B's pre-impact state of the
same stance (q_f, dq^- of B's half step ``stance``); B's own impact follows, so the walk is
on cycle B after it. Only the intermediate knots are free:

====  ====  ================================================================
x     size  meaning
====  ====  ================================================================
0     12    q_int1 [rad] (the knot at Ts / 3)
12    12    q_int2 [rad] (the knot at 2 Ts / 3)
====  ====  ================================================================

Ts is fixed (the mean of the two gaits' Ts), so the knots are affine in x with a constant
dK/dx and the exact derivatives of ``transition_derivatives`` apply. The half step is in
its stance frame (r_sole for ``stance`` 0, the mirrored frame for 1), as the stride's.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.gait.parameters import GaitParameters
from spejbl_gait_planner.gait.spline import knot_matrix
from spejbl_gait_planner.gait.stride import Stride
from spejbl_gait_planner.nlp.evaluation import GridEvaluator
from spejbl_gait_planner.nlp.parametrisation import Parametrisation
from spejbl_gait_planner.nlp.transition_derivatives import TransitionDerivativeEvaluator
from spejbl_gait_planner.robot.model import RobotModel

JOINTS = 12


class GaitTransitionParametrisation(Parametrisation):
    """A's post-impact state -> B's pre-impact state in one half step (module docstring).

    Args:
        robot: the biped.
        source: gait A's stride; target: gait B's stride.
        stance: which half step is replaced (0: right stance, 1: left stance).
        duration: Ts [s] (default: the mean of the two strides' Ts).

    Attributes:
        start, end: the fixed half steps of A and B whose boundary states are met.
    """

    exact = True

    def __init__(self, robot: RobotModel, source: Stride, target: Stride, stance: int = 0,
                 duration: float | None = None) -> None:
        if stance not in (0, 1):
            raise ValueError(f"stance must be 0 (right) or 1 (left), got {stance!r}")
        duration = 0.5 * (source.duration + target.duration) if duration is None \
            else float(duration)
        if not (np.isfinite(duration) and duration > 0.0):
            raise ValueError(f"transition duration must be finite and > 0 s, got {duration!r}")
        self.robot, self.stance, self.duration = robot, stance, duration
        self.start, self.end = source.half_steps[stance], target.half_steps[stance]
        limits = robot.limits
        self.lower = np.concatenate([limits.lower, limits.lower])
        self.upper = np.concatenate([limits.upper, limits.upper])

    def knot_jacobian(self) -> np.ndarray:
        """Return the constant dK/dx (6, 12, 24): q_int1 and q_int2 are the variables."""
        jacobian = np.zeros((6, JOINTS, 2 * JOINTS))
        eye = np.eye(JOINTS)
        jacobian[1, :, :JOINTS] = eye
        jacobian[2, :, JOINTS:] = eye
        return jacobian

    def derivative_evaluator(self, robot: RobotModel, evaluator: GridEvaluator
                             ) -> TransitionDerivativeEvaluator:
        """Return the exact derivative pass (the impact and the poses are constants)."""
        return TransitionDerivativeEvaluator(robot, evaluator, self.knot_jacobian())

    def half_step(self, x: np.ndarray, data: pin.Data | None = None) -> HalfStep:
        """Return the transition half step of x (q_int1, q_int2)."""
        x = np.asarray(x, dtype=float)
        if x.shape != self.lower.shape:
            raise ValueError(f"expected {self.lower.size} transition variables, got {x.shape=}")
        q_int1, q_int2 = x[:JOINTS], x[JOINTS:]
        start, end = self.start, self.end
        parameters = GaitParameters(q_int1=q_int1.copy(), q_int2=q_int2.copy(),
                                    dq_minus=end.dq_before_impact.copy(),
                                    pose=start.parameters.pose)
        return HalfStep(duration=self.duration, parameters=parameters,
                        q_initial=start.q_initial.copy(), q_final=end.q_final.copy(),
                        dq_initial=start.dq_initial.copy(),
                        dq_before_impact=end.dq_before_impact.copy(), impact=end.impact,
                        knots=knot_matrix(start.q_initial, q_int1, q_int2, end.q_final,
                                          start.dq_initial, end.dq_before_impact),
                        step=end.step.copy())

    def initial(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Return x0 (in bounds), or the mean of A's and B's intermediate knots."""
        if x0 is None:
            first, second = self.start.parameters, self.end.parameters
            x0 = 0.5 * np.concatenate([first.q_int1 + second.q_int1,
                                       first.q_int2 + second.q_int2])
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != self.lower.shape:
            raise ValueError(f"expected {self.lower.size} transition variables, got {x0.shape=}")
        return np.clip(x0, self.lower, self.upper)

    def residual(self, robot: RobotModel, half_step: HalfStep) -> float:
        """Return the largest boundary mismatch [rad, rad/s] of a transition half step.

        q(0), dq(0) = A's post-impact state; q(Ts), dq(Ts) = B's pre-impact state.
        """
        q, dq, _ = half_step.sample(np.array([0.0, half_step.duration]))
        parts = [q[0] - self.start.q_initial, dq[0] - self.start.dq_initial,
                 q[1] - self.end.q_final, dq[1] - self.end.dq_before_impact]
        return float(max(np.abs(part).max() for part in parts))


__all__ = ["GaitTransitionParametrisation"]
