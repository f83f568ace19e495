"""Exact derivatives of a transition half step (gait initiation, termination; Ts fixed).

A transition keeps the cycle's boundary knots fixed, so its knots are an affine map of the
variables with a constant dK/dx (``knot_jacobian``, module ``transition_parametrisation``);
the grid's derivatives (joint samples, RNEA torques and wrench, tracked points and sole
corners) are then those of :class:`~spejbl_gait_planner.nlp.derivatives.DerivativeEvaluator`
with that dK/dx. What the cyclic layout derives from the pose and the impact map differs:

* the double-support pose, the step and (initiation) the cycle's impact are constants: their
  derivatives are zero;
* the termination's double-support impact at the fixed standing q: q_dot^+ = P q_dot^- is
  linear (the KKT projection), so d q_dot^+/dx = P dK_5/dx exactly, with P computed once;
  the impulse margins depend on q_dot^- and on the pre-impact accelerations
  ddq(Ts) = B''(Ts) K (the stance foot's pre-load), and their derivatives w.r.t. those 24
  inputs are central differences of the impact (24 KKT solves), chained exactly to x.
"""

from __future__ import annotations

from functools import cached_property
from typing import Callable

import numpy as np

from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives, DerivativeEvaluator
from spejbl_gait_planner.nlp.evaluation import GridEvaluation, GridEvaluator
from spejbl_gait_planner.robot.double_support_impact import DoubleSupportImpact
from spejbl_gait_planner.robot.model import RobotModel

#: Relative step of the central differences of the impact margins.
MARGIN_STEP = 1e-6

Landing = Callable[[np.ndarray, np.ndarray], DoubleSupportImpact]


class TransitionDerivatives(CandidateDerivatives):
    """Derivatives of one transition candidate (module docstring), computed on request.

    Adds ``landing_margins``: d margin / dx (n,) of every ``<foot> <kind>`` margin of the
    termination's impact.
    """

    def pose_columns(self, jacobian: np.ndarray) -> np.ndarray:
        """Return zeros (rows, n): the double-support pose is fixed."""
        return np.zeros((jacobian.shape[0], self.variables))

    @cached_property
    def knots(self) -> np.ndarray:  # noqa: D102 - the constant dK/dx
        return self._fresh().knot_jacobian

    @cached_property
    def dq_after(self) -> np.ndarray:  # noqa: D102
        after = self._fresh().after_jacobian
        if after is None:
            return np.zeros((12, self.variables))
        return after @ self.knots[5]

    @cached_property
    def impulse(self) -> np.ndarray:  # noqa: D102 - the cycle's impact: a constant
        return np.zeros((6, self.variables))

    @cached_property
    def stance_foot_velocity_after(self) -> np.ndarray:  # noqa: D102
        return np.zeros((6, self.variables))

    @cached_property
    def q_initial(self) -> np.ndarray:  # noqa: D102
        return np.zeros((12, self.variables))

    @cached_property
    def step(self) -> np.ndarray:  # noqa: D102
        return np.zeros((3, self.variables))

    @cached_property
    def step_length(self) -> np.ndarray:  # noqa: D102
        return np.zeros(self.variables)

    @cached_property
    def landing_margins(self) -> dict[str, np.ndarray]:
        """Return d margin / dx (n,) per margin name of the termination's impact."""
        evaluator = self._fresh()
        if evaluator.landing is None:
            raise RuntimeError("this transition has no double-support landing impact")
        step = self._ev.half_step
        dq_minus = step.dq_before_impact
        ddq = evaluator.end_acceleration @ step.knots
        inputs = np.concatenate([dq_minus, ddq])
        names = list(step.impact.margins)
        slopes = np.empty((len(names), inputs.size))
        for i in range(inputs.size):
            h = MARGIN_STEP * max(1.0, abs(inputs[i]))
            rows = []
            for sign in (1.0, -1.0):
                moved = inputs.copy()
                moved[i] += sign * h
                margins = evaluator.landing(moved[:12], moved[12:]).margins
                rows.append(np.array([margins[name] for name in names]))
            with np.errstate(invalid="ignore"):
                slopes[:, i] = (rows[0] - rows[1]) / (2.0 * h)
        slopes[~np.isfinite(slopes)] = 0.0  # an undefined (non-pushing) CoP: no slope
        d_inputs = np.vstack([self.knots[5],
                              np.einsum("k,kjx->jx", evaluator.end_acceleration, self.knots)])
        return dict(zip(names, slopes @ d_inputs))


class TransitionDerivativeEvaluator(DerivativeEvaluator):
    """The derivative pass of a transition (module docstring).

    Args:
        robot: the biped; evaluator: the value pass (Ts fixed).
        knot_jacobian: the constant dK/dx (6, 12, n).
        after_jacobian: P = d q_dot^+ / d q_dot^- (12, 12) of the termination's impact, or
            None when q_dot^+ is a constant (initiation: the cycle's impact).
        landing: (q_dot^-, ddq(Ts)) -> the termination's impact, or None.
    """

    def __init__(self, robot: RobotModel, evaluator: GridEvaluator, knot_jacobian: np.ndarray,
                 after_jacobian: np.ndarray | None = None,
                 landing: Landing | None = None) -> None:
        super().__init__(robot, evaluator, knot_jacobian=knot_jacobian)
        self.knot_jacobian = np.array(knot_jacobian, dtype=float)
        self.after_jacobian = after_jacobian
        self.landing = landing
        self.end_acceleration: np.ndarray = np.zeros(6)

    def evaluate(self, ev: GridEvaluation) -> TransitionDerivatives:
        """Return the (lazy) derivatives of the transition candidate ``ev``."""
        super().evaluate(ev)
        self.end_acceleration = self._end_row(ev.half_step.duration)
        return TransitionDerivatives(self, ev, self.generation)

    @staticmethod
    def _end_row(duration: float) -> np.ndarray:
        from spejbl_gait_planner.gait.spline import spline_basis

        return spline_basis(duration, np.array([duration])).acceleration[0]


__all__ = ["MARGIN_STEP", "TransitionDerivativeEvaluator", "TransitionDerivatives"]
