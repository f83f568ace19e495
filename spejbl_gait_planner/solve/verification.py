"""Independent dense re-verification of a half step (>= 1 kHz grid, untightened limits).

The verdict has a stated tolerance: a family passes when its worst scaled row is within its
``tolerance`` (inequalities: -1e-7 of a row unit, ``terms.INEQUALITY_TOLERANCE``; equalities:
|h| <= 1e-4, ``terms.EQUALITY_TOLERANCE``), which is round-off of the optimiser's solution.
In physical units a verified family's smallest margin is thus >= -(its margin tolerance,
``VerificationReport.tolerances``): e.g. -1e-7 x the weight (about -2.1e-6 N) for friction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from typing import Callable, Sequence

from spejbl_gait_planner.nlp.constraints.paper import constraint_terms
from spejbl_gait_planner.nlp.costs.criterion import criterion
from spejbl_gait_planner.robot.dynamics import point_velocities
from spejbl_gait_planner.nlp.evaluation import dense_grid, GridEvaluation, GridEvaluator
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.nlp.terms import (ConstraintContext, EqualityFamily, InequalityFamily,
                                           violated_families)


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
        tolerances: per family, the most negative margin (its unit) the verdict accepts
            (``RowFamily.physical_tolerance``: the scaled tolerance times the row scale).
        rate: the verification grid's rate [Hz].
    """

    feasible: bool
    margins: dict[str, float]
    units: dict[str, str]
    violations: list[tuple[str, float]]
    cyclic_residual: float
    evaluation: GridEvaluation
    cost: float
    tolerances: dict[str, float] = field(default_factory=dict)
    rate: float = 0.0

    def within_tolerance(self) -> dict[str, float]:
        """Return the families whose margin is negative but accepted: name -> margin."""
        return {name: margin for name, margin in self.margins.items()
                if margin < 0.0 and name not in dict(self.violations)}

    def verdict(self) -> str:
        """Return the verdict in words, stating the tolerance that a pass relies on."""
        if not self.feasible:
            worst = ", ".join(f"{name} by {amount:.3g}" for name, amount in self.violations[:3])
            return ("VIOLATED" + (f" (scaled): {worst}" if worst else "")
                    + (f"; cyclic residual {self.cyclic_residual:.1e}"
                       if self.cyclic_residual > CYCLIC_TOLERANCE else ""))
        accepted = self.within_tolerance()
        if not accepted:
            return "feasible (every margin >= 0)"
        details = ", ".join(f"{name} {margin:.3g} {self.units.get(name, '')} >= "
                            f"-{self.tolerances.get(name, 0.0):.2g}"
                            for name, margin in accepted.items())
        return f"feasible within the verification tolerance ({details})"


#: Largest mismatch of the cyclic conditions the verification accepts [rad, rad/s, m].
CYCLIC_TOLERANCE = 1e-8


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
    residuals.append(left_sole_speed_after_impact(robot, half_step, foot_velocity))
    return float(max(residuals))


def left_sole_speed_after_impact(robot: RobotModel, half_step: HalfStep,
                                 foot_velocity: np.ndarray) -> float:
    """Return the largest speed [m/s] of a left-sole corner right after the impact.

    From the whole-body state after the impact: the old stance foot moving with
    ``foot_velocity`` (r_sole axes), the joints with q_dot^+; 0 when the new stance sole is
    at rest, as the impact model demands.
    """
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
           terms: Sequence[InequalityFamily | EqualityFamily] | None = None,
           residual: Callable[[RobotModel, HalfStep], float] | None = None
           ) -> VerificationReport:
    """Re-evaluate every constraint term on a dense grid with the true (untightened) limits.

    Args:
        robot: the biped.
        half_step: the candidate.
        options: margins, verification rate, target velocity.
        friction: mu [1].
        terms: the constraint terms to check (the problem's own families, so that extra
            families are verified too); default ``constraints.constraint_terms(options)``.
        residual: the boundary conditions' largest mismatch (reported as
            ``cyclic_residual``, accepted up to ``CYCLIC_TOLERANCE``); default
            :func:`cyclic_residual` (a transition half step passes its own).
    """
    times = dense_grid(half_step.duration, options.verification_rate)
    evaluation = GridEvaluator(robot, half_step.duration, times).evaluate(half_step)
    context = ConstraintContext(robot, options.constraints, friction, limit_scale=1.0)
    terms = constraint_terms(options) if terms is None else terms
    violations = violated_families([(term, term.values(evaluation, context)) for term in terms],
                                   lambda term: term.tolerance)
    residual = (cyclic_residual if residual is None else residual)(robot, half_step)
    feasible = not violations and residual <= CYCLIC_TOLERANCE
    return VerificationReport(
        feasible=feasible, margins={term.name: term.margin(evaluation, context) for term in terms},
        units={term.name: term.unit for term in terms}, violations=violations,
        cyclic_residual=residual, evaluation=evaluation, cost=criterion(evaluation),
        tolerances={term.name: term.physical_tolerance(context) for term in terms},
        rate=float(options.verification_rate))
