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
  ddq(Ts) = B''(Ts) K (the stance foot's pre-load); their derivatives w.r.t. those 24
  inputs are exact (the impulses' linear maps at the fixed q, the pre-load's RNEA
  derivatives) times central differences of the closed-form margins of the 12 impulse
  components, chained exactly to x.
"""

from __future__ import annotations

from functools import cached_property
import numpy as np
import pinocchio as pin

from spejbl_gait_planner.gait.spline import end_acceleration_rows
from spejbl_gait_planner.nlp.derivatives import CandidateDerivatives, DerivativeEvaluator
from spejbl_gait_planner.nlp.evaluation import GridEvaluation, GridEvaluator
from spejbl_gait_planner.robot.double_support_impact import (double_support_impact,
                                                             DoubleSupportImpact, FEET,
                                                             IMPACT_DURATION,
                                                             impulse_margin_arrays)
from spejbl_gait_planner.robot.dynamics import inverse_dynamics
from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER
from spejbl_gait_planner.robot.model import RobotModel

#: Relative step of the central differences of the impact margins.
MARGIN_STEP = 1e-6


class LandingModel:
    """The double-support impact at a FIXED configuration q, as linear maps.

    At fixed q the impact's KKT system (``robot.double_support_impact``) is linear in
    q_dot^-: q_dot^+ = P q_dot^-, and both impulses are A_r q_dot^-, A_l q_dot^-; the maps are
    the impact of the unit velocities (12 solves, once). The stance foot's pre-load is
    delta times its RNEA wrench at (q, q_dot^-, ddq(Ts)). ``margins`` and ``impact`` then
    equal the reference impact's to round-off, at the cost of one RNEA (the optimiser uses
    them; a planned termination reports the reference impact).

    Args:
        robot: the biped; q: (12,) the landing configuration (left sole flat).
        friction, cop_margin, min_normal_impulse: as ``double_support_impact``.
    """

    def __init__(self, robot: RobotModel, q: np.ndarray, friction: float, cop_margin: float,
                 min_normal_impulse: float) -> None:
        self.robot, self.q = robot, np.asarray(q, dtype=float).copy()
        self.friction, self.cop_margin = float(friction), float(cop_margin)
        self.min_normal_impulse = float(min_normal_impulse)
        units = [double_support_impact(robot, self.q, unit, friction, cop_margin,
                                       min_normal_impulse) for unit in np.eye(12)]
        self.after = np.column_stack([impact.dq_after for impact in units])
        self.right = np.column_stack([impact.right_impulse for impact in units])
        self.left = np.column_stack([impact.left_impulse for impact in units])
        self._data = robot.new_data()
        mass = pin.crba(robot.model, self._data, robot.pin_configuration(self.q))
        mass = np.triu(mass) + np.triu(mass, 1).T
        self.joint_inertia = mass[6:, 6:].copy()

    def _parts(self, dq_minus: np.ndarray, ddq_before: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, float]]:
        stance = inverse_dynamics(self.robot, self.q, dq_minus, ddq_before, self._data)
        preload = IMPACT_DURATION * np.concatenate([stance.force, stance.moment])
        right, left = self.right @ dq_minus, self.left @ dq_minus
        return right, left, preload, self.impulse_margins(right + preload, left)

    def impulse_margins(self, right: np.ndarray, left: np.ndarray) -> dict[str, float]:
        """Return the margins ``<foot> <kind>`` of the (pre-loaded) right and left impulses."""
        return {name: float(value) for name, value in
                self.impulse_margin_arrays(right, left).items()}

    def impulse_margin_arrays(self, right: np.ndarray, left: np.ndarray
                              ) -> dict[str, np.ndarray]:
        """Return :meth:`impulse_margins` of impulses (..., 6), elementwise."""
        config = self.robot.config
        both = impulse_margin_arrays(np.stack([right, left], axis=-2), self.friction,
                                     config.foot_length, config.foot_width, self.cop_margin,
                                     self.min_normal_impulse)
        return {f"{foot} {name}": value[..., k] for k, foot in enumerate(FEET)
                for name, value in both.items()}

    def impulse_jacobian(self, dq_minus: np.ndarray, ddq_before: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the pre-loaded right and the left impulse (12,) and d/d(q_dot^-, ddq).

        The impulses are linear in q_dot^-; the pre-load is delta times the RNEA wrench of
        the stance foot (r_sole axes), whose derivatives are the base rows of
        ``pin.computeRNEADerivatives`` (d/dv and M = d/da, joint columns).
        """
        state = (self.robot.pin_configuration(self.q), np.concatenate([np.zeros(6), dq_minus]),
                 np.concatenate([np.zeros(6), ddq_before]))
        _, d_velocity, inertia = pin.computeRNEADerivatives(self.robot.model, self._data,
                                                            *state)
        inertia = np.triu(inertia) + np.triu(inertia, 1).T
        generalized = pin.rnea(self.robot.model, self._data, *state)
        rotation = np.kron(np.eye(2), R_REP_FROM_PAPER)
        preload = IMPACT_DURATION * rotation @ generalized[:6]
        impulses = np.concatenate([self.right @ dq_minus + preload, self.left @ dq_minus])
        jacobian = np.zeros((12, 24))
        jacobian[:6, :12] = self.right + IMPACT_DURATION * rotation @ d_velocity[:6, 6:]
        jacobian[:6, 12:] = IMPACT_DURATION * rotation @ inertia[:6, 6:]
        jacobian[6:, :12] = self.left
        return impulses, jacobian, preload

    def margins(self, dq_minus: np.ndarray, ddq_before: np.ndarray) -> dict[str, float]:
        """Return the margins ``<foot> <kind>`` of the impact for (q_dot^-, ddq(Ts))."""
        return self._parts(dq_minus, ddq_before)[3]

    def impact(self, dq_minus: np.ndarray, ddq_before: np.ndarray) -> DoubleSupportImpact:
        """Return the impact for (q_dot^-, ddq(Ts)) (equal to the reference to round-off)."""
        dq_minus = np.asarray(dq_minus, dtype=float)
        right, left, preload, margins = self._parts(dq_minus, ddq_before)
        after = self.after @ dq_minus
        inertia = self.joint_inertia
        return DoubleSupportImpact(
            q=self.q.copy(), dq_before=dq_minus.copy(), dq_after=after, right_impulse=right,
            left_impulse=left, right_preload=preload, margins=margins,
            kinetic_energy_before=float(0.5 * dq_minus @ inertia @ dq_minus),
            kinetic_energy_after=float(0.5 * after @ inertia @ after))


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
        """Return d margin / dx (n,) per margin name of the termination's impact.

        Exact impulse derivatives (``LandingModel.impulse_jacobian``) times central
        differences of the closed-form margins w.r.t. the 12 impulse components.
        """
        evaluator = self._fresh()
        if evaluator.landing is None:
            raise RuntimeError("this transition has no double-support landing impact")
        step = self._ev.half_step
        ddq = evaluator.end_acceleration @ step.knots
        impulses, impulse_jacobian, _ = evaluator.landing.impulse_jacobian(
            step.dq_before_impact, ddq)
        names = list(step.impact.margins)
        steps = MARGIN_STEP * np.maximum(1.0, np.abs(impulses))
        # moved[k, i]: the impulses with component i moved by +h_i (k = 0) or -h_i (k = 1)
        moved = impulses + np.stack([np.diag(steps), -np.diag(steps)])
        margins = evaluator.landing.impulse_margin_arrays(moved[..., :6], moved[..., 6:])
        with np.errstate(invalid="ignore"):
            slopes = np.stack([(margins[name][0] - margins[name][1]) / (2.0 * steps)
                               for name in names])
        slopes[~np.isfinite(slopes)] = 0.0  # an undefined (non-pushing) CoP: no slope
        d_inputs = np.vstack([self.knots[5],
                              np.einsum("k,kjx->jx", evaluator.end_acceleration, self.knots)])
        return dict(zip(names, slopes @ impulse_jacobian @ d_inputs))


class TransitionDerivativeEvaluator(DerivativeEvaluator):
    """The derivative pass of a transition (module docstring).

    Args:
        robot: the biped; evaluator: the value pass (Ts fixed).
        knot_jacobian: the constant dK/dx (6, 12, n).
        landing: the termination's :class:`LandingModel` (its ``after`` is
            d q_dot^+ / d q_dot^-), or None when the impact is a constant (initiation: the
            cycle's impact).
    """

    def __init__(self, robot: RobotModel, evaluator: GridEvaluator, knot_jacobian: np.ndarray,
                 landing: LandingModel | None = None) -> None:
        super().__init__(robot, evaluator, knot_jacobian=knot_jacobian)
        self.knot_jacobian = np.array(knot_jacobian, dtype=float)
        self.landing = landing
        self.after_jacobian = None if landing is None else landing.after
        self.end_acceleration: np.ndarray = np.zeros(6)

    def evaluate(self, ev: GridEvaluation) -> TransitionDerivatives:
        """Return the (lazy) derivatives of the transition candidate ``ev``."""
        super().evaluate(ev)
        self.end_acceleration = self._end_row(ev.half_step.duration)
        return TransitionDerivatives(self, ev, self.generation)

    @staticmethod
    def _end_row(duration: float) -> np.ndarray:
        return end_acceleration_rows(duration)[1]


__all__ = ["LandingModel", "MARGIN_STEP", "TransitionDerivativeEvaluator", "TransitionDerivatives"]
