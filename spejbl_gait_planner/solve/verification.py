"""Independent dense re-verification of a half step (>= 1 kHz grid, untightened limits)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from typing import Sequence

from spejbl_gait_planner.nlp.constraints.paper import constraint_terms
from spejbl_gait_planner.nlp.costs.criterion import criterion
from spejbl_gait_planner.robot.dynamics import point_velocities
from spejbl_gait_planner.nlp.evaluation import dense_grid, GridEvaluation, GridEvaluator
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.nlp.terms import ConstraintContext, EqualityFamily, InequalityFamily

#: Scaled violation below which a constraint counts as satisfied (round-off).
VERIFICATION_TOLERANCE = 1e-7


@dataclass
class VerificationReport:
    """Result of the dense check.

    Attributes:
        feasible: no family violated beyond the tolerance and the cycle closes.
        margins: smallest physical margin of each family (its unit in ``units``).
        units: unit of each margin.
        violations: (family, scaled violation) of the violated families, worst first.
        cyclic_residual: largest mismatch of the cyclic conditions [rad, rad/s, m].
        evaluation: the dense samples.
        cost: J on the dense grid [N^2 m s].
    """

    feasible: bool
    margins: dict[str, float]
    units: dict[str, str]
    violations: list[tuple[str, float]]
    cyclic_residual: float
    evaluation: GridEvaluation
    cost: float


def cyclic_residual(robot: RobotModel, half_step: HalfStep) -> float:
    """Largest violation of the conditions that make the gait cyclic.

    Checks the spline ends (q(0) = q_i, q_dot(0) = E q_dot^+, q(Ts) = E q_i,
    q_dot(Ts) = q_dot^-), that the left sole lies flat on the ground at q(Ts), that the next
    half step's initial state equals this one's (E q(Ts) = q(0)), and that the left sole is
    at rest right after the impact.
    """
    duration = half_step.duration
    q, dq, _ = half_step.sample(np.array([0.0, duration]))
    exchange = robot.exchange
    residuals = [
        np.abs(q[0] - half_step.q_initial).max(),
        np.abs(dq[0] - exchange @ half_step.impact.dq_after).max(),
        np.abs(q[1] - exchange @ half_step.q_initial).max(),
        np.abs(dq[1] - half_step.dq_before_impact).max(),
        np.abs(exchange @ q[1] - q[0]).max(),
    ]
    sole = frame_placements(robot, q[1], ["l_sole"])["l_sole"]
    residuals.append(abs(sole[2, 3]))                    # on the ground
    residuals.append(np.abs(sole[:3, 2] - [0, 0, 1]).max())  # flat
    foot_velocity = half_step.impact.stance_foot_velocity_after
    # the new stance sole is at rest: velocity of l_sole corners from the whole-body state
    residuals.append(_left_sole_speed_after_impact(robot, half_step, foot_velocity))
    return float(max(residuals))


def _left_sole_speed_after_impact(robot: RobotModel, half_step: HalfStep,
                                  foot_velocity: np.ndarray) -> float:
    import pinocchio as pin

    from spejbl_gait_planner.robot.frames import R_REP_FROM_PAPER

    data = robot.model.createData()
    configuration = robot.pin_configuration(half_step.q_final)
    velocity = np.concatenate([R_REP_FROM_PAPER.T @ foot_velocity[:3],
                               R_REP_FROM_PAPER.T @ foot_velocity[3:],
                               half_step.impact.dq_after])
    pin.forwardKinematics(robot.model, data, configuration, velocity)
    pin.updateFramePlacements(robot.model, data)
    spatial = pin.getFrameVelocity(robot.model, data, robot.frame_ids["l_sole"], pin.LOCAL)
    corners = point_velocities(spatial.vector, robot.sole_corners)
    return float(np.abs(corners).max())


def verify(robot: RobotModel, half_step: HalfStep, options: GaitOptions, friction: float,
           terms: Sequence[InequalityFamily | EqualityFamily] | None = None
           ) -> VerificationReport:
    """Re-evaluate every constraint term on a dense grid with the true (untightened) limits.

    Args:
        robot: the biped.
        half_step: the candidate.
        options: margins, verification rate, target velocity.
        friction: mu [1].
        terms: the constraint terms to check (the problem's own families, so that extra
            families are verified too); default ``constraints.constraint_terms(options)``.
    """
    times = dense_grid(half_step.duration, options.verification_rate)
    evaluation = GridEvaluator(robot, half_step.duration, times).evaluate(half_step)
    context = ConstraintContext(robot, options.constraints, friction, limit_scale=1.0)
    terms = constraint_terms(options) if terms is None else terms
    margins, units, violations = {}, {}, []
    for term in terms:
        values = term.values(evaluation, context)
        units[term.name] = term.unit
        if isinstance(term, EqualityFamily):
            worst = float(np.abs(values).max()) if values.size else 0.0
            margins[term.name] = -worst
            tolerance = term.tolerance
        else:
            margins[term.name] = term.margin(evaluation, context)
            worst = -float(values.min()) if values.size else 0.0
            tolerance = VERIFICATION_TOLERANCE
        if not np.isfinite(worst) or worst > tolerance:
            violations.append((term.name, worst))
    residual = cyclic_residual(robot, half_step)
    violations.sort(key=lambda item: -item[1])
    feasible = not violations and residual <= 1e-8
    return VerificationReport(feasible=feasible, margins=margins, units=units,
                              violations=violations, cyclic_residual=residual,
                              evaluation=evaluation, cost=criterion(evaluation))
