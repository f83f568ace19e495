"""Dense re-verification of a stride: each half step as the straight gait's, then the cycle.

Each half step is checked by ``verification.verify`` on its own >= 1 kHz grid against the
untightened limits, with every inequality family of the stride problem (those of the
straight gait) and its own boundary conditions (:func:`half_step_residual`). The stride as
a whole then has to close (:func:`periodic_residual`: after the two half steps the state,
seen from the turned right sole, is the start state), to turn by the commanded 2 wz Ts
(from the forward kinematics of the landing configurations) and to move at the commanded
velocity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spejbl_gait_planner.gait import planar
from spejbl_gait_planner.gait.half_step import HalfStep
from spejbl_gait_planner.gait.stride import Stride, TurningCommand
from spejbl_gait_planner.nlp.stride_terms import StrideCriterion, StrideEvaluation, StrideVelocity
from spejbl_gait_planner.nlp.terms import ConstraintContext, InequalityFamily
from spejbl_gait_planner.options import GaitOptions
from spejbl_gait_planner.robot.dynamics import impact
from spejbl_gait_planner.robot.kinematics import frame_placements
from spejbl_gait_planner.robot.model import RobotModel
from spejbl_gait_planner.solve.verification import (CYCLIC_TOLERANCE,
                                                    left_sole_speed_after_impact, verify,
                                                    VerificationReport)

#: Largest accepted error of the stride's heading change against 2 wz Ts [rad].
HEADING_TOLERANCE = 1e-9


def half_step_residual(robot: RobotModel, half_step: HalfStep) -> float:
    """Largest mismatch of one half step's own boundary conditions [rad, rad/s, m, m/s].

    The spline meets its knots (q(0) = q_i, q_dot(0) = q_dot_i, q(Ts) = q_f,
    q_dot(Ts) = q_dot^-), the left sole is flat on the ground at q(Ts) and at rest right
    after the impact. (The conditions that join the two half steps are the stride's,
    :func:`periodic_residual`.)
    """
    q, dq, _ = half_step.sample(np.array([0.0, half_step.duration]))
    sole = frame_placements(robot, q[1], ["l_sole"])["l_sole"]
    residuals = [np.abs(q[0] - half_step.q_initial).max(),
                 np.abs(dq[0] - half_step.dq_initial).max(),
                 np.abs(q[1] - half_step.q_final).max(),
                 np.abs(dq[1] - half_step.dq_before_impact).max(),
                 abs(sole[2, 3]), np.abs(sole[:3, 2] - [0.0, 0.0, 1.0]).max(),
                 left_sole_speed_after_impact(robot, half_step,
                                              half_step.impact.stance_foot_velocity_after)]
    return float(max(residuals))


def periodic_residual(robot: RobotModel, stride: Stride) -> float:
    """Largest mismatch of the stride's periodicity [rad, rad/s], from the splines' ends.

    Each half step ends where the other begins, mirrored by E: q(Ts) of one is E q(0) of
    the other, and the impact at its sampled end state (q(Ts), q_dot(Ts)), solved anew,
    gives the other's q_dot(0) through E. So after a stride the joint state is the start
    state again, in the frame of the (turned) right sole.
    """
    exchange = robot.exchange
    ends = [step.sample(np.array([0.0, stride.duration]))[:2] for step in stride.half_steps]
    residuals = []
    for k in range(2):
        (q, dq), (q_next, dq_next) = ends[k], ends[1 - k]
        after = impact(robot, q[1], dq[1]).dq_after
        residuals += [np.abs(q[1] - exchange @ q_next[0]).max(),
                      np.abs(dq_next[0] - exchange @ after).max()]
    return float(max(residuals))


def heading_change(robot: RobotModel, stride: Stride) -> float:
    """Return the stride's heading change [rad] from the FK of the splines' end points."""
    landings = []
    for step in stride.half_steps:
        q_end = step.sample(np.array([stride.duration]))[0][0]
        landings.append(planar.planar_pose(frame_placements(robot, q_end, ["l_sole"])["l_sole"]))
    return float(planar.compose(landings[0], planar.mirror_pose(landings[1]))[0][2])


@dataclass
class StrideReport:
    """The dense verdict on a stride.

    Attributes:
        half_steps: the verification of the right- and the left-stance half step.
        periodic_residual: :func:`periodic_residual` [rad, rad/s].
        heading_change: the turn over the stride from forward kinematics [rad].
        commanded_heading: 2 wz Ts [rad].
        twist: (vx, vy, wz) of the robot frame [m/s, m/s, rad/s] (``Stride.twist``).
        path_length: the robot frame's path over the stride [m].
        velocity_residual: largest scaled residual of the commanded velocity rows.
        cost: J on the dense grids (``StrideCriterion``: N^2 m s, in place N^2 m^2).
        cost_unit: the unit of ``cost``.
        feasible: both half steps verified, the stride closes, turns and moves as commanded.
    """

    half_steps: tuple[VerificationReport, VerificationReport]
    periodic_residual: float
    heading_change: float
    commanded_heading: float
    twist: np.ndarray
    path_length: float
    velocity_residual: float
    cost: float
    cost_unit: str
    feasible: bool

    @property
    def heading_error(self) -> float:
        """Return |heading change - 2 wz Ts| [rad]."""
        return abs(self.heading_change - self.commanded_heading)

    @property
    def margins(self) -> dict[str, float]:
        """Return each family's smallest margin over both half steps (its unit)."""
        first, second = self.half_steps
        return {name: min(value, second.margins[name]) for name, value in first.margins.items()}

    def verdict(self) -> str:
        """Return the verdict in words (each half step's, then the stride's conditions)."""
        if self.feasible:
            return "feasible: " + "; ".join(
                f"{stance} stance {report.verdict()}"
                for stance, report in zip(("right", "left"), self.half_steps))
        problems = [f"{stance} stance {report.verdict()}"
                    for stance, report in zip(("right", "left"), self.half_steps)
                    if not report.feasible]
        if self.periodic_residual > CYCLIC_TOLERANCE:
            problems.append(f"periodic residual {self.periodic_residual:.1e}")
        if self.heading_error > HEADING_TOLERANCE:
            problems.append(f"heading error {self.heading_error:.1e} rad")
        if not self.velocity_residual <= StrideVelocity.tolerance:
            problems.append(f"velocity residual {self.velocity_residual:.1e}")
        return "VIOLATED: " + "; ".join(problems)


def verify_stride(robot: RobotModel, stride: Stride, command: TurningCommand,
                  options: GaitOptions, friction: float,
                  families: list[InequalityFamily]) -> StrideReport:
    """Verify both half steps on dense grids, then the stride's periodicity, turn and speed.

    Args:
        robot: the biped.
        stride: the candidate.
        command: what it was planned for.
        options: margins and the verification rate.
        friction: mu [1].
        families: the inequality families every half step must satisfy.
    """
    reports = tuple(verify(robot, step, options, friction, families, half_step_residual)
                    for step in stride.half_steps)
    dense = StrideEvaluation(stride, tuple(report.evaluation for report in reports))
    context = ConstraintContext(robot, options.constraints, friction)
    velocity = StrideVelocity(command)
    velocity_residual = velocity.worst_violation(velocity.values(dense, context))
    criterion = StrideCriterion(per_time=command.in_place)
    periodic = periodic_residual(robot, stride)
    turned = heading_change(robot, stride)
    commanded = 2.0 * command.turn_rate * stride.duration
    feasible = (all(report.feasible for report in reports) and periodic <= CYCLIC_TOLERANCE
                and abs(turned - commanded) <= HEADING_TOLERANCE
                and velocity_residual <= velocity.tolerance)
    return StrideReport(half_steps=reports, periodic_residual=periodic, heading_change=turned,
                        commanded_heading=commanded, twist=stride.twist.copy(),
                        path_length=stride.path_length, velocity_residual=velocity_residual,
                        cost=criterion.value(dense), cost_unit=criterion.unit,
                        feasible=feasible)


__all__ = ["HEADING_TOLERANCE", "StrideReport", "half_step_residual", "heading_change",
           "periodic_residual", "verify_stride"]
